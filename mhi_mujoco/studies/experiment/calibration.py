"""From measures to reports and thresholds, and the calibration of the detector's level.

A trial is reported when its measure exceeds its subject's level times its report
quantile (``_reports``; the quantiles: ``analysis.report_quantiles``); a
subject's threshold follows from its reports by the protocol's rule
(``subject_thresholds``). ``fit_level`` finds the level whose raw-condition mean threshold
is nearest the target (``annoyance.calibrate_*``), every candidate at once for the rule's
mean (``rule_means``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.thresholds import (
    FAILED_TRIAL,
    PRIMARY_DISTRIBUTION,
    Threshold,
    below_grid,
    fit_tolerances,
    stiffness_threshold,
    threshold_index,
    threshold_interval,
)
from mhi_mujoco.physics.failures import Failure

if TYPE_CHECKING:  # for annotations only: at run time it would lengthen the chains of imports
    from mhi_mujoco.studies.experiment.plan import Trial


def subject_thresholds(
    trials: Sequence[Trial],
    reports: np.ndarray,
    grid: np.ndarray,
    condition: str,
    nsubjects: int,
    rule: str = "first_report",
) -> list:
    """Threshold of every subject in one condition, from the per-trial reports, by
    ``rule`` (``protocol.threshold_rule``).

    ``reports`` holds 1 (annoyed), 0 (not) or -1 (the trial failed: no report). A subject
    with a failed trial in the condition has no threshold there (NaN, case
    ``failed_trial``): the failed stiffness might have been the first annoying one.
    """
    table = np.zeros((nsubjects, len(grid)), dtype=np.int8)
    for trial, report in zip(trials, reports, strict=True):
        if trial.condition == condition:
            table[trial.subject, trial.stiffness_index] = report
    return [
        Threshold(math.nan, (FAILED_TRIAL,))
        if (row < 0).any()
        else stiffness_threshold(grid, row > 0, rule)
        for row in table
    ]


def _reports(
    measure: np.ndarray,
    level: float,
    sensitivity: np.ndarray,
    failures: Sequence[Failure],
    quantile: np.ndarray | None = None,
) -> np.ndarray:
    """1 (annoyed) or 0 per trial, and -1 for the trials that failed.

    A trial is reported when its measure exceeds the subject's level (``level`` times its
    ``sensitivity``) times its ``quantile`` (see ``report_quantiles``; None: the step
    function, 1 everywhere).
    """
    q = 1.0 if quantile is None else quantile
    reports = (measure > level * sensitivity * q).astype(np.int8)
    reports[[f.trial for f in failures]] = -1
    return reports


def raw_mean_threshold(
    trials: Sequence[Trial],
    reports: np.ndarray,
    grid: np.ndarray,
    nsubjects: int,
    estimator: str,
    rule: str = "first_report",
) -> float:
    """The raw condition's mean threshold by ``estimator``: ``"rule"`` (the mean of the
    paper's rule, the edges imputed) or ``"mle"`` (the interval-censored maximum
    likelihood mean, ``PRIMARY_DISTRIBUTION``; where its likelihood has no maximum, the
    rule's mean stands in). NaN (``rule``) where no subject has a threshold."""
    rows = subject_thresholds(trials, reports, grid, "raw", nsubjects, rule)
    return _mean_threshold(rows, grid, estimator)


def _mean_threshold(rows: Sequence[Threshold], grid: np.ndarray, estimator: str) -> float:
    values = [r.value for r in rows]
    rule = float(np.nanmean(values)) if np.isfinite(values).any() else math.nan
    if estimator == "rule" or not math.isfinite(rule):
        return rule
    intervals = [threshold_interval(r, grid) for r in rows]
    fit = fit_tolerances(intervals, PRIMARY_DISTRIBUTION, standard_error=False)
    return fit.mean if math.isfinite(fit.mean) else rule


