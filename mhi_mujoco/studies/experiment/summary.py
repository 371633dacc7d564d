"""An experiment's ``results.json``: the thresholds, their statistics and the population
model, from a finished :class:`~mhi_mujoco.studies.experiment.analysis.ExperimentResult`."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from mhi_mujoco.core.validation import finite_or_none
from mhi_mujoco.estimators.registry import get_estimator
from mhi_mujoco.perception.noise_free import felt_ratio, true_midpoints
from mhi_mujoco.perception.thresholds import (
    ANNOYED_AT_LOWEST,
    NEVER_ANNOYED,
    OTHER_DISTRIBUTION,
    PRIMARY_DISTRIBUTION,
    IntervalFit,
    difference_interval,
    fit_interval_censored,
    fit_tolerances,
    mean_sem,
    spread,
    threshold_interval,
    wilcoxon_signed_rank,
)
from mhi_mujoco.studies.experiment.analysis import (
    ExperimentResult,
    detector_measure,
    fit_population_of,
)
from mhi_mujoco.studies.experiment.config import PAPER_TABLE_2, resolved_dict

__all__ = ["resolved_dict", "summarize_experiment"]  # resolved_dict: config's, re-exported

THRESHOLD_RULE_HOW = {
    "first_report": "the largest stiffness below the first one reported annoying",
    "largest_unreported": "the largest stiffness not reported annoying",
}
_ESTIMATORS = {
    "mle": f"the interval-censored maximum-likelihood mean, {PRIMARY_DISTRIBUTION}",
    "rule": "the mean of the paper's rule, the edges imputed",
}


def fit_dict(fit: IntervalFit) -> dict[str, Any]:
    """An ``IntervalFit`` as JSON data (None for what could not be estimated)."""
    return {
        k: finite_or_none(v) if isinstance(v, float) else v
        for k, v in dataclasses.asdict(fit).items()
    }


def condition_summary(condition: str, rows: list, grid) -> dict[str, Any]:
    """One condition's entry of ``thresholds_n_per_mm``: the rule's statistics and the MLE.

    ``mean``, ``sem``, ``median`` and ``sd`` are over the rule's per-subject thresholds
    (the edges imputed or censored, see ``thresholds``); ``censored_below`` and
    ``censored_above`` count those edges; ``mle`` (and ``mle_normal``) fit the subjects'
    tolerance intervals (``threshold_interval``) by maximum likelihood. Subjects without a
    threshold (a failed trial) are left out of all of them.
    """
    values = [r.value for r in rows]
    mean, sem, n = mean_sem(values)
    median, sd = spread(values)
    cases: dict[str, list[int]] = {}
    for subject, row in enumerate(rows):
        for case in row.cases:
            cases.setdefault(case, []).append(subject)
    intervals = [threshold_interval(r, grid) for r in rows]
    return {
        "mean": finite_or_none(mean),
        "sem": finite_or_none(sem),
        "n": n,
        "per_subject": [finite_or_none(v) for v in values],
        "edge_cases": cases,
        "oracle": bool(getattr(get_estimator(condition), "uses_ground_truth", False)),
        "median": finite_or_none(median),
        "sd": finite_or_none(sd),
        "censored_below": len(cases.get(ANNOYED_AT_LOWEST, [])),
        "censored_above": len(cases.get(NEVER_ANNOYED, [])),
        "mle": fit_dict(fit_tolerances(intervals, PRIMARY_DISTRIBUTION)),
        "mle_normal": fit_dict(fit_tolerances(intervals, OTHER_DISTRIBUTION)),
    }


def paired_mle(raw: list, smoother: list, grid) -> dict[str, Any]:
    """The normal MLE of the per-subject smoother − raw differences' intervals.

    Each difference lies in ``(lo_s − hi_r, hi_s − lo_r)`` (``difference_interval``); a
    subject without a threshold in either condition is left out.
    """
    intervals = [
        difference_interval(threshold_interval(r, grid), threshold_interval(s, grid))
        for r, s in zip(raw, smoother, strict=True)
    ]
    lower, upper = (np.array([iv[i] for iv in intervals]) for i in (0, 1))
    return fit_dict(fit_interval_censored(lower, upper, "normal"))


def summarize_experiment(
    result: ExperimentResult, *, predictive: dict[str, Any] | None = None
) -> dict[str, Any]:
    """``results.json``: thresholds, ratio, paired comparison, the paper's values, timing,
    and ``predictive``, each headline's distribution over re-drawn panels
    (``predictive.panel_predictive``, which the experiment's files run; None: none)."""
    cfg, thresholds = result.cfg, result.thresholds
    grid = cfg.protocol.stiffness_grid()
    summary: dict[str, Any] = {
        "experiment": cfg.name,
        "thresholds_n_per_mm": {
            condition: condition_summary(condition, rows, grid)
            for condition, rows in thresholds.items()
        },
    }
    means = {c: d["mean"] for c, d in summary["thresholds_n_per_mm"].items()}
    for entry in summary["thresholds_n_per_mm"].values():
        raw_mean = means.get("raw")
        entry["ratio_to_raw"] = (
            finite_or_none(entry["mean"] / raw_mean)
            if raw_mean and entry["mean"] is not None
            else None
        )
    summary |= comparison_summary(result, summary["thresholds_n_per_mm"])
    summary["paper"] = {c: {"mean": m, "sem": s} for c, (m, s) in PAPER_TABLE_2.items()} | {
        "ratio": PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0]
    }
    summary["calibration"] = calibration_summary(result)
    summary["psychometric"] = {
        "shape": cfg.panel.psychometric,
        "width_db": None if cfg.panel.psychometric == "step" else cfg.panel.psychometric_width_db,
        "how": (
            "each report a seeded random event, reported when its uniform draw is below "
            "p_report (trials.csv), the psychometric function of the felt measure"
        ),
    }
    summary["threshold_rule"] = {
        "name": cfg.protocol.threshold_rule,
        "how": THRESHOLD_RULE_HOW[cfg.protocol.threshold_rule],
    }
    summary["population"] = fit_population_of(result).to_dict()
    summary["noise_free"] = noise_free_summary(result)
    summary["other_detectors"] = result.other_detectors
    # The ratio's predictive interval over the unknowns: filled by a prior study
    # (``--prior``, see ``studies.prior.study``); None when none was run.
    summary["prediction_interval"] = None
    summary["panel_predictive"] = predictive
    return summary | run_summary(result)


