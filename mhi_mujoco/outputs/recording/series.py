"""Time series of a trace, sent in columns, each at the rate it needs (see rates.py).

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

A tour (a trace with an environment) leaves out what is measured along the flat wall's
normal (``along_normal/``: it has no one wall; ``wall/penetration`` is the proxy's), and
its ``tour/`` series stand for ``estimate_error`` and ``wall/force/magnitude``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import rerun as rr

from mhi_mujoco.loop.metrics import (
    estimate_error,
    estimate_error_bound,
    quantization_error_bound,
    trace_wall_energy,
)
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.recording.rates import Rate, Ticks
from mhi_mujoco.outputs.recording.style import BOUND, RGB, TRUE, color, time_column
from mhi_mujoco.signals.contact import force_magnitude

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
    style: bool = True,
) -> None:
    if style:  # once per entity (a chunked recording sends its later chunks without)
        lines = rr.SeriesLines(
            colors=[rgb],
            names=[name],
            widths=None if width is None else [width],
            interpolation_mode="StepAfter" if step else None,
        )
        rec.log(path, lines, static=True)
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
    style: bool = True,
) -> None:
    if style:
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


class Series(NamedTuple):
    """One line of a trial's plots, on the trace's time axis."""

    path: str  # entity, under the trial's label
    values: np.ndarray  # (T,)
    rgb: Sequence[int]
    name: str  # legend
    step: bool = False  # held between samples (odometry, phase) rather than joined
    rate: Rate = "haptic"  # which ticks it keeps (rates.py)


# A line's entity, values (T, 3), colour, legend prefix, whether held, and rate.
_Row = tuple[str, np.ndarray, RGB, str, bool, Rate]


def _axis_series(trace: Trace, k: int, label: str, own: RGB, raw: RGB) -> list[Series]:
    """Trial ``k``'s lines with one entity per axis: poses, end effector, force, reference."""
    assert trace.platform_true is not None and trace.odometry is not None
    assert trace.estimate is not None and trace.ee_true is not None
    assert trace.ee_estimate is not None and trace.force is not None
    assert trace.reference is not None
    pose: tuple[_Row, ...] = (
        ("platform/true", trace.platform_true[k], TRUE, "true", False, "display"),
        ("platform/odometry", trace.odometry[k], raw, "x̂M", True, "haptic"),
        ("platform/estimate", trace.estimate[k], own, label, False, "contact"),
    )
    cartesian: tuple[_Row, ...] = (
        ("end_effector/true", trace.ee_true[k], TRUE, "true", False, "display"),
        # x̂E follows x̂M (contact rate) through the arm: its depth, where it reaches the
        # hand, is the rendered penetration (haptic rate); its axes at the display rate.
        ("end_effector/estimate", trace.ee_estimate[k], own, f"x̂E {label}", False, "display"),
        ("wall/force", trace.force[k], own, f"F {label}", False, "haptic"),
        ("operator/reference", trace.reference[k], TRUE, "reference", False, "display"),
    )
    return [
        Series(f"{entity}/{axis}", values[:, j], rgb, f"{prefix} {axis}", step, rate)
        for axes, rows in ((_POSE, pose), (_AXES, cartesian))
        for j, axis in enumerate(axes)
        for entity, values, rgb, prefix, step, rate in rows
    ]


def _along_normal_series(
    trace: Trace, k: int, label: str, own: RGB, raw: RGB, origin: np.ndarray
) -> list[Series]:
    """Trial ``k``'s lines along the wall normal, where odometry steps reach the force
    (``origin``: where its platform started, (2,) [m])."""
    assert trace.platform_true is not None and trace.odometry is not None
    assert trace.estimate is not None and trace.depth_true is not None
    assert trace.depth_estimate is not None
    normal = trace.wall_normal[k, :2]

    def along(pose: np.ndarray) -> np.ndarray:
        """Trial ``k``'s displacement of ``pose`` from its start, along the wall normal."""
        return (pose[k, :, :2] - origin) @ normal

    estimate = {"raw": "x̂M (raw)", "smoother": "yM (smoother)"}.get(label, f"estimate ({label})")
    rows = (  # entity under along_normal/, values, colour, legend, step, rate
        ("platform/true", along(trace.platform_true), TRUE, f"true ({label} trial)", False,
         "display"),
        ("platform/odometry", along(trace.odometry), raw, "x̂M (raw odometry)", True, "haptic"),
        ("platform/estimate", along(trace.estimate), own, estimate, label == "raw", "contact"),
        ("end_effector/true", trace.depth_true[k], TRUE, f"xE true ({label} trial)", False,
         "contact"),
        ("end_effector/estimate", trace.depth_estimate[k], own, f"x̂E {label}", False,
         "contact"),
    )  # fmt: skip
    return [Series(f"along_normal/{entity}", *row) for entity, *row in rows]


