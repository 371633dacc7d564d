"""A run of one scenario (or of several estimators side by side): its summary and files.

``run_scenarios`` simulates the trials as one batch and writes ``summary.json`` (a
:class:`~mhi_mujoco.analysis.results.RunSummary`, :func:`run_summary`) and ``run.rrd``
together, all or none; with several estimators also the leaderboard
(``leaderboard.json``, ``leaderboard.csv``, from the summary's trials) and its Pareto
figure (``pareto.png``). ``format_summary`` is what the console shows.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.analysis.leaderboard import trial_metrics, trial_names
from mhi_mujoco.analysis.results import RunSummary, TrialMetrics, TrialSummary
from mhi_mujoco.analysis.tour_metrics import tour_metrics
from mhi_mujoco.core.versions import versions
from mhi_mujoco.loop.engine import build_loop, simulate
from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.checkpoint import all_or_none
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.outputs.recording import write_recording
from mhi_mujoco.outputs.recording.scene import SceneCfg

SUMMARY_FILE, RECORDING_FILE = "summary.json", "run.rrd"
LEADERBOARD_FILES = ("leaderboard.json", "leaderboard.csv", "pareto.png")
TOUR_FILES = ("tour.png", "tour.csv")


def run_files(ntrials: int, environment: bool = False) -> tuple[str, ...]:
    """The files a run of ``ntrials`` estimators writes (with an environment, the
    tour's figure and its error against distance walked too)."""
    return (
        SUMMARY_FILE,
        RECORDING_FILE,
        *(LEADERBOARD_FILES if ntrials > 1 else ()),
        *(TOUR_FILES if environment else ()),
    )


def run_summary(
    trace: Trace, measures: Sequence[str] = (), metrics: Sequence[TrialMetrics] | None = None
) -> RunSummary:
    """The summary of a run, what ``summary.json`` holds (its ``to_dict()``).

    Each trial's metrics are :func:`~mhi_mujoco.analysis.leaderboard.trial_metrics`'s
    (the metrics, the leaderboard's ``felt_vibration_n`` and ``lag_s``, then each of
    ``measures``), or ``metrics`` where given (a chunked run's, reduced while it ran).
    With an environment each trial also has its ``tour``
    (:mod:`mhi_mujoco.analysis.tour_metrics`).
    """
    if metrics is None:
        metrics = trial_metrics(trace, measures=measures)
    toured = trace.environment is not None
    tours = tour_metrics(trace) if toured else [None] * trace.nsim
    first = trace.scenarios[0]
    return RunSummary(
        scenario=first.name,
        seed=first.seed,
        duration_s=trace.duration_s,
        wall_time_s=trace.wall_time_s,
        realtime_factor=trace.realtime_factor,
        trials=tuple(
            TrialSummary(
                estimator=s.estimator.name,
                renderer=s.renderer_name(),
                gain_K=None if np.isnan(trace.gain[k]) else float(trace.gain[k]),
                oracle=bool(trace.ground_truth[k]),
                metrics=metrics[k],
                tour=tours[k],
                toured=toured,
            )
            for k, s in enumerate(trace.scenarios)
        ),
        failures=tuple(trace.failures),
        versions=versions(),
        resolved_scenario=first.to_dict(),
    )


def _fmt(value: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f}"


def format_leaderboard_summary(summary: RunSummary) -> str:
    """The leaderboard of a run with several trials, one line per trial."""
    from mhi_mujoco.analysis.leaderboard import format_leaderboard

    trials = summary.trials
    first = trials[0].metrics
    renderers = len({t.renderer for t in trials})
    what = f"{len(trials)} estimators" if renderers == 1 else f"{len(trials)} trials"
    return "\n".join(
        [
            f"{summary.scenario}: {what}, seed {summary.seed}, "
            f"{summary.duration_s:.2f} s simulated at {summary.realtime_factor:.1f}x real "
            "time (one batch, the same operator)",
            format_leaderboard(summary.leaderboard_rows()),
            f"  bound VM·TM {_fmt(first.estimate_error_bound_m, 1e3)} mm "
            f"(+ quantization {_fmt(first.estimate_error_quantization_m, 1e3)} mm); "
            "felt vibration: the Table-2 experiment's Pacinian-weighted detector",
        ]
    )


def format_tour(summary: RunSummary) -> str:
    """The tour's numbers, one column per estimator."""
    trials = summary.trials
    names = trial_names([t.leaderboard_row() for t in trials])
    width = max(12, *(len(n) for n in names))
    first = next((t.tour for t in trials if t.tour is not None), None)
    if first is None:
        return "  tour: every trial failed"
    rows = (  # title, key, scale, digits
        ("estimate error mean [mm]", "estimate_error_mean_m", 1e3, 2),
        ("estimate error max [mm]", "estimate_error_max_m", 1e3, 2),
        ("estimate error at the end [mm]", "estimate_error_end_m", 1e3, 2),
        ("error growth [mm per m walked]", "estimate_error_growth_m_per_m", 1e3, 2),
        ("touches (true contact, per leg)", "touch_count", 1.0, 0),
        ("force error in touch [N rms]", "force_error_rms_n", 1.0, 3),
        ("pop-throughs of the proxy", "pop_through_count", 1.0, 0),
        ("touches a penalty renderer pops", "penalty_pop_count", 1.0, 0),
        ("proxy-surface distance max [mm]", "proxy_surface_distance_max_m", 1e3, 4),
        ("most constraints at once", "constraints_max", 1.0, 0),
    )
    lines = [
        f"  tour: {first['distance_walked_m']:.1f} m walked; odometry drift at the end "
        f"{first['odometry_drift_end_m'] * 1e3:.0f} mm "
        f"({first['odometry_drift_percent_of_distance']:.2f} % of the distance), heading "
        f"{first['odometry_heading_drift_end_deg']:.2f} deg",
        f"  {'':<34}" + "".join(f"{n:>{width + 2}}" for n in names),
    ]
    for title, key, scale, digits in rows:
        cells = "".join(
            f"{_fmt(t.tour[key] if t.tour else None, scale, digits):>{width + 2}}" for t in trials
        )
        lines.append(f"  {title:<34}{cells}")
    return "\n".join(lines)


def format_summary(summary: RunSummary) -> str:
    """A short, readable rendering of a run's summary: one trial's metrics, or the
    leaderboard of several (with a tour's numbers)."""
    if len(summary.trials) > 1:
        text = format_leaderboard_summary(summary)
    else:
        text = _format_trial(summary)
    if summary.trials[0].toured:
        text += "\n" + format_tour(summary)
    return text


def _format_trial(summary: RunSummary) -> str:
    """The one trial of a plain run."""
    (trial,) = summary.trials
    m, gain = trial.metrics, trial.gain_K
    lines = [
        f"{summary.scenario}: estimator {trial.estimator}"
        + (f" (K = {gain:.4f})" if gain is not None else "")
        + f", seed {summary.seed}, {summary.duration_s:.2f} s simulated "
        f"at {summary.realtime_factor:.1f}x real time",
        f"  estimate error   max {_fmt(m.estimate_error_max_m, 1e3)} mm, "
        f"rms {_fmt(m.estimate_error_rms_m, 1e3)} mm "
        f"(bound VM·TM {_fmt(m.estimate_error_bound_m, 1e3)} mm "
        f"+ quantization {_fmt(m.estimate_error_quantization_m, 1e3)} mm)",
        f"  penetration      max {_fmt(m.penetration_max_m, 1e3)} mm "
        f"(contact {_fmt(m.contact_time_s, digits=2)} s)",
        f"  force            max {_fmt(m.force_max_n)} N, "
        f"largest jump between ticks {_fmt(m.force_jump_max_n)} N",
        f"  vibration        {_fmt(m.vibration_rms_n)} N rms in 20-500 Hz during contact "
        f"({_fmt(m.vibration_above_100hz_rms_n)} N above 100 Hz)",
        f"  stability        {_stability(m)}",
    ]
    return "\n".join(lines)


def _stability(m: TrialMetrics) -> str:
    """One line on the contact's stability: breaks, the passivity observer, the measure
    and the verdict derived from it."""
    if m.contact_breaks is None:  # a failed trial: nothing of it is used
        return "n/a"
    energy = m.wall_energy_max_j
    passive = "" if energy is None else (
        f", the wall gave the hand {energy * 1e3:.2f} mJ net "
        + ("(non-passive)" if m.non_passive else "(passive)")
    )  # fmt: skip
    breaks = int(m.contact_breaks)
    head = f"{breaks} contact break{'s' if breaks != 1 else ''}{passive}; "
    if m.verdict is None:
        return head + "no verdict (no hold or contact of 2 s or more to assess)"
    measure = (
        f"cycle {m.cycle_rms_over_jnd:.2f} force JND RMS at {m.cycle_frequency_hz:.1f} Hz, "
        f"airtime {m.airtime_share:.0%}"
    )
    verdict = _VERDICT_TEXT[m.verdict]
    return f"{head}{measure}: {verdict} ({m.verdict_reason})"


# How the summary reads each verdict (mhi_mujoco.loop.metrics.VERDICTS).
_VERDICT_TEXT = {
    "stable": "stable",
    "unstable": "UNSTABLE: the contact's oscillation grows",
    "limit_cycle": "UNSTABLE: the contact's oscillation is sustained",
    "forced": "stable, its oscillation driven (noise or the operator)",
    "undecided": "undecided",
}


def leaderboard(summary: RunSummary) -> dict[str, Any]:
    """The contents of ``leaderboard.json``: one row per trial (its names and its
    metrics, the felt vibration and lag of the default detector included), and the
    Pareto front of the estimators."""
    from mhi_mujoco.analysis.leaderboard import pareto_front

    rows = summary.leaderboard_rows()
    return {
        "scenario": summary.scenario,
        "seed": summary.seed,
        "duration_s": summary.duration_s,
        "felt_vibration_detector": "annoyance.felt_vibration with the default AnnoyanceCfg "
        "(the Table-2 experiment's detector)",
        "pareto_front": [rows[i]["estimator"] for i in pareto_front(rows)],
        "estimators": rows,
        "versions": dict(summary.versions),
    }


def run_scenarios(
    scenarios: Sequence[Scenario],
    out: Path,
    force: bool,
    nthread: int = 0,
    scene: SceneCfg | None = None,
    measures: Sequence[str] = (),
) -> RunSummary:
    """Simulate the trials as one batch; write ``summary.json`` and ``run.rrd`` into
    ``out`` (and the leaderboard files for several estimators), all or none.

    A run on the flat wall streams: the loop hands its trace over a chunk at a time
    (``CHUNK_TICKS``), the recording is written as it goes (to a temporary file in
    ``out``, renamed with the others at the end) and the summary is reduced as it goes,
    so that memory does not grow with the simulated time. A tour (an environment) and a
    run with ``measures`` (a measure reads the whole trace) keep the whole trace.

    Args:
      scenarios: one per trial (one for a plain run, one per estimator to compare).
      out: output folder; created if missing, and removed again on failure if so.
      force: replace results already in ``out``.
      nthread: batch threads (0: all cores).
      scene: how the recording's 3D scene is drawn.
      measures: registered measures to add to every trial's metrics (``--measure``).

    Returns:
      The run's summary, as written to ``summary.json``.
    """
    scene = scene or SceneCfg()
    environment = bool(scenarios[0].environment.file)
    with all_or_none(out, run_files(len(scenarios), environment), force=force):
        # The recording of a streamed run goes to a staged file while it runs.
        streamed = None if environment or measures else _staging(out, RECORDING_FILE)
        try:
            if streamed is None:
                summary, writers = _whole_run(scenarios, out, nthread, scene, measures)
            else:
                summary, writers = _streamed_run(scenarios, out, nthread, scene, streamed)
            write_all(writers, folder=out)
        except BaseException:
            if streamed is not None:
                streamed.unlink(missing_ok=True)
            raise
    return summary


# Ticks a streamed run hands over at a time: 5 s at the paper's 1 kHz.
CHUNK_TICKS = 5000


def _staging(out: Path, name: str) -> Path:
    """A new temporary file in ``out`` for the file ``name`` (as ``write_all`` names it)."""
    fd, path = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
    os.close(fd)
    return Path(path)


def _streamed_run(scenarios, out: Path, nthread: int, scene: SceneCfg, streamed: Path):
    """The summary and the writers of a run streamed chunk by chunk (the recording
    written to ``streamed`` while it runs)."""
    from mhi_mujoco.analysis.streaming import RunReduction
    from mhi_mujoco.outputs.recording.stream import StreamedRecording

    loop = build_loop(scenarios, nthread=nthread)
    period_s = loop.timing.haptic_period_s
    reduction = RunReduction(len(scenarios), loop.nticks, period_s)
    recording = StreamedRecording(streamed, loop.nticks, scene)

    def on_chunk(start: int, chunk: Trace) -> None:
        reduction.update(start, chunk)
        recording.add(start, chunk)

    trace = loop.run(
        progress=sys.stderr.isatty(),
        display_rate_hz=scene.display_rate_hz,
        metrics=True,
        chunk_ticks=CHUNK_TICKS,
        on_chunk=on_chunk,
    )
    recording.finish(trace, reduction)
    headline = reduction.headline(trace)
    assert trace.metrics is not None
    metrics = [
        TrialMetrics.from_dict({**m, **h}, measures=())
        for m, h in zip(trace.metrics, headline, strict=True)
    ]
    summary = run_summary(trace, metrics=metrics)
    writers = {
        out / RECORDING_FILE: lambda path: os.replace(streamed, path),
        out / SUMMARY_FILE: json_writer(summary.to_dict()),
    }
    if len(scenarios) > 1:
        writers |= _leaderboard_writers(summary, out)
    return summary, writers


def _whole_run(scenarios, out: Path, nthread: int, scene: SceneCfg, measures: Sequence[str]):
    """The summary and the writers of a run that keeps its whole trace."""
    trace = simulate(
        scenarios,
        nthread=nthread,
        progress=sys.stderr.isatty(),
        display_rate_hz=scene.display_rate_hz,
    )
    summary = run_summary(trace, measures)
    writers = {
        out / RECORDING_FILE: lambda path: write_recording(trace, path, scene=scene),
        out / SUMMARY_FILE: json_writer(summary.to_dict()),
    }
    if len(scenarios) > 1:
        writers |= _leaderboard_writers(summary, out)
    if scenarios[0].environment.file:
        writers |= _tour_writers(trace, summary, out)
    return summary, writers


def _leaderboard_writers(summary: RunSummary, out: Path) -> dict:
    """The leaderboard's writers: ``leaderboard.json``, ``leaderboard.csv`` and
    ``pareto.png``, from the summary's trials."""
    from mhi_mujoco.analysis.leaderboard import leaderboard_csv
    from mhi_mujoco.outputs.pareto import pareto_figure

    board = leaderboard(summary)
    rows = board["estimators"]
    title = f"{summary.scenario}, seed {summary.seed}: every estimator, one batch"
    csv_text = leaderboard_csv(rows)
    return {
        out / "leaderboard.json": json_writer(board),
        out / "leaderboard.csv": lambda path: path.write_text(csv_text, encoding="utf-8"),
        out / "pareto.png": lambda path: pareto_figure(rows, path, title),
    }


def _tour_writers(trace: Trace, summary: RunSummary, out: Path) -> dict:
    """``tour.png`` and ``tour.csv`` (the mean error per bin of distance walked)."""
    from mhi_mujoco.outputs.recording import trial_labels
    from mhi_mujoco.outputs.tour_figure import tour_figure

    tours: list[Any] = [t.tour for t in summary.trials]  # a failed trial's is None
    labels = trial_labels(trace)
    lines = ["estimator,distance_walked_m,estimate_error_mean_mm"]
    for label, tour in zip(labels, tours, strict=True):
        if tour is None:  # a failed trial
            continue
        by = tour["estimate_error_by_distance"]
        for start, mean in zip(by["start_m"], by["mean_m"], strict=True):
            cell = "" if mean is None else f"{mean * 1e3:.4f}"
            lines.append(f"{label},{start + by['bin_m'] / 2:.3f},{cell}")
    text = "\n".join(lines) + "\n"
    return {
        out / "tour.png": lambda path: tour_figure(trace, tours, labels, path),
        out / "tour.csv": lambda path: path.write_text(text, encoding="utf-8"),
    }
