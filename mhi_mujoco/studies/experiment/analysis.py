"""An experiment's analysis: its simulated trials detected, calibrated and thresholded
(``analyse``, into an ``ExperimentResult``), the same with the other detectors, and the
population psychometric model fitted to every report (``fit_population_of``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from mhi_mujoco.core.validation import finite_or_none
from mhi_mujoco.perception.annoyance import report_probability, report_quantile
from mhi_mujoco.perception.detectors import DETECTORS
from mhi_mujoco.perception.panel import Subject, draw_panel
from mhi_mujoco.perception.population import PopulationFit, fit_population
from mhi_mujoco.perception.thresholds import (
    PRIMARY_DISTRIBUTION,
    fit_tolerances,
    mean_sem,
    threshold_interval,
)
from mhi_mujoco.physics.failures import Failure
from mhi_mujoco.studies.experiment.calibration import (
    _reports,
    fit_level,
    subject_thresholds,
)

if TYPE_CHECKING:  # annotations only: at run time they would lengthen the chains of imports
    from mhi_mujoco.studies.experiment.config import ExperimentCfg
    from mhi_mujoco.studies.experiment.plan import Trial, TrialMeasures


def report_quantiles(cfg: ExperimentCfg, trials: Sequence[Trial]) -> np.ndarray:
    """Per trial, the measure relative to the subject's level above which its draw makes a
    report (``annoyance.report_quantile``; 1 for every trial under the ``step`` function)."""
    draws = np.array([t.report_draw for t in trials])
    return report_quantile(draws, cfg.panel.psychometric, cfg.panel.psychometric_width_db)


def detector_measure(measures: TrialMeasures, name: str) -> np.ndarray:
    """The per-trial measure of the detector ``annoyance.measure`` = ``name``."""
    return measures.detected[name]


@dataclasses.dataclass(frozen=True)
class ExperimentResult:
    cfg: ExperimentCfg
    subjects: list[Subject]
    trials: list[Trial]
    measures: TrialMeasures
    level_n: float
    level_fitted: bool
    reports: np.ndarray
    thresholds: dict[str, list]  # condition -> per-subject Threshold
    recorded_subjects: list[int]
    other_detectors: dict[str, dict[str, Any]]  # the same fit with other measures
    report_probability: np.ndarray  # p of each trial's report (NaN: failed)


def _detect(
    cfg: ExperimentCfg,
    trials: Sequence[Trial],
    measure: np.ndarray,
    sensitivity: np.ndarray,
    quantile: np.ndarray,
    failures: Sequence[Failure],
    nsubjects: int,
) -> tuple[float, bool, np.ndarray, dict[str, list]]:
    """Level (fitted or given), reports and per-subject thresholds for one measure."""
    grid = cfg.protocol.stiffness_grid()
    fitted = cfg.annoyance.level_n == 0.0
    level = (
        fit_level(
            trials,
            measure,
            sensitivity,
            grid,
            nsubjects,
            cfg.annoyance.calibrate_to_n_per_mm,
            failures,
            quantile=quantile,
            estimator=cfg.annoyance.calibrate_estimator,
            tie=cfg.annoyance.calibrate_tie,
            rule=cfg.protocol.threshold_rule,
        )
        if fitted
        else cfg.annoyance.level_n
    )
    reports = _reports(measure, level, sensitivity, failures, quantile)
    thresholds = {
        c: subject_thresholds(trials, reports, grid, c, nsubjects, cfg.protocol.threshold_rule)
        for c in cfg.protocol.conditions
    }
    return level, fitted, reports, thresholds


def _other_detectors(
    cfg: ExperimentCfg,
    trials: Sequence[Trial],
    measures: TrialMeasures,
    sensitivity: np.ndarray,
    quantile: np.ndarray,
    nsubjects: int,
    mle: bool = True,
) -> dict[str, dict[str, Any]]:
    """The same panel, reports and fit with each of the other built-in detectors (than
    ``annoyance.measure``), each fitted on raw: the rule's mean per condition
    and the ratio, and (``mle``) the interval-censored ratio."""
    out: dict[str, dict[str, Any]] = {}
    if "raw" not in cfg.protocol.conditions:
        return out
    # Each measure's level is fitted, even where the experiment gives its own (which is
    # in the units of its own measure).
    cfg = dataclasses.replace(cfg, annoyance=dataclasses.replace(cfg.annoyance, level_n=0.0))
    grid = cfg.protocol.stiffness_grid()
    for name in DETECTORS.builtin():
        if name == cfg.annoyance.measure:
            continue
        level, _, _, thresholds = _detect(
            cfg, trials, detector_measure(measures, name), sensitivity, quantile,
            measures.failures, nsubjects,
        )  # fmt: skip
        means, mles = {}, {}
        for condition, rows in thresholds.items():
            means[condition] = finite_or_none(mean_sem([r.value for r in rows])[0])
            if not mle:
                continue
            intervals = [threshold_interval(r, grid) for r in rows]
            fit = fit_tolerances(intervals, PRIMARY_DISTRIBUTION, standard_error=False)
            mles[condition] = finite_or_none(fit.mean)
        out[name] = {
            "level": level,
            "mean_n_per_mm": means,
            "ratio": _ratio(means),
            "mle_mean_n_per_mm": mles if mle else None,
            "ratio_mle": _ratio(mles) if mle else None,
        }
    return out


def _ratio(means: dict[str, float | None]) -> float | None:
    smoother, raw = means.get("smoother"), means.get("raw")
    return finite_or_none(smoother / raw) if smoother is not None and raw else None


def analyse(
    cfg: ExperimentCfg,
    trials: Sequence[Trial],
    measures: TrialMeasures,
    recorded: Sequence[int] = (),
    *,
    other_detectors: bool = True,
    subjects: Sequence[Subject] | None = None,
    other_mle: bool = True,
) -> ExperimentResult:
    """Detect, calibrate and threshold an experiment's simulated trials.

    Only the panel's sensitivities, the psychometric function and the detector's
    decision are used here, so the same ``measures`` can be analysed under other values
    of them (``panel.sensitivity_spread_db``, ``panel.psychometric*``,
    ``annoyance.level_n``, ``calibrate_*`` and ``measure``: the panel draws each subject's
    sensitivity after its touch, so those leave the touch, and the simulation, as they
    were). The felt measure's weighting curve (the other ``annoyance`` keys) is applied
    while simulating; ``reweighted`` applies another one to stored force series.
    ``other_detectors``: also fit the other measures (``other_detectors`` of the
    result; a study that only needs this measure skips them; ``other_mle``: with their
    interval-censored fits). ``subjects``: the panel
    (their sensitivities), None for the one ``protocol.seed`` draws (a re-drawn panel,
    ``predictive``, gives its own).
    """
    if subjects is None:
        subjects = draw_panel(cfg.panel, cfg.protocol.subjects, cfg.protocol.seed)
    subjects = list(subjects)
    by_index = {s.index: s for s in subjects}
    sensitivity = np.array([by_index[t.subject].sensitivity for t in trials])
    quantile = report_quantiles(cfg, trials)
    measure = detector_measure(measures, cfg.annoyance.measure)
    level, fitted, reports, thresholds = _detect(
        cfg, trials, measure, sensitivity, quantile, measures.failures, len(subjects)
    )
    probability = report_probability(
        measure, level * sensitivity, cfg.panel.psychometric, cfg.panel.psychometric_width_db
    )
    probability[[f.trial for f in measures.failures]] = np.nan
    others = (
        _other_detectors(cfg, trials, measures, sensitivity, quantile, len(subjects), other_mle)
        if other_detectors
        else {}
    )
    return ExperimentResult(
        cfg, subjects, list(trials), measures, level, fitted, reports, thresholds,
        list(recorded), others, probability,
    )  # fmt: skip


def report_table(
    trials: Sequence[Trial],
    reports: np.ndarray,
    conditions: Sequence[str],
    nsubjects: int,
    nstiffness: int,
) -> np.ndarray:
    """Every report as a (subjects, conditions, stiffnesses) table: 1 annoyed, 0 not, -1
    no report (a failed trial, or a cell the protocol did not show)."""
    table = np.full((nsubjects, len(conditions), nstiffness), -1, dtype=np.int8)
    column = {c: i for i, c in enumerate(conditions)}
    for trial, report in zip(trials, reports, strict=True):
        if trial.condition in column:
            table[trial.subject, column[trial.condition], trial.stiffness_index] = report
    return table


def population_conditions(conditions: Sequence[str]) -> tuple[str, ...]:
    """The conditions the population model is fitted to: raw and smoother together (one
    bivariate fit, so that their ratio's error knows each subject is in both), else the
    first condition alone."""
    if {"raw", "smoother"} <= set(conditions):
        return ("raw", "smoother")
    return (conditions[0],)


def fit_population_of(result: ExperimentResult) -> PopulationFit:
    """The population psychometric model (``population.fit_population``) fitted to every
    report of ``population_conditions``."""
    conditions = population_conditions(result.cfg.protocol.conditions)
    grid = result.cfg.protocol.stiffness_grid()
    nsubjects = len(result.subjects)
    table = report_table(result.trials, result.reports, conditions, nsubjects, len(grid))
    return fit_population(table, grid, conditions=conditions)
