"""Rerun recordings of a trace: the only module that imports ``rerun``.

Layout of a recording (one subtree per trial label, the estimator's name by default):

    {label}/platform/{true,odometry,estimate}/{x,y,yaw}   true pose, x̂M, and yM
    {label}/end_effector/{true,estimate}/{x,y,z}          xE and x̂E
    {label}/wall/penetration/{true,rendered}              n·(xE − p), n·(x̂E − p)
    {label}/wall/force/{x,y,z,magnitude}                  rendered force
    {label}/estimate_error                                |x̂E − xE|
    {label}/operator/reference/{x,y,z}, operator/phase    the script
    scenario                                              the resolved scenario (TOML)

All series are on the ``sim_time`` timeline at the haptic rate, sent in columns.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr

from mhi_mujoco.metrics import estimate_error, force_magnitude
from mhi_mujoco.trace import Trace

APPLICATION_ID = "mhi_mujoco"
TIMELINE = "sim_time"

# One colour per role, the same in every plot.
COLORS = {
    "true": (60, 60, 60),
    "raw": (230, 85, 50),
    "smoother": (40, 120, 220),
    "odometry": (230, 85, 50),
    "estimate": (40, 120, 220),
}
_AXES = ("x", "y", "z")
_POSE = ("x", "y", "yaw")


def trial_labels(trace: Trace) -> list[str]:
    """Entity subtree of each trial: its estimator's name, made unique if repeated."""
    labels: list[str] = []
    for s in trace.scenarios:
        label = s.estimator.name
        if label in labels:
            label = f"{label}_{sum(x.startswith(label) for x in labels)}"
        labels.append(label)
    return labels


def _series(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    values: np.ndarray,
    color: Sequence[int],
    name: str,
    step: bool = False,
) -> None:
    style = rr.SeriesLines(
        colors=[color], names=[name], interpolation_mode="StepAfter" if step else None
    )
    rec.log(path, style, static=True)
    rec.send_columns(
        path,
        indexes=[rr.TimeColumn(TIMELINE, duration=time_s)],
        columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values, dtype=np.float64)),
    )


def log_trace(rec: rr.RecordingStream, trace: Trace, trials: Sequence[int] | None = None) -> None:
    """Log the time series of the chosen trials (all by default) into ``rec``."""
    labels = trial_labels(trace)
    t = trace.time_s
    error = estimate_error(trace)
    force_norm = force_magnitude(trace.force)
    for k in range(trace.nsim) if trials is None else trials:
        label = labels[k]
        own = COLORS.get(label, COLORS["estimate"])
        for j, axis in enumerate(_POSE):
            _series(
                rec,
                f"{label}/platform/true/{axis}",
                t,
                trace.platform_true[k, :, j],
                COLORS["true"],
                f"true {axis}",
            )
            _series(
                rec,
                f"{label}/platform/odometry/{axis}",
                t,
                trace.odometry[k, :, j],
                COLORS["odometry"],
                f"x̂M {axis}",
                step=True,
            )
            _series(
                rec,
                f"{label}/platform/estimate/{axis}",
                t,
                trace.estimate[k, :, j],
                own,
                f"{label} {axis}",
            )
        for j, axis in enumerate(_AXES):
            _series(
                rec,
                f"{label}/end_effector/true/{axis}",
                t,
                trace.ee_true[k, :, j],
                COLORS["true"],
                f"true {axis}",
            )
            _series(
                rec,
                f"{label}/end_effector/estimate/{axis}",
                t,
                trace.ee_estimate[k, :, j],
                own,
                f"x̂E {label} {axis}",
            )
            _series(
                rec, f"{label}/wall/force/{axis}", t, trace.force[k, :, j], own, f"F {label} {axis}"
            )
            _series(
                rec,
                f"{label}/operator/reference/{axis}",
                t,
                trace.reference[k, :, j],
                COLORS["true"],
                f"reference {axis}",
            )
        _series(rec, f"{label}/wall/force/magnitude", t, force_norm[k], own, f"|F| {label}")
        _series(
            rec, f"{label}/wall/penetration/true", t, trace.depth_true[k], COLORS["true"], "true"
        )
        _series(rec, f"{label}/wall/penetration/rendered", t, trace.depth_estimate[k], own, label)
        _series(rec, f"{label}/estimate_error", t, error[k], own, f"|x̂E − xE| {label}")
        _series(
            rec,
            f"{label}/operator/phase",
            t,
            trace.phase[k].astype(float),
            COLORS["true"],
            "phase",
            step=True,
        )
        phases = ", ".join(f"{i} = {name}" for i, name in enumerate(trace.phase_names))
        rec.log(f"{label}/operator/phases", rr.TextDocument(phases), static=True)


def write_recording(trace: Trace, path: Path, trials: Sequence[int] | None = None) -> None:
    """Write the trace to an ``.rrd`` file at ``path`` (headless, no viewer)."""
    first = trace.scenarios[0]
    rec = rr.RecordingStream(APPLICATION_ID, send_properties=True)
    rec.save(str(path))
    rec.send_recording_name(f"{first.name} ({', '.join(trial_labels(trace))})")
    document = f"# Scenario `{first.name}`\n\n```toml\n{first.to_toml()}```\n"
    rec.log("scenario", rr.TextDocument(document, media_type="text/markdown"), static=True)
    log_trace(rec, trace, trials)
    rec.flush()
    rec.disconnect()
