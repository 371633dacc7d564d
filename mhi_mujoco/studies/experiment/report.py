"""What an experiment leaves behind: its results, trials, figure and recording.

``results.json`` (``summarize_experiment``), ``trials.csv`` (``trial_rows``), the figure
and the recording are written together, all or none. While the experiment runs, its
finished chunks are kept in ``OUT/.partial`` (with the resolved configuration they belong
to), so that an interrupted run can be continued with ``--resume`` to the same numbers:
the one writer of every study (``outputs.checkpoint.all_or_none``).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.outputs.progress import Progress, SessionTimes, overall, say_resuming, shown
from mhi_mujoco.outputs.recording.experiment import write_experiment_recording
from mhi_mujoco.studies.executors import started
from mhi_mujoco.studies.experiment.analysis import ExperimentResult
from mhi_mujoco.studies.experiment.figure import thresholds_figure
from mhi_mujoco.studies.experiment.predictive import panel_predictive
from mhi_mujoco.studies.experiment.protocol import run_experiment
from mhi_mujoco.studies.experiment.summary import resolved_dict, summarize_experiment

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


class Companion(Protocol):
    """A study run around an experiment by :func:`run_experiment_files`.

    Attributes:
      files: the names of the files it writes beside the experiment's.
    """

    files: tuple[str, ...]

    def run(
        self, cfg, *, executor, nthread: int, progress: bool, times=None
    ) -> ExperimentResult | None:
        """Run the study around ``cfg`` (with an overall bar where ``progress``, adding
        its trials to ``times``, an ``outputs.progress.SessionTimes``); return the
        experiment's own result if the study ran it as its baseline, else None."""
        ...

    def add_to(self, summary: dict[str, Any], out: Path) -> dict[Path, Any]:
        """Add the study's keys to ``results.json``'s ``summary``; return its file writers
        (path -> function writing that path)."""
        ...


EXPERIMENT_FILES = ("results.json", "trials.csv", "thresholds.png", "experiment.rrd")


def run_experiment_files(
    cfg,
    out: Path,
    force: bool,
    nthread: int = 0,
    measure_floor: bool = False,
    resume: bool = False,
    start_executor=None,
    companions: Sequence[Companion] = (),
    progress: bool | None = None,
    times: SessionTimes | None = None,
) -> dict[str, Any]:
    """Run an experiment and write its four files into ``out``, all or none.

    Finished chunks are kept in ``out/.partial`` while it runs, so that an interrupted
    run can be continued with ``resume`` (which says first what it found there and what
    is left); the folder goes once the results are written. ``start_executor`` makes the
    executor the chunks run on (None: here, with ``nthread`` threads); it is called once
    the output folder has been checked and shut down at the end. ``companions`` are
    studies run around the experiment, in order (:class:`Companion`; a sensitivity
    study, a prior study): each adds its files beside the experiment's and its keys to
    ``results.json``; the first that runs the experiment itself as its baseline gives the
    result, else the experiment runs alone. ``progress``: one overall bar of the trials
    on stderr (None: where stderr is a terminal; ``outputs.progress``). ``times``: filled
    with this session's parts (trials simulated now and from the checkpoint, the time
    simulating and the time analysing and writing), for the command's last line.
    """
    names = (*EXPERIMENT_FILES, *(name for c in companions for name in c.files))
    show = shown(progress)
    times = times if times is not None else SessionTimes()
    with all_or_none(
        out, names, force=force, resume=resume, identity=resolved_dict(cfg), kind="experiment"
    ) as checkpoint:
        assert checkpoint is not None
        with started(start_executor) as executor, times.simulating():
            result = None
            for companion in companions:
                baseline = companion.run(
                    cfg, executor=executor, nthread=nthread, progress=show, times=times
                )
                result = result if result is not None else baseline
            if result is None:
                run = _Run(out if resume else None, nthread, measure_floor, show, times)
                result = _simulated(cfg, checkpoint, executor, run)
        with times.writing():
            predictive = panel_predictive(result, progress=show)
            summary = summarize_experiment(result, predictive=predictive)
            extra: dict[Path, Any] = {}
            for companion in companions:
                extra |= companion.add_to(summary, out)
            write_all(_experiment_writers(result, summary, out) | extra, folder=out)
    return summary


@dataclasses.dataclass(frozen=True)
class _Run:
    """How :func:`_simulated` runs an experiment."""

    resumed_from: Path | None  # the folder a resumed run continues (None: not resumed)
    nthread: int
    measure_floor: bool
    progress: bool
    times: SessionTimes


def _simulated(cfg, checkpoint: Path, executor, run: _Run) -> ExperimentResult:
    """The experiment run under one overall bar of its trials, which starts at those the
    checkpoint holds; a resumed run says first what it found and what is left."""
    with contextlib.ExitStack() as stack:
        bars: list[Progress] = []

        def on_start(done: int, chunks: int, total: int) -> None:
            if run.resumed_from is not None:
                say_resuming(run.resumed_from, done, total, chunks)
            bar = overall(total, cfg.name, done=done, progress=run.progress, times=run.times)
            bars.append(stack.enter_context(bar))

        def on_chunk(done: int, total: int) -> None:
            bars[0].advance(done - bars[0].done)

        return run_experiment(
            cfg,
            nthread=run.nthread,
            progress=run.progress,
            measure_floor=run.measure_floor,
            on_chunk=on_chunk,
            checkpoint=checkpoint,
            executor=executor,
            on_start=on_start,
        )


