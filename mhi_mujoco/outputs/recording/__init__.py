"""Rerun recordings of a trace: the only part of mhi-mujoco that imports ``rerun``.

A recording holds, per trial, under the trial's label (its estimator's name, in its
colour: ``style``): the time series (``series``), each at the rate it needs
(``rates``), the 3D scene read from the MJCF (``scene``; a tour's environment in place
of the flat wall and floor: ``tour``), the events as text logs, and at the top level
the paper's bound, the resolved scenario as a document, recording properties
(scenario, estimators, K, seed) and the default layout (``blueprint``; a tour's eye
frames its whole environment).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mhi_mujoco.analysis.events import Event, trial_events
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.recording.blueprint import default_blueprint, framing_eye, tour_blueprint
from mhi_mujoco.outputs.recording.scene import SceneCfg, log_body_poses, log_geometry, log_markers
from mhi_mujoco.outputs.recording.series import log_series
from mhi_mujoco.outputs.recording.style import APPLICATION_ID, run_colors, time_column
from mhi_mujoco.outputs.recording.tour import environment_bounds, log_environment, log_tour
from mhi_mujoco.physics.model import scenario_model

__all__ = ["APPLICATION_ID", "SceneCfg", "trial_labels", "write_recording"]


def trial_labels(trace: Trace) -> list[str]:
    """Entity subtree of each trial: its estimator's name (``raw_proxy`` when the trials'
    renderers differ), made unique if repeated."""
    mixed = len({s.renderer_name() for s in trace.scenarios}) > 1
    labels: list[str] = []
    for s in trace.scenarios:
        base = f"{s.estimator.name}_{s.renderer_name()}" if mixed else s.estimator.name
        label, n = base, 1
        while label in labels:
            n += 1
            label = f"{base}_{n}"
        labels.append(label)
    return labels


def log_events(
    rec: rr.RecordingStream,
    trace: Trace,
    trial: int,
    label: str,
    events: Sequence[Event] | None = None,
) -> None:
    """The trial's events (None: ``trial_events`` of ``trace``) as text logs."""
    events = trial_events(trace, trial) if events is None else events
    if not events:
        return
    ticks = np.array([e.tick for e in events])
    rec.send_columns(
        f"{label}/events",
        indexes=[time_column(ticks * trace.scenarios[trial].timing.haptic_period_s)],
        columns=rr.TextLog.columns(
            text=[f"[{label}] {e.text}" for e in events], level=[e.level for e in events]
        ),
    )


def _tour_bounds(trace: Trace, trials: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """The box around the environment and every path walked in it [m]: a tour may leave
    the room (through its door)."""
    assert trace.environment is not None
    assert trace.ee_true is not None and trace.platform_true is not None
    lower, upper = environment_bounds(trace.environment)
    for k in trials:
        for path in (trace.ee_true[k], trace.platform_true[k]):
            finite = path[np.isfinite(path).all(axis=1), :2]
            if len(finite):
                lower[:2] = np.minimum(lower[:2], finite.min(axis=0))
                upper[:2] = np.maximum(upper[:2], finite.max(axis=0))
    return lower, upper


def _metadata(trace: Trace, trials: Sequence[int], labels: Sequence[str]) -> str:
    first = trace.scenarios[trials[0]]
    lines = [f"# `{first.name}`", "", "| trial | estimator | K | seed |", "|---|---|---|---|"]
    for k in trials:
        gain = trace.gain[k]
        bound = " (oracle: the true pose, an unreachable bound)" if trace.ground_truth[k] else ""
        lines.append(
            f"| {labels[k]} | {trace.scenarios[k].estimator.name}{bound} | "
            f"{'—' if np.isnan(gain) else f'{gain:.4f}'} | {trace.scenarios[k].seed} |"
        )
    lines += ["", "Resolved scenario (first trial):", "", "```toml", first.to_toml(), "```"]
    return "\n".join(lines) + "\n"


def write_recording(
    trace: Trace, path: Path, trials: Sequence[int] | None = None, scene: SceneCfg | None = None
) -> None:
    """Write the chosen trials (all by default) of ``trace`` to an ``.rrd`` file.

    Args:
      trace: what the engine recorded; with ``trace.frames`` the 3D scene is included.
      path: the ``.rrd`` file to write (headless: no viewer is needed).
      trials: trial indices to log, each under its label.
      scene: how the 3D scene is drawn.
    """
    scene = scene or SceneCfg()
    trials = list(range(trace.nsim)) if trials is None else list(trials)
    labels = trial_labels(trace)
    chosen = [labels[k] for k in trials]
    colors = run_colors(chosen)
    if trace.environment is not None:
        blueprint = tour_blueprint(chosen, framing_eye(*_tour_bounds(trace, trials)))
    else:
        blueprint = default_blueprint(chosen)
    rec = open_recording(trace, path, trials, blueprint)
    log_series(rec, trace, labels, trials, colors, scene.display_rate_hz)
    tour = trace.environment is not None
    if trace.frames is not None:
        model = scenario_model(trace.scenarios[0])
        for k in trials:
            root = f"{labels[k]}/scene"
            log_geometry(rec, model, root, environment=tour)
            log_body_poses(rec, model, trace, k, root, environment=tour)
            log_markers(rec, trace, k, colors[labels[k]], root, scene)
    if trace.environment is not None:
        log_environment(rec, trace.environment, f"{labels[trials[0]]}/scene")
        for k in trials:
            label = labels[k]
            log_tour(rec, trace, k, label, colors[label], scene.display_rate_hz, k == trials[0])
    for k in trials:
        log_events(rec, trace, k, labels[k])
    rec.flush()
    rec.disconnect()


def open_recording(
    trace: Trace, path: Path, trials: Sequence[int], blueprint: rrb.Blueprint
) -> rr.RecordingStream:
    """A recording of ``trials`` saving to ``path`` (its file sink open before anything
    is logged: what follows streams to the file), with its name, properties, resolved
    scenario and axes logged. ``trace`` may be a chunk of the run (its series unread)."""
    labels = trial_labels(trace)
    chosen = [labels[k] for k in trials]
    first = trace.scenarios[trials[0]]
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(str(path), default_blueprint=blueprint)
    rec.send_recording_name(f"{first.name}: {', '.join(chosen)}")
    rec.send_property(
        "mhi",
        rr.AnyValues(
            scenario=first.name,
            estimators=chosen,
            gain_K=[float(trace.gain[k]) for k in trials],
            oracle=[bool(trace.ground_truth[k]) for k in trials],
            seed=[trace.scenarios[k].seed for k in trials],
        ),
    )
    rec.log(
        "scenario",
        rr.TextDocument(_metadata(trace, trials, labels), media_type="text/markdown"),
        static=True,
    )
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec
