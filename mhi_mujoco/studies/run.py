"""A run of one scenario (or of several estimators side by side): its summary and files.

``run_scenarios`` simulates the trials as one batch and writes ``summary.json`` and
``run.rrd`` together, all or none; with several estimators also the leaderboard
(``leaderboard.json``, ``leaderboard.csv``) and its Pareto figure (``pareto.png``).
``format_summary`` is what the console shows.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.analysis.leaderboard import summarize, trial_names
from mhi_mujoco.analysis.tour_metrics import tour_metrics
from mhi_mujoco.core.versions import versions
from mhi_mujoco.loop.engine import build_loop, simulate
from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.files import json_writer, prepare_folder, write_all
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
    trace: Trace, measures: Sequence[str] = (), metrics: list[dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The contents of ``summary.json``.

    The top-level ``estimator``, ``gain_K`` and ``metrics`` describe the first trial
    (the only one of a plain run); ``trials`` lists every trial of a comparison. Each
    trial's ``metrics`` are :func:`mhi_mujoco.summarize`'s, the same keys (the metrics and
    the leaderboard's ``felt_vibration_n`` and ``lag_s``, then each of ``measures`` by its
    name), or ``metrics`` where given (a chunked run's, reduced while it ran). With an
    environment each trial also has ``tour`` (:mod:`mhi_mujoco.analysis.tour_metrics`).
    """
    if metrics is None:
        metrics = summarize(trace, measures=measures)
    tours = tour_metrics(trace) if trace.environment is not None else None
    trials = [
        {
            "estimator": s.estimator.name,
            "renderer": s.renderer_name(),
            "gain_K": None if np.isnan(trace.gain[k]) else float(trace.gain[k]),
            "oracle": bool(trace.ground_truth[k]),
            "metrics": metrics[k],
            **({} if tours is None else {"tour": tours[k]}),
        }
        for k, s in enumerate(trace.scenarios)
    ]
    first = trace.scenarios[0]
    return {
        "scenario": first.name,
        **trials[0],
        "seed": first.seed,
        "duration_s": trace.duration_s,
        "wall_time_s": trace.wall_time_s,
        "realtime_factor": trace.realtime_factor,
        "trials": trials,
        "failed_trials": [
            {**f.to_dict(), "estimator": trace.scenarios[f.trial].estimator.name}
            for f in trace.failures
        ],
        "versions": versions(),
        "resolved_scenario": first.to_dict(),
    }


def _fmt(value: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f}"


_COMPARED = (
    ("force_jump_max_n", "largest force jump [N]", 1.0),
    ("vibration_rms_n", "vibration 20-500 Hz [N rms]", 1.0),
    ("vibration_above_100hz_rms_n", "vibration above 100 Hz [N rms]", 1.0),
    ("force_max_n", "largest force [N]", 1.0),
    ("penetration_max_m", "largest penetration [mm]", 1e3),
    ("estimate_error_max_m", "estimate error max [mm]", 1e3),
    ("estimate_error_rms_m", "estimate error rms [mm]", 1e3),
    ("contact_breaks", "contact breaks", 1.0),
    ("wall_energy_max_j", "wall energy given out [mJ]", 1e3),
)


def format_comparison(summary: dict[str, Any]) -> str:
    """The trials of a comparison side by side."""
    trials = summary["trials"]
    names = [
        name + (f" K={t['gain_K']:.4f}" if t["gain_K"] else "")
        for t, name in zip(trials, trial_names(trials), strict=True)
    ]
    width = max(14, *(len(n) for n in names))
    first = trials[0]["metrics"]
    lines = [
        f"{summary['scenario']}: {len(trials)} trials, seed {summary['seed']}, "
        f"{summary['duration_s']:.2f} s simulated at {summary['realtime_factor']:.1f}x real time",
        f"  {'':<32}" + "".join(f"{n:>{width + 2}}" for n in names),
    ]
    for key, title, scale in _COMPARED:
        cells = "".join(f"{_fmt(t['metrics'][key], scale):>{width + 2}}" for t in trials)
        lines.append(f"  {title:<32}{cells}")
    lines.append(
        f"  {'bound VM·TM (+ quantization) [mm]':<32}"
        f"{_fmt(first['estimate_error_bound_m'], 1e3):>{width + 2}}"
        f" (+ {_fmt(first['estimate_error_quantization_m'], 1e3)})"
    )
    return "\n".join(lines)


