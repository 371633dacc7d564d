"""What an experiment leaves behind: its results, trials, figure and recording.

``results.json`` (``summarize_experiment``), ``trials.csv`` (``trial_rows``), the figure
and the recording are written together, all or none. While the experiment runs, its
finished chunks are kept in ``OUT/.partial`` (with the resolved configuration they belong
to), so that an interrupted run can be continued with ``--resume`` to the same numbers.
"""

from __future__ import annotations

import csv
import dataclasses
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.checkpoint import checkpoint_folder
from mhi_mujoco.estimators.registry import get_estimator
from mhi_mujoco.experiment import (
    PAPER_TABLE_2,
    ExperimentCfg,
    ExperimentResult,
    detector_measure,
    finite_or_none,
    fit_population_of,
    run_experiment,
)
from mhi_mujoco.figures import thresholds_figure
from mhi_mujoco.noise_free import felt_ratio, true_midpoints
from mhi_mujoco.outputs import json_writer, prepare_folder, write_all
from mhi_mujoco.recording.experiment import write_experiment_recording
from mhi_mujoco.thresholds import (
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


def summarize_experiment(result: ExperimentResult) -> dict[str, Any]:
    """``results.json``: thresholds, ratio, paired comparison, the paper's values, timing."""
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
    conditions = list(thresholds)
    summary["ratio"] = None
    summary["ratio_mle"] = None
    summary["paired"] = None
    if {"raw", "smoother"} <= set(conditions):
        raw = np.array([r.value for r in thresholds["raw"]])
        smooth = np.array([r.value for r in thresholds["smoother"]])
        both = np.isfinite(raw) & np.isfinite(smooth)
        mean_raw = summary["thresholds_n_per_mm"]["raw"]["mean"]
        mean_smooth = summary["thresholds_n_per_mm"]["smoother"]["mean"]
        summary["ratio"] = (
            finite_or_none(mean_smooth / mean_raw) if mean_raw and mean_smooth is not None else None
        )
        mle_raw = summary["thresholds_n_per_mm"]["raw"]["mle"]["mean"]
        mle_smooth = summary["thresholds_n_per_mm"]["smoother"]["mle"]["mean"]
        summary["ratio_mle"] = (
            finite_or_none(mle_smooth / mle_raw) if mle_raw and mle_smooth is not None else None
        )
        difference = smooth[both] - raw[both]
        test = wilcoxon_signed_rank(difference)
        d_mean, d_sem, _ = mean_sem(difference)
        summary["paired"] = {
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
        }
    summary["paper"] = {c: {"mean": m, "sem": s} for c, (m, s) in PAPER_TABLE_2.items()} | {
        "ratio": PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0]
    }
    summary["calibration"] = {
        "constant": "annoyance level [N of sensation-weighted force ripple]",
        "value": result.level_n,
        "fitted": result.level_fitted,
        "how": (
            f"fitted on the raw condition only, so that the raw mean threshold "
            f"({_ESTIMATORS[cfg.annoyance.calibrate_estimator]}) is the nearest "
            f"achievable to {cfg.annoyance.calibrate_to_n_per_mm} N/mm (the paper's); "
            f"the smoother condition is a prediction"
        )
        if result.level_fitted
        else "given in the experiment file (annoyance.level_n)",
        "estimator": cfg.annoyance.calibrate_estimator if result.level_fitted else None,
        # What the target is a value of: the paper's 0.525 N/mm is a mean of rule
        # thresholds, so "rule" aims at the same quantity (the default).
        "estimand": _ESTIMATORS[cfg.annoyance.calibrate_estimator] if result.level_fitted else None,
        "estimand_matches_paper": cfg.annoyance.calibrate_estimator == "rule"
        if result.level_fitted
        else None,
        "tie": cfg.annoyance.calibrate_tie if result.level_fitted else None,
        "measure": cfg.annoyance.measure,
    }
    summary["psychometric"] = {
        "shape": cfg.panel.psychometric,
        "width_db": None if cfg.panel.psychometric == "step" else cfg.panel.psychometric_width_db,
        "how": (
            "each report a seeded random event, reported when its uniform draw is below "
            "p_report (trials.csv), the psychometric function of the felt measure"
        ),
    }
    summary["population"] = fit_population_of(result).to_dict()
    summary["noise_free"] = noise_free_summary(result)
    summary["other_detectors"] = result.other_detectors
    # The ratio's predictive interval over the unknowns: filled by a prior study
    # (``--prior``, see ``prior_study``); None when none was run.
    summary["prediction_interval"] = None
    summary["failed_trials"] = [
        {
            **f.to_dict(),
            "subject": result.trials[f.trial].subject,
            "condition": result.trials[f.trial].condition,
            "stiffness_n_per_mm": result.trials[f.trial].stiffness_n_per_mm,
        }
        for f in result.measures.failures
    ]
    measures = result.measures
    summary["trials"] = len(result.trials)
    summary["wall_time_s"] = measures.wall_time_s
    summary["floor_wall_time_s"] = measures.floor_wall_time_s
    summary["overhead_vs_floor"] = (
        measures.wall_time_s / measures.floor_wall_time_s - 1
        if measures.floor_wall_time_s
        else None
    )
    summary["subjects"] = [dataclasses.asdict(s) for s in result.subjects]
    summary["resolved"] = resolved_dict(cfg)
    return summary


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