def write_experiment(result, out: Path | str, force: bool = False) -> dict[str, Any]:
    """Write the files of a finished :func:`run_experiment` into ``out``, as the
    ``experiment`` command does: ``results.json`` (the returned summary),
    ``trials.csv``, ``thresholds.png`` and ``experiment.rrd``, all or none.

    Args:
      result: what :func:`~mhi_mujoco.studies.experiment.protocol.run_experiment` returned.
      out: the output folder (created if missing).
      force: replace an earlier run's files there.

    Raises:
      OutputError: ``out`` already holds results and ``force`` is not set, or cannot
        be written.
    """
    out = Path(out)
    with all_or_none(out, EXPERIMENT_FILES, force=force):
        summary = summarize_experiment(result, predictive=panel_predictive(result))
        write_all(_experiment_writers(result, summary, out), folder=out)
    return summary


def _experiment_writers(result, summary: dict[str, Any], out: Path) -> dict[Path, Any]:
    """The writers of an experiment's four files."""

    def write_csv(path: Path) -> None:
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=TRIAL_COLUMNS)
            writer.writeheader()
            writer.writerows({k: csv_cell(v) for k, v in row.items()} for row in trial_rows(result))

    return {
        out / "results.json": json_writer(summary),
        out / "trials.csv": write_csv,
        out / "thresholds.png": lambda path: thresholds_figure(result, summary, path),
        out / "experiment.rrd": lambda path: write_experiment_recording(
            result, result.recorded_subjects, path
        ),
    }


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
    """The thresholds side by side with the paper's Table 2, then the other estimates,
    the calibration and the run."""
    return "\n".join(
        [
            *_table_lines(summary),
            *_estimate_lines(summary),
            *_comparison_lines(summary),
            *_run_lines(summary),
        ]
    )


def _table_lines(summary: dict[str, Any]) -> list[str]:
    """The rule's thresholds and ratio beside Table 2's."""
    ours, paper = summary["thresholds_n_per_mm"], summary["paper"]
    names = {"raw": "without smoothing (raw)", "smoother": "with smoothing (smoother)"}
    predictive = (summary.get("panel_predictive") or {}).get("quantities", {})
    lines = [
        f"{summary['experiment']}: {summary['trials']} trials",
        f"  {'STIFFNESS THRESHOLDS [N/mm]':<30}{'this simulation':>18}"
        f"{'90 % of panels':>18}{'paper (Table 2)':>18}",
    ]
    for condition, d in ours.items():
        lines.append(
            f"  {names.get(condition, condition):<30}{threshold_cell(d):>18}"
            f"{_range_cell(predictive.get(f'{condition}_mean'), 3):>18}"
            f"{threshold_cell(paper.get(condition)):>18}"
        )
    if summary["ratio"] is not None:
        lines.append(
            f"  {'ratio with / without':<30}{summary['ratio']:>18.2f}"
            f"{_range_cell(predictive.get('ratio'), 2):>18}{paper['ratio']:>18.2f}"
        )
    return lines + _predictive_lines(summary)


def _range_cell(entry: dict[str, Any] | None, digits: int) -> str:
    """A quantity's 5-95 % range over the re-drawn panels, or "" without them."""
    if not entry or entry.get("p5") is None:
        return ""
    return f"{entry['p5']:.{digits}f}-{entry['p95']:.{digits}f}"


def _predictive_lines(summary: dict[str, Any]) -> list[str]:
    """Where the run and the paper fall among the re-drawn panels."""
    predictive = summary.get("panel_predictive")
    if not predictive:
        return []
    quantities = predictive["quantities"]
    lines = [f"  over {predictive['n_panels']} re-drawn panels, median (5-95 %) and percentiles"]
    names = {
        "ratio": "rule ratio",
        "ratio_mle": "interval-censored MLE ratio",
        "population_ratio": "population model ratio",
        "true_ratio": "true 50 % points' ratio",
    }
    for key, name in names.items():
        d = quantities.get(key)
        if not d or d.get("median") is None:
            continue
        where = (
            "this run has none"
            if d.get("run") is None
            else f"this run {d['run']:.2f} at {d['run_percentile']:.0f}"
        )
        if d.get("paper_percentile") is not None:
            where += f", the paper's {d['paper']:.2f} at {d['paper_percentile']:.1f}"
        if d.get("n_without"):
            where += f" ({d['n_without']} panels without it: a fit with no maximum)"
        lines.append(f"    {name:<28} {d['median']:.2f} ({d['p5']:.2f}-{d['p95']:.2f}); {where}")
    return lines


def _estimate_lines(summary: dict[str, Any]) -> list[str]:
    """The interval-censored MLE, the population model and the noise-free quantities."""
    ours, lines = summary["thresholds_n_per_mm"], []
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
    return lines


def _comparison_lines(summary: dict[str, Any]) -> list[str]:
    """The paired comparison, the edge cases, the calibration, the reports' model and
    the other detectors."""
    ours, lines = summary["thresholds_n_per_mm"], []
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
    return lines


def _run_lines(summary: dict[str, Any]) -> list[str]:
    """The failed trials and the closed loop's overhead (the session's times are the
    command's last line: ``outputs.progress.SessionTimes``)."""
    lines = []
    if summary["failed_trials"]:
        lines.append(
            f"  FAILED TRIALS: {len(summary['failed_trials'])} (their subjects have no "
            "threshold in that condition; see failed_trials in results.json)"
        )
    if summary["floor_wall_time_s"]:
        lines.append(
            f"  closed-loop overhead {100 * summary['overhead_vs_floor']:.0f}% over the "
            "bare-physics floor (the same batches stepped with frozen controls)"
        )
    return lines


def _mean_se(fit: dict[str, Any]) -> str:
    """``mean ± se`` of a fit's dict, or n/a where the likelihood had no maximum."""
    if fit.get("mean") is None:
        return "n/a"
    se = fit.get("se_mean")
    return f"{fit['mean']:.3f} ± {se:.3f}" if se is not None else f"{fit['mean']:.3f}"