def _scalar_series(
    trace: Trace,
    k: int,
    label: str,
    error: np.ndarray,
    force_n: np.ndarray,
    energy: np.ndarray,
    own: RGB,
    tour: bool,
) -> list[Series]:
    """Trial ``k``'s other lines: contact, energy, error, operator phase and safety."""
    assert trace.depth_true is not None and trace.depth_estimate is not None
    assert trace.phase is not None
    depth = trace.depth_true[k]
    rendered = np.where(force_n[k] > 0, trace.depth_estimate[k], 0.0)
    series = [
        Series("wall/penetration/true", np.maximum(depth, 0), TRUE, "true", rate="contact"),
        Series("wall/penetration/rendered", rendered, own, label),
        Series("wall/energy", energy[k], own, f"E given to the hand ({label})"),
        Series("operator/phase", trace.phase[k].astype(float), TRUE, "phase", step=True),
    ]
    if not tour:  # a tour's tour/force and tour/estimate_error are these
        series += [
            Series("wall/force/magnitude", force_n[k], own, f"|F| {label}"),
            Series("estimate_error", error[k], own, f"|x̂E − xE| {label}", rate="contact"),
        ]
    if trace.odometry_age is not None:  # the safety behaviour (faults.py), where recorded
        age = trace.odometry_age[k]
        legend = f"odometry age {label} [s]"
        series.append(Series("odometry/age", age, own, legend))  # ramps: their ends suffice
    if trace.safety_gain is not None:
        gain = trace.safety_gain[k]
        series.append(Series("wall/safety_gain", gain, own, f"stale-odometry fade {label}"))
    return series


def log_bounds(
    rec: rr.RecordingStream, ends_s: np.ndarray, vm_tm: float, quantization: float
) -> None:
    """The paper's bound on the estimate error, over the run's first and last instant
    ``ends_s``: VM·TM, and with quantization [m]."""
    _line(rec, "bound/vm_tm", ends_s, np.full(2, vm_tm), BOUND, "VM·TM", width=2.0)
    _line(
        rec,
        "bound/vm_tm_plus_quantization",
        ends_s,
        np.full(2, vm_tm + quantization),
        BOUND,
        "VM·TM + quantization",
    )


def log_series(
    rec: rr.RecordingStream,
    trace: Trace,
    labels: Sequence[str],
    trials: Sequence[int],
    colors: Mapping[str, RGB],
    display_rate_hz: float,
) -> None:
    """Log the series of ``trials``, each under ``labels[trial]`` in ``colors[label]``.

    Args:
      display_rate_hz: rate of the series that need no more than the 3D scene's [Hz].
    """
    assert trace.force is not None and trace.platform_true is not None
    per_tick = PerTick(
        estimate_error(trace), force_magnitude(trace.force), trace_wall_energy(trace)
    )
    for k in trials:
        ticks = Ticks(trace, k, display_rate_hz)
        origin = trace.platform_true[k, 0, :2]
        log_trial_series(rec, trace, k, labels[k], colors, per_tick, ticks, origin)
    first = trials[0]
    log_bounds(
        rec,
        trace.time_s[[0, -1]],
        estimate_error_bound(trace)[first],
        quantization_error_bound(trace)[first],
    )


class PerTick(NamedTuple):
    """The derived series every trial's lines read, (n, T) each."""

    error: np.ndarray  # |x̂E − xE| [m]
    force_n: np.ndarray  # |F| [N]
    energy: np.ndarray  # the passivity observer E [J]


def log_trial_series(
    rec: rr.RecordingStream,
    trace: Trace,
    k: int,
    label: str,
    colors: Mapping[str, RGB],
    per_tick: PerTick,
    ticks: Ticks,
    origin: np.ndarray,
    style: bool = True,
) -> None:
    """Log trial ``k``'s lines of ``trace`` (a whole run, or one chunk of it) under
    ``label``, at the ticks ``ticks`` keeps (``origin``: where its platform started;
    ``style``: also log each entity's static style, once per recording)."""
    tour = trace.environment is not None
    own, raw = colors[label], colors.get("raw", color("raw"))
    lines = (
        *_axis_series(trace, k, label, own, raw),
        *([] if tour else _along_normal_series(trace, k, label, own, raw, origin)),
        *_scalar_series(
            trace, k, label, per_tick.error, per_tick.force_n, per_tick.energy, own, tour
        ),
    )
    for line in lines:
        log_line(rec, f"{label}/{line.path}", trace.time_s, line, ticks, style)
    force_n = per_tick.force_n[k]
    # Where the force is rendered: a dot off contact would sit on the zero line.
    dots = trace.odometry_update & (force_n > 0)
    _points(
        rec,
        f"{label}/wall/force/odometry_updates",
        trace.time_s[dots],
        force_n[dots],
        own,
        f"odometry update ({label})",
        style,
    )
    if style:
        phases = ", ".join(f"{i} = {name}" for i, name in enumerate(trace.phase_names))
        rec.log(f"{label}/operator/phases", rr.TextDocument(phases), static=True)


def log_line(
    rec: rr.RecordingStream,
    path: str,
    time_s: np.ndarray,
    line: Series,
    ticks: Ticks,
    style: bool = True,
) -> None:
    """One series, at the ticks its rate keeps."""
    kept = ticks.kept(line.values, line.rate, line.step)
    values = line.values[kept]
    _line(rec, path, time_s[kept], values, line.rgb, line.name, step=line.step, style=style)