def comparison_summary(result: ExperimentResult, conditions: dict[str, Any]) -> dict[str, Any]:
    """``ratio``, ``ratio_mle`` and ``paired``: smoother against raw (None without both)."""
    thresholds, grid = result.thresholds, result.cfg.protocol.stiffness_grid()
    if not {"raw", "smoother"} <= set(thresholds):
        return {"ratio": None, "ratio_mle": None, "paired": None}
    raw = np.array([r.value for r in thresholds["raw"]])
    smooth = np.array([r.value for r in thresholds["smoother"]])
    both = np.isfinite(raw) & np.isfinite(smooth)
    mean_raw, mean_smooth = conditions["raw"]["mean"], conditions["smoother"]["mean"]
    mle_raw, mle_smooth = conditions["raw"]["mle"]["mean"], conditions["smoother"]["mle"]["mean"]
    difference = smooth[both] - raw[both]
    test = wilcoxon_signed_rank(difference)
    d_mean, d_sem, _ = mean_sem(difference)
    return {
        "ratio": (
            finite_or_none(mean_smooth / mean_raw) if mean_raw and mean_smooth is not None else None
        ),
        "ratio_mle": (
            finite_or_none(mle_smooth / mle_raw) if mle_raw and mle_smooth is not None else None
        ),
        "paired": {
            "test": (
                "Wilcoxon signed-rank, two-sided, zero differences dropped "
                "(scipy.stats.wilcoxon: exact without ties; with tied magnitudes, all 2^n "
                "sign assignments up to n = 13, beyond that the untied exact distribution)"
            ),
            "per_subject_difference": [finite_or_none(v) for v in smooth - raw],
            "mean_difference": finite_or_none(d_mean),
            "sem_difference": finite_or_none(d_sem),
            "statistic_w_plus": test.statistic,
            "p_value": test.p_value,
            "n": test.n,
            "zero_differences": test.zeros,
            "subjects_smoother_at_least_raw": int(np.count_nonzero(difference >= 0)),
            "subjects_compared": int(both.sum()),
            "mle_difference": paired_mle(thresholds["raw"], thresholds["smoother"], grid),
        },
    }


