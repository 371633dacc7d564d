"""Time series of a trace, at the haptic rate, sent in columns.

Per trial, under its label (the estimator's name):

    {label}/platform/{true,odometry,estimate}/{x,y,yaw}   true pose, x̂M and the estimate
    {label}/end_effector/{true,estimate}/{x,y,z}          xE and x̂E
    {label}/along_normal/platform/{true,odometry,estimate} displacement along the wall normal
    {label}/along_normal/end_effector/{true,estimate}     n·(x − p_wall): > 0 is penetration
    {label}/wall/penetration/{true,rendered}              the same, clipped at 0 by contact
    {label}/wall/force/{x,y,z,magnitude}                  rendered force [N]
    {label}/wall/force/odometry_updates                   |F| at every odometry sample
    {label}/wall/energy                                   the passivity observer E [J]
    {label}/estimate_error                                |x̂E − xE| [m]
    {label}/operator/reference/{x,y,z}, operator/phase    the script
    {label}/odometry/age, wall/safety_gain                the safety behaviour (faults.py)
    bound/vm_tm, bound/vm_tm_plus_quantization            the paper's bound on the error
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from mhi_mujoco.loop.metrics import (
    estimate_error,
    estimate_error_bound,
    force_magnitude,
    quantization_error_bound,
    trace_wall_energy,
)
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.recording.style import BOUND, TRUE, color, time_column

_AXES = ("x", "y", "z")
_POSE = ("x", "y", "yaw")


def _line(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray | rr.TimeColumn,
    values: np.ndarray,
    rgb: Sequence[int],
    name: str,
    step: bool = False,
    width: float | None = None,
) -> None:
    style = rr.SeriesLines(
        colors=[rgb],
        names=[name],
        widths=None if width is None else [width],
        interpolation_mode="StepAfter" if step else None,
    )
    rec.log(path, style, static=True)
    rec.send_columns(
        path,
        indexes=[time_s if isinstance(time_s, rr.TimeColumn) else time_column(time_s)],
        columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values, np.float64)),
    )


def _points(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray | rr.TimeColumn,
    values: np.ndarray,
    rgb: Sequence[int],
    name: str,
) -> None:
    rec.log(
        path,
        rr.SeriesPoints(colors=[rgb], names=[name], markers=["circle"], marker_sizes=[2.0]),
        static=True,
    )
    rec.send_columns(
        path,
        indexes=[time_s if isinstance(time_s, rr.TimeColumn) else time_column(time_s)],
        columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values, np.float64)),
    )


def log_series(
    rec: rr.RecordingStream, trace: Trace, labels: Sequence[str], trials: Sequence[int]
) -> None:
    """Log the haptic-rate series of ``trials``, each under ``labels[trial]``."""
    t = time_column(trace.time_s)  # one column for every series on the trace's time axis
    error = estimate_error(trace)
    force_n = force_magnitude(trace.force)
    energy = trace_wall_energy(trace)
    updates = trace.odometry_update
    for k in trials:
        label, own = labels[k], color(labels[k])
        normal = trace.wall_normal[k]
        for j, axis in enumerate(_POSE):
            _line(
                rec,
                f"{label}/platform/true/{axis}",
                t,
                trace.platform_true[k, :, j],
                TRUE,
                f"true {axis}",
            )
            _line(
                rec,
                f"{label}/platform/odometry/{axis}",
                t,
                trace.odometry[k, :, j],
                color("raw"),
                f"x̂M {axis}",
                step=True,
            )
            _line(
                rec,
                f"{label}/platform/estimate/{axis}",
                t,
                trace.estimate[k, :, j],
                own,
                f"{label} {axis}",
            )
        for j, axis in enumerate(_AXES):
            _line(
                rec,
                f"{label}/end_effector/true/{axis}",
                t,
                trace.ee_true[k, :, j],
                TRUE,
                f"true {axis}",
            )
            _line(
                rec,
                f"{label}/end_effector/estimate/{axis}",
                t,
                trace.ee_estimate[k, :, j],
                own,
                f"x̂E {label} {axis}",
            )
            _line(
                rec, f"{label}/wall/force/{axis}", t, trace.force[k, :, j], own, f"F {label} {axis}"
            )
            _line(
                rec,
                f"{label}/operator/reference/{axis}",
                t,
                trace.reference[k, :, j],
                TRUE,
                f"reference {axis}",
            )

        # Along the wall normal, where odometry steps reach the force.
        origin = trace.platform_true[k, 0, :2]

        def along(pose: np.ndarray, origin=origin, normal=normal) -> np.ndarray:
            return (pose[:, :2] - origin) @ normal[:2]

        base = f"{label}/along_normal"
        _line(
            rec,
            f"{base}/platform/true",
            t,
            along(trace.platform_true[k]),
            TRUE,
            f"true ({label} trial)",
        )
        _line(
            rec,
            f"{base}/platform/odometry",
            t,
            along(trace.odometry[k]),
            color("raw"),
            "x̂M (raw odometry)",
            step=True,
        )
        _line(
            rec,
            f"{base}/platform/estimate",
            t,
            along(trace.estimate[k]),
            own,
            {"raw": "x̂M (raw)", "smoother": "yM (smoother)"}.get(label, f"estimate ({label})"),
            step=label == "raw",
        )
        _line(
            rec,
            f"{base}/end_effector/true",
            t,
            trace.depth_true[k],
            TRUE,
            f"xE true ({label} trial)",
        )
        _line(rec, f"{base}/end_effector/estimate", t, trace.depth_estimate[k], own, f"x̂E {label}")

        _line(
            rec,
            f"{label}/wall/penetration/true",
            t,
            np.maximum(trace.depth_true[k], 0),
            TRUE,
            "true",
        )
        _line(
            rec,
            f"{label}/wall/penetration/rendered",
            t,
            np.where(force_n[k] > 0, trace.depth_estimate[k], 0.0),
            own,
            label,
        )
        _line(rec, f"{label}/wall/force/magnitude", t, force_n[k], own, f"|F| {label}")
        _line(rec, f"{label}/wall/energy", t, energy[k], own, f"E given to the hand ({label})")
        _points(
            rec,
            f"{label}/wall/force/odometry_updates",
            trace.time_s[updates],
            force_n[k, updates],
            own,
            f"odometry update ({label})",
        )
        _line(rec, f"{label}/estimate_error", t, error[k], own, f"|x̂E − xE| {label}")
        _line(
            rec,
            f"{label}/operator/phase",
            t,
            trace.phase[k].astype(float),
            TRUE,
            "phase",
            step=True,
        )
        if trace.odometry_age is not None:
            _line(
                rec,
                f"{label}/odometry/age",
                t,
                trace.odometry_age[k],
                own,
                f"odometry age {label} [s]",
                step=True,
            )
        if trace.safety_gain is not None:
            _line(
                rec,
                f"{label}/wall/safety_gain",
                t,
                trace.safety_gain[k],
                own,
                f"stale-odometry fade {label}",
            )
        phases = ", ".join(f"{i} = {name}" for i, name in enumerate(trace.phase_names))
        rec.log(f"{label}/operator/phases", rr.TextDocument(phases), static=True)

    first = trials[0]
    ends = trace.time_s[[0, -1]]
    vm_tm = estimate_error_bound(trace)[first]
    quantization = quantization_error_bound(trace)[first]
    _line(rec, "bound/vm_tm", ends, np.full(2, vm_tm), BOUND, "VM·TM", width=2.0)
    _line(
        rec,
        "bound/vm_tm_plus_quantization",
        ends,
        np.full(2, vm_tm + quantization),
        BOUND,
        "VM·TM + quantization",
    )