def resolved_dict(cfg: ExperimentCfg) -> dict[str, Any]:
    """The whole resolved experiment as plain data (what a checkpoint must match)."""
    return {
        "protocol": dataclasses.asdict(cfg.protocol),
        "panel": dataclasses.asdict(cfg.panel),
        "annoyance": dataclasses.asdict(cfg.annoyance),
        "scenario": cfg.scenario.to_dict(),
    }


TRIAL_COLUMNS = (
    "subject",
    "condition",
    "stiffness_n_per_mm",
    "order",
    "annoyed",
    "vibration",
    "vibration_rms_n",
    "vibration_above_100hz_rms_n",
    "force_jump_max_n",
    "force_max_n",
    "subject_level_n",
    "stiffness_index",
    "seed",
    "p_report",
)


def trial_rows(result: ExperimentResult) -> list[dict[str, Any]]:
    """One row per trial for ``trials.csv`` (``vibration`` is the detector's measure)."""
    m = result.measures
    sens = {s.index: s.sensitivity for s in result.subjects}
    return [
        {
            "subject": t.subject,
            "condition": t.condition,
            "stiffness_n_per_mm": round(t.stiffness_n_per_mm, 6),
            "order": t.order,
            "annoyed": int(result.reports[i]),
            "vibration": float(m.felt_vibration_n[i]),
            "vibration_rms_n": float(m.vibration_rms_n[i]),
            "vibration_above_100hz_rms_n": float(m.vibration_above_100hz_rms_n[i]),
            "force_jump_max_n": float(m.force_jump_max_n[i]),
            "force_max_n": float(m.force_max_n[i]),
            "subject_level_n": result.level_n * sens[t.subject],
            "stiffness_index": t.stiffness_index,
            "seed": t.seed,
            "p_report": _probability(result, i),
        }
        for i, t in enumerate(result.trials)
    ]


def _probability(result: ExperimentResult, trial: int) -> float | str:
    """The report's probability of one trial, or "" for a failed trial."""
    p = result.report_probability[trial]
    return "" if np.isnan(p) else float(p)


EXPERIMENT_FILES = ("results.json", "trials.csv", "thresholds.png", "experiment.rrd")