def format_leaderboard_summary(summary: dict[str, Any]) -> str:
    """The leaderboard of a run with several estimators, one line per estimator."""
    from mhi_mujoco.analysis.leaderboard import format_leaderboard

    first = summary["trials"][0]["metrics"]
    trials = summary["trials"]
    renderers = len({t["renderer"] for t in trials})
    what = f"{len(trials)} estimators" if renderers == 1 else f"{len(trials)} trials"
    return "\n".join(
        [
            f"{summary['scenario']}: {what}, seed {summary['seed']}, "
            f"{summary['duration_s']:.2f} s simulated at {summary['realtime_factor']:.1f}x real "
            "time (one batch, the same operator)",
            format_leaderboard(summary["leaderboard"]),
            f"  bound VM·TM {_fmt(first['estimate_error_bound_m'], 1e3)} mm "
            f"(+ quantization {_fmt(first['estimate_error_quantization_m'], 1e3)} mm); "
            "felt vibration: the Table-2 experiment's Pacinian-weighted detector",
        ]
    )


def format_tour(summary: dict[str, Any]) -> str:
    """The tour's numbers, one column per estimator."""
    trials = summary["trials"]
    names = trial_names(trials)
    width = max(12, *(len(n) for n in names))
    first = next((t["tour"] for t in trials if t["tour"] is not None), None)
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
            f"{_fmt(t['tour'][key] if t['tour'] else None, scale, digits):>{width + 2}}"
            for t in trials
        )
        lines.append(f"  {title:<34}{cells}")
    return "\n".join(lines)


def format_summary(summary: dict[str, Any]) -> str:
    """A short, readable rendering of a run's summary (with a tour's numbers)."""
    text = _format_run(summary)
    if "tour" in summary["trials"][0]:
        text += "\n" + format_tour(summary)
    return text


def _format_run(summary: dict[str, Any]) -> str:
    if "leaderboard" in summary:
        return format_leaderboard_summary(summary)
    if len(summary["trials"]) > 1:
        return format_comparison(summary)
    m = summary["metrics"]
    gain = summary["gain_K"]
    lines = [
        f"{summary['scenario']}: estimator {summary['estimator']}"
        + (f" (K = {gain:.4f})" if gain is not None else "")
        + f", seed {summary['seed']}, {summary['duration_s']:.2f} s simulated "
        f"at {summary['realtime_factor']:.1f}x real time",
        f"  estimate error   max {_fmt(m['estimate_error_max_m'], 1e3)} mm, "
        f"rms {_fmt(m['estimate_error_rms_m'], 1e3)} mm "
        f"(bound VM·TM {_fmt(m['estimate_error_bound_m'], 1e3)} mm "
        f"+ quantization {_fmt(m['estimate_error_quantization_m'], 1e3)} mm)",
        f"  penetration      max {_fmt(m['penetration_max_m'], 1e3)} mm "
        f"(contact {m['contact_time_s']:.2f} s)",
        f"  force            max {_fmt(m['force_max_n'])} N, "
        f"largest jump between ticks {_fmt(m['force_jump_max_n'])} N",
        f"  vibration        {_fmt(m['vibration_rms_n'])} N rms in 20-500 Hz during contact "
        f"({_fmt(m['vibration_above_100hz_rms_n'])} N above 100 Hz)",
        f"  stability        {_stability(m)}",
    ]
    return "\n".join(lines)


def _stability(m: dict[str, Any]) -> str:
    """One line on the contact's stability: breaks, the passivity observer, the measure
    and the verdict derived from it."""
    if m["contact_breaks"] is None:  # a failed trial: nothing of it is used
        return "n/a"
    energy = m["wall_energy_max_j"]
    passive = "" if energy is None else (
        f", the wall gave the hand {energy * 1e3:.2f} mJ net "
        + ("(non-passive)" if m["non_passive"] else "(passive)")
    )  # fmt: skip
    breaks = int(m["contact_breaks"])
    head = f"{breaks} contact break{'s' if breaks != 1 else ''}{passive}; "
    if m["verdict"] is None:
        return head + "no verdict (no hold or contact of 2 s or more to assess)"
    measure = (
        f"cycle {m['cycle_rms_over_jnd']:.2f} force JND RMS at {m['cycle_frequency_hz']:.1f} Hz, "
        f"airtime {m['airtime_share']:.0%}"
    )
    verdict = _VERDICT_TEXT[m["verdict"]]
    return f"{head}{measure}: {verdict} ({m['verdict_reason']})"