def calibration_summary(result: ExperimentResult) -> dict[str, Any]:
    """``calibration``: the annoyance level, and how (and to what estimand) it was fitted."""
    annoyance, fitted = result.cfg.annoyance, result.level_fitted
    return {
        "constant": (
            "annoyance level [N of sensation-weighted force ripple]"
            if annoyance.measure == "felt"
            else f"annoyance level [the {annoyance.measure} detector's measure]"
        ),
        "value": result.level_n,
        "fitted": fitted,
        "how": (
            f"fitted on the raw condition only, so that the raw mean threshold "
            f"({_ESTIMATORS[annoyance.calibrate_estimator]}) is the nearest "
            f"achievable to {annoyance.calibrate_to_n_per_mm} N/mm (the paper's); "
            f"the smoother condition is a prediction"
        )
        if fitted
        else "given in the experiment file (annoyance.level_n)",
        "estimator": annoyance.calibrate_estimator if fitted else None,
        # What the target is a value of: the paper's 0.525 N/mm is a mean of rule
        # thresholds, so "rule" aims at the same quantity (the default).
        "estimand": _ESTIMATORS[annoyance.calibrate_estimator] if fitted else None,
        "estimand_matches_paper": annoyance.calibrate_estimator == "rule" if fitted else None,
        "tie": annoyance.calibrate_tie if fitted else None,
        "measure": annoyance.measure,
    }


def run_summary(result: ExperimentResult) -> dict[str, Any]:
    """The failed trials, the timing, the subjects and the resolved configuration."""
    measures = result.measures
    return {
        "failed_trials": [
            {
                **f.to_dict(),
                "subject": result.trials[f.trial].subject,
                "condition": result.trials[f.trial].condition,
                "stiffness_n_per_mm": result.trials[f.trial].stiffness_n_per_mm,
            }
            for f in measures.failures
        ],
        "trials": len(result.trials),
        "wall_time_s": measures.wall_time_s,
        "floor_wall_time_s": measures.floor_wall_time_s,
        "overhead_vs_floor": (
            measures.wall_time_s / measures.floor_wall_time_s - 1
            if measures.floor_wall_time_s
            else None
        ),
        "subjects": [dataclasses.asdict(s) for s in result.subjects],
        "resolved": resolved_dict(result.cfg),
    }


def noise_free_summary(result: ExperimentResult) -> dict[str, Any]:
    """``noise_free``: the per-trial felt-vibration ratio raw / smoother and the subjects'
    true 50 % points (see the module ``noise_free``), beside the rule's compressed
    numbers."""
    cfg = result.cfg
    grid = cfg.protocol.stiffness_grid()
    measure = detector_measure(result.measures, cfg.annoyance.measure)
    sensitivity = np.array([s.sensitivity for s in result.subjects])
    conditions = cfg.protocol.conditions
    out: dict[str, Any] = {
        "measure": cfg.annoyance.measure,
        "felt_ratio_raw_over_smoother": felt_ratio(
            result.trials, measure, len(result.subjects), len(grid)
        )
        if {"raw", "smoother"} <= set(conditions)
        else None,
        "true_midpoints": true_midpoints(
            result.trials, measure, result.level_n, sensitivity, grid, conditions
        ),
    }
    # Where each subject's true 50 % point lies against the interval the interval-censored
    # fit takes to hold its tolerance, [k_first-1, k_first): with random reports it is
    # mostly above it (the first report comes early), so that fit inherits the rule's bias.
    for condition, entry in out["true_midpoints"]["conditions"].items():
        counts = {"below": 0, "inside": 0, "above": 0}
        for point, row in zip(entry["per_subject"], result.thresholds[condition], strict=True):
            low, high = threshold_interval(row, grid)
            if point is None or not np.isfinite(low):
                continue
            counts["below" if point < low else "inside" if point < high else "above"] += 1
        entry["against_first_report_interval"] = counts
    return out