def fit_level(
    trials: Sequence[Trial],
    measure: np.ndarray,
    sensitivity: np.ndarray,
    grid: np.ndarray,
    nsubjects: int,
    target_n_per_mm: float,
    failures: Sequence[Failure] = (),
    *,
    quantile: np.ndarray | None = None,
    estimator: str = "rule",
    tie: str = "lowest",
    rule: str = "first_report",
) -> float:
    """The annoyance level whose raw-condition mean threshold is nearest the target.

    Only raw trials are looked at. Thresholds rise in steps with the level, so the
    candidates are the levels at which some raw trial changes its report (its measure
    over its subject's sensitivity and report quantile); among equally near ones the
    smallest is kept, and of the plateau of levels that give its raw mean (they differ in
    raw reports that do not move it) ``tie`` picks one (``plateau_level``): the raw
    condition cannot tell them apart, but the prediction for the others depends on it.
    The mean is ``raw_mean_threshold``'s by ``estimator``. For ``"rule"`` every candidate
    is tried (subjects annoyed already at the lowest stiffness count as the rule enters
    them, one grid step below it). For ``"mle"``, whose every evaluation is a fit, a
    bisection finds where the mean crosses the target, and the nearest of the three
    candidates either side of the crossing is taken. Each subject's interval can only
    move up as the level rises, but the fitted mean need not follow everywhere (a
    log-normal's mean exp(μ + σ²/2) can fall when a low interval moves up and narrows
    the spread), so another crossing
    elsewhere may be as near: the fit is near the target, not necessarily the nearest.
    """
    q = np.ones(len(trials)) if quantile is None else np.asarray(quantile, dtype=float)
    critical = _critical_levels(trials, measure, sensitivity, q)
    candidates = np.concatenate([[critical[0] * 0.5], critical * (1 + 1e-9)])
    known: dict[tuple, float] = {}  # the mean by the subjects' thresholds: a fit is slow
    if estimator == "rule":  # every candidate at once (``rule_means``)
        per_trial = measure / (sensitivity * q)
        means = rule_means(trials, per_trial, failures, grid, candidates, rule, nsubjects)
        finite = np.where(np.isfinite(means), means, math.inf)
        by_level = dict(zip(candidates.tolist(), finite.tolist(), strict=True))

    def mean(level: float) -> float:
        if estimator == "rule":
            return by_level[float(level)]
        reports = _reports(measure, level, sensitivity, failures, q)
        rows = subject_thresholds(trials, reports, grid, "raw", nsubjects, rule)
        key = tuple(rows)
        if key not in known:
            value = _mean_threshold(rows, grid, estimator)
            known[key] = value if math.isfinite(value) else math.inf
        return known[key]

    if estimator == "rule":
        indices = range(len(candidates))
    else:
        low = _first_reaching(mean, candidates, target_n_per_mm)
        indices = range(max(low - 3, 0), min(low + 4, len(candidates)))
    best, best_gap = indices[0], math.inf
    for index in indices:
        gap = abs(mean(candidates[index]) - target_n_per_mm)
        if gap < best_gap - 1e-12:
            best, best_gap = index, gap
    # The plateau: the levels whose raw mean is the same (the raw reports cannot tell
    # them apart), from candidate ``first`` to ``last``; which of them is taken is ``tie``.
    first, last = best, best
    while first > 0 and mean(candidates[first - 1]) == mean(candidates[best]):
        first -= 1
    while last + 1 < len(candidates) and mean(candidates[last + 1]) == mean(candidates[best]):
        last += 1
    return plateau_level(critical, first, last, tie)