# How the summary reads each verdict (mhi_mujoco.loop.metrics.VERDICTS).
_VERDICT_TEXT = {
    "stable": "stable",
    "unstable": "UNSTABLE: the contact's oscillation grows",
    "limit_cycle": "UNSTABLE: the contact's oscillation is sustained",
    "forced": "stable, its oscillation driven (noise or the operator)",
    "undecided": "undecided",
}


def leaderboard(
    trace: Trace, summary: dict[str, Any], headline: list[dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The contents of ``leaderboard.json``: one row per estimator (``headline``: the
    trials' felt vibration and lag where already reduced; None: from the trace)."""
    from mhi_mujoco.analysis.leaderboard import leaderboard_rows, pareto_front
    from mhi_mujoco.perception.annoyance import AnnoyanceCfg

    metrics = [t["metrics"] for t in summary["trials"]]
    rows = leaderboard_rows(trace, metrics, AnnoyanceCfg(), headline)
    return {
        "scenario": summary["scenario"],
        "seed": summary["seed"],
        "duration_s": summary["duration_s"],
        "felt_vibration_detector": "annoyance.felt_vibration with the default AnnoyanceCfg "
        "(the Table-2 experiment's detector)",
        "pareto_front": [rows[i]["estimator"] for i in pareto_front(rows)],
        "estimators": rows,
        "versions": summary["versions"],
    }


def run_scenarios(
    scenarios: Sequence[Scenario],
    out: Path,
    force: bool,
    nthread: int = 0,
    scene: SceneCfg | None = None,
    measures: Sequence[str] = (),
) -> dict[str, Any]:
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
    """
    scene = scene or SceneCfg()
    environment = bool(scenarios[0].environment.file)
    created = prepare_folder(out, run_files(len(scenarios), environment), force)
    streamed = None
    try:
        if environment or measures:
            summary, writers = _whole_run(scenarios, out, nthread, scene, measures)
        else:
            streamed = _staging(out, RECORDING_FILE)
            summary, writers = _streamed_run(scenarios, out, nthread, scene, streamed)
        write_all(writers, folder=out)
    except BaseException:
        if streamed is not None:
            streamed.unlink(missing_ok=True)
        if created and not any(out.iterdir()):
            out.rmdir()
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
    metrics = [{**m, **h} for m, h in zip(trace.metrics, headline, strict=True)]
    summary = run_summary(trace, metrics=metrics)
    writers = {
        out / RECORDING_FILE: lambda path: os.replace(streamed, path),
        out / SUMMARY_FILE: json_writer(summary),
    }
    if len(scenarios) > 1:
        summary, more = _leaderboard_writers(trace, summary, out, headline)
        writers |= more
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
        out / SUMMARY_FILE: json_writer(summary),
    }
    if len(scenarios) > 1:
        summary, more = _leaderboard_writers(trace, summary, out)
        writers |= more
    if scenarios[0].environment.file:
        writers |= _tour_writers(trace, summary, out)
    return summary, writers


def _leaderboard_writers(trace: Trace, summary: dict[str, Any], out: Path, headline=None):
    """The summary with its leaderboard, and the leaderboard's writers."""
    from mhi_mujoco.analysis.leaderboard import leaderboard_csv
    from mhi_mujoco.outputs.pareto import pareto_figure

    board = leaderboard(trace, summary, headline)
    rows = board["estimators"]
    title = f"{summary['scenario']}, seed {summary['seed']}: every estimator, one batch"
    csv_text = leaderboard_csv(rows)
    writers = {
        out / "leaderboard.json": json_writer(board),
        out / "leaderboard.csv": lambda path: path.write_text(csv_text, encoding="utf-8"),
        out / "pareto.png": lambda path: pareto_figure(rows, path, title),
    }
    return {**summary, "leaderboard": rows}, writers


def _tour_writers(trace: Trace, summary: dict[str, Any], out: Path) -> dict:
    """``tour.png`` and ``tour.csv`` (the mean error per bin of distance walked)."""
    from mhi_mujoco.outputs.recording import trial_labels
    from mhi_mujoco.outputs.tour_figure import tour_figure

    tours = [t["tour"] for t in summary["trials"]]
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