def run_experiment_files(
    cfg,
    out: Path,
    force: bool,
    nthread: int = 0,
    measure_floor: bool = False,
    resume: bool = False,
    start_executor=None,
    study=None,
    overrides: Sequence[str] = (),
    prior=None,
) -> dict[str, Any]:
    """Run an experiment and write its four files into ``out``, all or none.

    Finished chunks are kept in ``out/.partial`` while it runs, so that an interrupted
    run can be continued with ``resume``; the folder goes once the results are written.
    ``start_executor`` makes the executor the chunks run on (None: here, with
    ``nthread`` threads); it is called once the output folder has been checked and shut
    down at the end. With a sensitivity ``study`` (``sensitivity.StudyCfg``), the study
    runs around ``cfg`` (its baseline is this experiment; ``overrides``, the ``--set``
    strings ``cfg`` was loaded with, apply to every variant): ``results.json`` gains
    ``sensitivity`` (with the study's one-at-a-time interval), and its three files are
    written beside the experiment's. With a ``prior`` study (``prior_study.PriorStudyCfg``) too,
    the prior study runs after the experiment (``overrides`` apply to its draws as well):
    ``results.json``'s ``prediction_interval`` is its predictive interval, ``prior`` its
    summary, and its four files are written beside the experiment's. A sensitivity
    study's own interval stays in ``sensitivity``.
    """
    names = EXPERIMENT_FILES
    if study is not None:
        from mhi_mujoco.sensitivity_report import SENSITIVITY_FILES

        names = (*names, *SENSITIVITY_FILES)
    if prior is not None:
        from mhi_mujoco.prior_report import PRIOR_FILES

        names = (*names, *PRIOR_FILES)
    created = prepare_folder(out, names, force or resume)
    checkpoint = checkpoint_folder(
        out, resolved_dict(cfg), kind="experiment", force=force, resume=resume
    )
    tty = sys.stderr.isatty()

    def on_chunk(done: int, total: int) -> None:
        if not tty:
            print(f"  {done} of {total} trials simulated", file=sys.stderr, flush=True)

    try:
        executor = None if start_executor is None else start_executor()
        extra: dict[Path, Any] = {}
        try:
            if study is None:
                result = run_experiment(
                    cfg,
                    nthread=nthread,
                    progress=tty,
                    measure_floor=measure_floor,
                    on_chunk=on_chunk,
                    checkpoint=checkpoint,
                    executor=executor,
                )
            else:
                from mhi_mujoco.sensitivity import run_study
                from mhi_mujoco.sensitivity_report import (
                    print_variant,
                    study_summary,
                    study_writers,
                )

                studied = run_study(
                    study,
                    overrides,
                    baseline=cfg,
                    nthread=nthread,
                    progress=tty,
                    on_variant=print_variant,
                    executor=executor,
                )
                result = studied.baseline
                extra = study_writers(studied, out)
            if prior is not None:
                from mhi_mujoco.prior_report import prior_writers
                from mhi_mujoco.prior_study import run_prior_study

                prior_result = run_prior_study(
                    prior,
                    overrides,
                    nthread=nthread,
                    progress=tty,
                    on_step=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
                    executor=executor,
                )
                prior_summary, writers = prior_writers(prior_result, out)
                extra |= writers
        finally:
            if executor is not None:
                executor.shutdown()
        summary = summarize_experiment(result)
        if study is not None:
            summary["sensitivity"] = study_summary(studied)
        if prior is not None:
            summary["prediction_interval"] = prior_summary["prediction_interval"]
            summary["prior"] = prior_summary

        def write_csv(path: Path) -> None:
            with path.open("w", newline="", encoding="utf-8") as handle:
                writer = csv.DictWriter(handle, fieldnames=TRIAL_COLUMNS)
                writer.writeheader()
                writer.writerows(trial_rows(result))

        write_all(
            {
                out / "results.json": json_writer(summary),
                out / "trials.csv": write_csv,
                out / "thresholds.png": lambda path: thresholds_figure(result, summary, path),
                out / "experiment.rrd": lambda path: write_experiment_recording(
                    result, result.recorded_subjects, path
                ),
                **extra,
            }
        )
        shutil.rmtree(checkpoint)
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()
        raise
    return summary


def threshold_cell(d: dict | None) -> str:
    """A condition's mean ± s.e.m. for the table; ``≥ mean`` where every subject was
    censored at the top of the grid (the mean is then only a lower bound)."""
    if not d or d.get("mean") is None:
        return "n/a"
    if d.get("n") and d.get("censored_above") == d["n"]:
        return f"≥ {d['mean']:.3f}"
    sem = d.get("sem")
    return f"{d['mean']:.3f} ± {sem:.3f}" if sem is not None else f"{d['mean']:.3f}"


def format_experiment(summary: dict[str, Any]) -> str:
    """The thresholds side by side with the paper's Table 2."""
    ours, paper = summary["thresholds_n_per_mm"], summary["paper"]
    names = {"raw": "without smoothing (raw)", "smoother": "with smoothing (smoother)"}

    lines = [
        f"{summary['experiment']}: {summary['trials']} trials",
        f"  {'STIFFNESS THRESHOLDS [N/mm]':<30}{'this simulation':>18}{'paper (Table 2)':>18}",
    ]
    for condition, d in ours.items():
        lines.append(
            f"  {names.get(condition, condition):<30}{threshold_cell(d):>18}"
            f"{threshold_cell(paper.get(condition)):>18}"
        )
    if summary["ratio"] is not None:
        lines.append(
            f"  {'ratio with / without':<30}{summary['ratio']:>18.2f}{paper['ratio']:>18.2f}"
        )
    fits = [f"{condition} {_mean_se(d['mle'])}" for condition, d in ours.items() if d.get("mle")]
    if fits:
        distribution = next(iter(ours.values()))["mle"]["distribution"]
        ratio_mle = summary.get("ratio_mle")
        lines.append(
            f"  interval-censored MLE ({distribution}): "
            + ", ".join(fits)
            + (f"; ratio {ratio_mle:.2f}" if ratio_mle is not None else "")
        )
    population = summary.get("population") or {}
    if population.get("converged"):
        cells = [
            f"{c} {d['mean_n_per_mm']:.3f} ± {d['se_mean_n_per_mm']:.3f}"
            for c, d in population["conditions"].items()
            if d.get("mean_n_per_mm") is not None and d.get("se_mean_n_per_mm") is not None
        ]
        ratio = population.get("ratio")
        low, high = population.get("ratio_95") or (None, None)
        lines.append(
            "  population model (every report): "
            + ", ".join(cells)
            + (f"; ratio {ratio:.2f} (95 % {low:.2f}-{high:.2f})" if ratio and low else "")
            + f"; lapse {population['lapse']['value']:.3f}"
        )
    free = summary.get("noise_free") or {}
    felt = free.get("felt_ratio_raw_over_smoother") or {}
    truth = (free.get("true_midpoints") or {}).get("ratio")
    if felt.get("median") is not None or truth is not None:
        parts = []
        if felt.get("median") is not None:
            parts.append(
                f"felt vibration raw / smoother per trial {felt['median']:.2f} "
                f"(5-95 % {felt['p5']:.2f}-{felt['p95']:.2f})"
            )
        if truth is not None:
            parts.append(f"ratio of the subjects' true 50 % points {truth:.2f}")
        lines.append("  without report noise: " + "; ".join(parts))
    truths = (free.get("true_midpoints") or {}).get("conditions", {})
    placed = [
        f"{c} {n['inside']} inside, {n['above']} above, {n['below']} below"
        for c, d in truths.items()
        if (n := d.get("against_first_report_interval"))
    ]
    if placed:
        lines.append(
            "  subjects' true 50 % points against the first-report interval: " + "; ".join(placed)
        )
    paired = summary["paired"]
    if paired:
        lines.append(
            f"  paired, {paired['subjects_compared']} subjects: smoother − raw = "
            f"{paired['mean_difference']:.3f} ± {paired['sem_difference'] or 0:.3f} N/mm "
            f"(interval-censored MLE {_mean_se(paired['mle_difference'])}), "
            f"{paired['subjects_smoother_at_least_raw']} at least as high; Wilcoxon "
            f"signed-rank W+ = {paired['statistic_w_plus']:g} (n = {paired['n']}), "
            f"p = {paired['p_value']:.2g}"
        )
    for condition, d in ours.items():
        cases = ", ".join(f"{len(v)} {k.replace('_', ' ')}" for k, v in d["edge_cases"].items())
        if cases:
            lines.append(f"  edge cases, {condition}: {cases}")
    cal = summary["calibration"]
    lines.append(
        f"  calibration: annoyance level {cal['value'] * 1e3:.2f} mN, "
        + (f"fitted on raw only ({cal['estimator']} mean)" if cal["fitted"] else "given")
    )
    psychometric = summary["psychometric"]
    lines.append(
        "  reports: "
        + (
            "a hard threshold"
            if psychometric["shape"] == "step"
            else f"seeded, {psychometric['shape']} psychometric function "
            f"{psychometric['width_db']:g} dB wide (25-75 %)"
        )
    )
    others = summary.get("other_detectors") or {}
    ratios = [f"{k} {v['ratio']:.2f}" for k, v in others.items() if v["ratio"] is not None]
    if ratios:
        lines.append(
            "  ratio with other detector measures (each fitted on raw): " + ", ".join(ratios)
        )
    if summary["failed_trials"]:
        lines.append(
            f"  FAILED TRIALS: {len(summary['failed_trials'])} (their subjects have no "
            "threshold in that condition; see failed_trials in results.json)"
        )
    timing = f"  simulated in {summary['wall_time_s']:.1f} s"
    if summary["floor_wall_time_s"]:
        timing += (
            f"; bare-physics floor {summary['floor_wall_time_s']:.1f} s, closed-loop "
            f"overhead {100 * summary['overhead_vs_floor']:.0f}%"
        )
    lines.append(timing)
    return "\n".join(lines)


def _mean_se(fit: dict[str, Any]) -> str:
    """``mean ± se`` of a fit's dict, or n/a where the likelihood had no maximum."""
    if fit.get("mean") is None:
        return "n/a"
    se = fit.get("se_mean")
    return f"{fit['mean']:.3f} ± {se:.3f}" if se is not None else f"{fit['mean']:.3f}"