def rule_means(
    trials: Sequence[Trial],
    critical: np.ndarray,
    failures: Sequence[Failure],
    grid: np.ndarray,
    levels: np.ndarray,
    rule: str,
    nsubjects: int | None = None,
) -> np.ndarray:
    """The raw condition's mean rule threshold at each of ``levels`` at once: what
    ``raw_mean_threshold(..., "rule")`` gives for the reports at each level.

    ``critical``: per trial, the level below which it is reported (its measure over its
    subject's sensitivity and report quantile). A subject with a failed raw trial has no
    threshold; a cell the protocol did not show is not reported; NaN where no subject has
    a threshold. ``nsubjects``: the panel's size (None: the largest subject index + 1; a
    subject without raw trials is never annoyed, at the top of the grid).
    """
    subjects = 1 + max(t.subject for t in trials) if nsubjects is None else nsubjects
    table = np.full((subjects, len(grid)), -np.inf)  # never reported
    failed = np.zeros(subjects, dtype=bool)
    failed_trials = {f.trial for f in failures}
    for i, trial in enumerate(trials):
        if trial.condition == "raw":
            table[trial.subject, trial.stiffness_index] = critical[i]
            failed[trial.subject] |= i in failed_trials
    table = np.where(np.isnan(table), -np.inf, table)
    step = max(1, 4_000_000 // table.size)  # candidates per block: a few MB at a time
    means = np.full(len(levels), np.nan)
    for start in range(0, len(levels), step):
        block = np.asarray(levels[start : start + step], dtype=float)
        index = threshold_index(table[None] > block[:, None, None], rule)
        values = np.where(index >= 0, grid[index.clip(0)], below_grid(grid))
        values = values[:, ~failed]
        if values.shape[1]:
            means[start : start + step] = values.mean(axis=1)
    return means


def _critical_levels(
    trials: Sequence[Trial], measure: np.ndarray, sensitivity: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """The levels at which some raw trial changes its report, sorted, positive.

    Raises:
      ScenarioError: no raw condition, or no raw trial with anything to feel.
    """
    raw = np.array([t.condition == "raw" for t in trials])
    raw &= np.isfinite(measure)  # failed trials have no measure
    if not raw.any():
        raise ScenarioError(
            "annoyance.level_n = 0 asks for a fit on the raw condition, "
            "but protocol.conditions has no raw; give annoyance.level_n"
        )
    critical = np.unique(measure[raw] / (sensitivity[raw] * q[raw]))
    critical = critical[np.isfinite(critical) & (critical > 0)]
    if critical.size == 0:
        raise ScenarioError(
            "annoyance.level_n = 0 asks for a fit on the raw condition, but no raw trial "
            "had anything to feel (no steady contact); give annoyance.level_n"
        )
    return critical


def _first_reaching(mean, candidates: np.ndarray, target: float) -> int:
    """By bisection, the first candidate level whose raw mean reaches ``target`` (the
    last one if none does)."""
    low, high = 0, len(candidates) - 1
    if mean(candidates[high]) < target:
        low = high
    while low < high:
        middle = (low + high) // 2
        if mean(candidates[middle]) >= target:
            high = middle
        else:
            low = middle + 1
    return low


def plateau_level(critical: np.ndarray, first: int, last: int, tie: str) -> float:
    """A level on the plateau of candidates ``first`` to ``last`` (see ``fit_level``).

    Candidate i > 0 stands for the levels [critical[i − 1], critical[i]) (a trial is
    reported when its critical value exceeds the level), candidate 0 for [0, critical[0]),
    the last one for [critical[-1], ∞). ``tie``: ``"lowest"`` the plateau's lowest level,
    ``"highest"`` its highest, ``"middle"`` the geometric middle of the two (the lowest
    where the plateau is unbounded).
    """
    lower = critical[first - 1] if first > 0 else 0.0
    upper = critical[last] if last < len(critical) else math.inf
    lowest = lower * (1 + 1e-9) if first > 0 else critical[0] * 0.5
    if tie == "lowest" or not math.isfinite(upper) or lower == 0.0:
        if tie == "highest" and math.isfinite(upper):
            return float(upper * (1 - 1e-9))
        return float(lowest)
    if tie == "highest":
        return float(upper * (1 - 1e-9))
    return float(math.sqrt(lower * upper))
