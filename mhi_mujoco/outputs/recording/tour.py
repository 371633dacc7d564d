"""A tour's recording: the environment, the paths walked, the proxy, and the tour's series.

{label}/scene/environment/{geom}     the environment's geoms (haptic and scenery), static
{label}/scene/markers/proxy          the proxy on x̂E (it stays on the surfaces)
{label}/scene/markers/penetration    the segment from the proxy to x̂E
{label}/scene/markers/path           x̂E's whole path; the true hand's under the first label
{label}/tour/estimate_error          |x̂E − xE| [m]
{label}/tour/force, force_true       |F| and the force perfect localization renders [N]
{label}/tour/distance_walked         the platform's path length [m]
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr

from mhi_mujoco.analysis.tour_metrics import distance_walked
from mhi_mujoco.loop.trace import Trace
from mhi_mujoco.outputs.recording.rates import Rate, Ticks
from mhi_mujoco.outputs.recording.scene import (
    geom_archetype,
    geom_name,
    plane_half_size,
    wxyz_to_xyzw,
)
from mhi_mujoco.outputs.recording.series import Series, log_line
from mhi_mujoco.outputs.recording.style import CONTACT, RGB, TRUE, time_column
from mhi_mujoco.rendering.environment import Environment

# The path is drawn every this many haptic ticks.
_PATH_STRIDE = 20


def log_environment(rec: rr.RecordingStream, environment: Environment, root: str) -> None:
    """Every geom of the environment's model, static, at its world pose."""
    model = environment.model
    assert model is not None
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for g in range(model.ngeom):
        archetype = geom_archetype(model, g)
        if archetype is None:
            continue
        path = f"{root}/environment/{geom_name(model, g)}"
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
        rec.log(
            path,
            rr.Transform3D(
                translation=data.geom_xpos[g], quaternion=rr.Quaternion(xyzw=wxyz_to_xyzw(quat))
            ),
            static=True,
        )
        rec.log(path, archetype, static=True)


def environment_bounds(environment: Environment) -> tuple[np.ndarray, np.ndarray]:
    """The world box (lower, upper corner) [m] around every geom the recording draws of
    the environment: its MuJoCo bounding box turned into the world, a plane as drawn."""
    model = environment.model
    assert model is not None, "an environment loaded without its model"
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lower, upper = np.full(3, np.inf), np.full(3, -np.inf)
    for g in range(model.ngeom):
        if geom_archetype(model, g) is None:
            continue
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            centre, half = np.zeros(3), np.append(plane_half_size(model, g), 0.0)
        rotation = data.geom_xmat[g].reshape(3, 3)
        world_centre = data.geom_xpos[g] + rotation @ centre
        world_half = np.abs(rotation) @ half
        lower = np.minimum(lower, world_centre - world_half)
        upper = np.maximum(upper, world_centre + world_half)
    return lower, upper


def log_tour(
    rec: rr.RecordingStream,
    trace: Trace,
    trial: int,
    label: str,
    rgb: RGB,
    display_rate_hz: float,
    first: bool,
) -> None:
    """The proxy and the paths at the display frames, and the tour's series, under
    ``{label}/scene`` and ``{label}/tour``, in ``rgb``."""
    root = f"{label}/scene"
    frames = trace.frames
    assert trace.contacts is not None
    assert trace.ee_estimate is not None and trace.ee_true is not None
    assert trace.force is not None and trace.force_true is not None
    assert trace.platform_true is not None
    if frames is not None:
        assert trace.proxy is not None
        ticks, index = frames.tick, [time_column(frames.time_s)]
        proxy, estimate = trace.proxy[trial, ticks], trace.ee_estimate[trial, ticks]
        n = len(ticks)
        touching = (trace.contacts[trial, ticks] > 0)[:, None]
        rec.send_columns(
            f"{root}/markers/proxy",
            indexes=index,
            columns=rr.Points3D.columns(
                positions=proxy,
                radii=np.full(n, 0.012),
                colors=np.where(touching, CONTACT, rgb).astype(np.uint8),
            ),
        )
        rec.log(
            f"{root}/markers/penetration",
            rr.LineStrips3D([], colors=[CONTACT], labels=["proxy → x̂E"]),
            static=True,
        )
        rec.send_columns(
            f"{root}/markers/penetration",
            indexes=index,
            columns=rr.LineStrips3D.columns(strips=np.stack([proxy, estimate], axis=1)),
        )
    _log_path(rec, f"{root}/markers/path", trace.ee_estimate[trial], rgb, f"x̂E {label}")
    touching = trace.contacts[trial] > 0
    if touching.any():  # where the proxy held x̂E on a surface, the whole tour
        assert trace.proxy is not None
        where = trace.proxy[trial, touching][::_PATH_STRIDE]
        rec.log(
            f"{root}/markers/proxy_contacts",
            rr.Points3D(where, radii=0.008, colors=[rgb], labels=None),
            static=True,
        )
    if first:
        _log_path(rec, f"{root}/markers/path_true", trace.ee_true[trial], TRUE, "hand (true)")
    keep = Ticks(trace, trial, display_rate_hz)
    error = np.linalg.norm(trace.ee_estimate[trial] - trace.ee_true[trial], axis=-1)
    force_true = np.linalg.norm(trace.force_true[trial], axis=-1)
    walked = distance_walked(trace.platform_true[trial])
    lines: tuple[tuple[str, np.ndarray, RGB, str, Rate], ...] = (
        ("estimate_error", error, rgb, f"|x̂E − xE| {label}", "contact"),
        ("force", np.linalg.norm(trace.force[trial], axis=-1), rgb, f"|F| {label}", "haptic"),
        ("force_true", force_true, TRUE, f"|F| true xE ({label}'s run)", "haptic"),
        ("distance_walked", walked, rgb, f"walked {label}", "display"),
    )
    for path, values, line_rgb, name, rate in lines:
        line = Series(path, values, line_rgb, name, rate=rate)
        log_line(rec, f"{label}/tour/{path}", trace.time_s, line, keep)


def _log_path(rec, path: str, points: np.ndarray, rgb, name: str) -> None:
    """The whole path walked, static (every ``_PATH_STRIDE``-th tick)."""
    strip = np.vstack([points[::_PATH_STRIDE], points[-1:]])
    strip = strip[np.isfinite(strip).all(axis=1)]  # a failed trial's blanked tail
    rec.log(path, rr.LineStrips3D([strip], colors=[rgb], radii=[0.008], labels=[name]), static=True)
