"""Stiffness thresholds from annoyance reports, and the statistics of the comparison.

The rule (the paper's "stiffness threshold which did not cause annoying effects"): for
one subject and condition, walk the stiffness grid upwards; the threshold is the largest
stiffness below the first one reported annoying. Edge cases are reported, not hidden:

- ``annoyed_at_lowest``: already the smallest stiffness was annoying: the threshold lies
  below the grid and is entered as one grid step below its lowest value (0 for a grid of
  one value), flagged;
- ``never_annoyed``: nothing was annoying: the threshold is censored at the top of the
  grid (the largest stiffness), flagged;
- ``non_monotonic``: some stiffness above the first annoying one was not annoying; the
  first one decides;
- ``failed_trial`` (set by the experiment): one of the subject's trials in the condition
  diverged, so there is no threshold (NaN, left out of the mean and the paired test).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

ANNOYED_AT_LOWEST = "annoyed_at_lowest"
NEVER_ANNOYED = "never_annoyed"
NON_MONOTONIC = "non_monotonic"
FAILED_TRIAL = "failed_trial"  # a trial of the subject failed: no threshold (NaN)


class Threshold(NamedTuple):
    value: float  # [N/mm]
    cases: tuple[str, ...]  # the edge cases that applied (see the module docstring)


def stiffness_threshold(stiffness: Sequence[float], annoyed: Sequence[bool]) -> Threshold:
    """The threshold of one subject in one condition.

    Args:
      stiffness: the grid, strictly increasing [N/mm].
      annoyed: the report at each stiffness of the grid.
    """
    k = np.asarray(stiffness, dtype=float)
    a = np.asarray(annoyed, dtype=bool)
    if k.shape != a.shape or k.size == 0:
        raise ValueError("stiffness and annoyed must be non-empty and of equal length")
    if np.any(np.diff(k) <= 0):
        raise ValueError("the stiffness grid must be strictly increasing")
    if not a.any():
        return Threshold(float(k[-1]), (NEVER_ANNOYED,))
    first = int(np.argmax(a))
    cases = (NON_MONOTONIC,) if not a[first:].all() else ()
    if first == 0:
        below = float(k[0] - (k[1] - k[0])) if k.size > 1 else 0.0
        return Threshold(max(below, 0.0), (ANNOYED_AT_LOWEST, *cases))
    return Threshold(float(k[first - 1]), cases)


def mean_sem(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean, standard error of the mean and count of the finite values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, 0
    sem = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else math.nan
    return float(v.mean()), sem, int(v.size)


class SignedRank(NamedTuple):
    statistic: float  # W+, the sum of the ranks of the positive differences
    p_value: float  # exact two-sided
    n: int  # non-zero differences used
    zeros: int  # differences of exactly zero, dropped (Wilcoxon's convention)


def wilcoxon_signed_rank(differences: Sequence[float]) -> SignedRank:
    """Exact two-sided Wilcoxon signed-rank test of paired differences.

    Zero differences are dropped; tied magnitudes get average ranks, and the exact null
    distribution is counted over the 2^n sign assignments of those ranks.
    """
    d = np.asarray(differences, dtype=float)
    d = d[np.isfinite(d)]
    zeros = int(np.count_nonzero(d == 0))
    d = d[d != 0]
    n = d.size
    if n == 0:
        return SignedRank(0.0, 1.0, 0, zeros)
    magnitude = np.abs(d)
    order = np.argsort(magnitude, kind="stable")
    ranks = np.empty(n)
    ranks[order] = np.arange(1, n + 1)
    for value in np.unique(magnitude):  # average ranks over ties
        tied = magnitude == value
        ranks[tied] = ranks[tied].mean()
    doubled = np.round(2 * ranks).astype(int)  # average ranks are multiples of 1/2
    w_plus = float(ranks[d > 0].sum())
    # counts[s]: sign assignments whose doubled positive-rank sum is s.
    counts = np.zeros(doubled.sum() + 1)
    counts[0] = 1.0
    for r in doubled:
        counts[r:] += counts[:-r].copy()
    total = counts.sum()
    observed = round(2 * w_plus)
    mean = doubled.sum() / 2
    # Two-sided: at least as far from the mean as observed, on either side.
    distance = abs(observed - mean)
    s = np.arange(counts.size)
    p = counts[np.abs(s - mean) >= distance - 1e-9].sum() / total
    return SignedRank(w_plus, float(min(1.0, p)), int(n), zeros)
