"""What an experiment's effect is before the reports and the grid compress it.

Two quantities stand beside the rule's threshold ratio, so that a reader sees how much of
the smoother's effect the first-report rule and the 30-step grid keep:

- **The per-trial felt-vibration ratio** (``felt_ratio``): the detector's measure of a raw
  trial over that of the smoothed trial with the same subject, stiffness and touch (the
  two share their seed, see ``experiment.protocol.plan_trials``). It is a property of the filter
  under the detector's weighting and of nothing the panel decides.
- **The subjects' true 50 % points** (``true_midpoints``): for each subject and
  condition, the stiffness at which the felt measure equals the subject's own level
  (the annoyance level times its sensitivity), where its report probability is 50 %.
  The measure grows with stiffness about as a power law, so each subject's 30 measures
  per condition are fitted by least squares in log-log (measure = a·k^α) and the law
  solved for the level; a point may lie outside the grid (it is not censored: it is what
  the subject's detector says, not what its reports show). Their mean per condition and
  the ratio of the means are what a noise-free observer with a dense grid would report;
  with a common exponent α the ratio is the felt ratio to the power 1/α.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

# Fewer measures than this with something to feel leave a subject's law undetermined.
_MIN_POINTS = 3


def _table(trials: Sequence, values: np.ndarray, condition: str, shape: tuple[int, int]):
    """``values`` of one condition's trials as a (subjects, stiffnesses) table, NaN where
    there is no such trial."""
    table = np.full(shape, np.nan)
    for trial, value in zip(trials, values, strict=True):
        if trial.condition == condition:
            table[trial.subject, trial.stiffness_index] = value
    return table


def _quantiles(values: np.ndarray) -> dict[str, Any]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"median": None, "p5": None, "p95": None, "n": 0}
    p5, median, p95 = np.percentile(values, [5, 50, 95])
    return {"median": float(median), "p5": float(p5), "p95": float(p95), "n": int(values.size)}


def felt_ratio(
    trials: Sequence,
    measure: np.ndarray,
    nsubjects: int,
    nstiffness: int,
    reference: str = "raw",
    other: str = "smoother",
) -> dict[str, Any]:
    """The per-trial ratio of the felt measure, ``reference`` over ``other``.

    Args:
      trials: the experiment's trials (``experiment.protocol.Trial``).
      measure: the detector's measure per trial [N]; NaN for a failed trial.
      nsubjects, nstiffness: the panel's and the grid's size.
      reference, other: the conditions compared.

    Returns:
      ``median``, ``p5``, ``p95`` and ``n`` over the pairs where both trials have
      something to feel (a positive, finite measure).
    """
    shape = (nsubjects, nstiffness)
    a = _table(trials, measure, reference, shape)
    b = _table(trials, measure, other, shape)
    both = (a > 0) & (b > 0)
    return _quantiles(np.where(both, a / np.where(both, b, 1.0), np.nan).ravel())


def power_law(stiffness: np.ndarray, measure: np.ndarray) -> tuple[float, float]:
    """Least-squares fit of ln(measure) = ln(a) + α·ln(k) over the points with a positive,
    finite measure: (ln a, α); NaNs with fewer than three such points."""
    keep = np.isfinite(measure) & (measure > 0)
    if np.count_nonzero(keep) < _MIN_POINTS:
        return math.nan, math.nan
    alpha, log_a = np.polyfit(np.log(stiffness[keep]), np.log(measure[keep]), 1)
    return float(log_a), float(alpha)


def true_midpoints(
    trials: Sequence,
    measure: np.ndarray,
    level_n: float,
    sensitivity: np.ndarray,
    grid: np.ndarray,
    conditions: Sequence[str],
) -> dict[str, Any]:
    """Each subject's true 50 % point per condition, their means and the ratio.

    Args:
      trials: the experiment's trials.
      measure: the detector's measure per trial [N].
      level_n: the panel's annoyance level [N].
      sensitivity: each subject's sensitivity factor, (subjects,).
      grid: the stiffness grid [N/mm].
      conditions: the conditions to report.

    Returns:
      Per condition: ``per_subject`` [N/mm], their ``mean`` and ``median``, the median
      ``exponent`` α and how many points lie ``outside_grid``; and ``ratio`` (mean
      smoother over mean raw) where both are there.
    """
    shape = (len(sensitivity), len(grid))
    out: dict[str, Any] = {"conditions": {}}
    for condition in conditions:
        table = _table(trials, measure, condition, shape)
        points, exponents = [], []
        for subject, row in enumerate(table):
            log_a, alpha = power_law(grid, row)
            target = math.log(level_n * sensitivity[subject])
            ok = math.isfinite(alpha) and alpha > 0
            points.append(math.exp((target - log_a) / alpha) if ok else math.nan)
            exponents.append(alpha)
        points_a = np.array(points)
        finite = points_a[np.isfinite(points_a)]
        out["conditions"][condition] = {
            "per_subject": [None if not math.isfinite(p) else float(p) for p in points],
            "mean": float(finite.mean()) if finite.size else None,
            "median": float(np.median(finite)) if finite.size else None,
            "exponent": float(np.nanmedian(exponents)) if np.isfinite(exponents).any() else None,
            "outside_grid": int(np.count_nonzero((finite < grid[0]) | (finite > grid[-1]))),
        }
    means = {c: d["mean"] for c, d in out["conditions"].items()}
    raw, smoother = means.get("raw"), means.get("smoother")
    out["ratio"] = smoother / raw if raw and smoother is not None else None
    return out
