"""The 3D scene, read from the MJCF model itself.

Every geom of the model is logged once, as static geometry in its body's frame, under
``{root}/bodies/{body}/{geom}``; each body's world pose is then logged over time at the
display rate, so the platform, the arm, the hand and the wall move as they did in the
simulation. Markers at the end-effector show the true position, the estimate x̂E, their
difference (magnified) and the rendered force as an arrow coloured by contact.

MuJoCo quaternions are (w, x, y, z); Rerun's are (x, y, z, w).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import rerun as rr

from mhi_mujoco.loop.trace import DISPLAY_RATE_HZ, Trace, check_display_rate
from mhi_mujoco.outputs.recording.style import CONTACT, RGB, SATURATED, TRUE, time_column

# Length a plane is drawn with when MuJoCo's size says "infinite" (0) [m].
_INFINITE_PLANE_HALF_SIZE_M = 5.0
_PLANE_HALF_THICKNESS_M = 5e-4


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneCfg:
    """How the 3D scene is drawn.

    Attributes:
      display_rate_hz: rate of the body poses and markers, and of the series at the
        "display" rate (rates.py) [Hz].
      force_arrow_m_per_n: arrow length per newton of rendered force [m/N].
      error_magnification: factor the x̂E − xE segment is drawn with.
    """

    display_rate_hz: float = DISPLAY_RATE_HZ
    force_arrow_m_per_n: float = 0.02
    error_magnification: float = 20.0

    def __post_init__(self) -> None:
        check_display_rate(self.display_rate_hz)  # the engine's rule, before any run


def wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions to Rerun's (x, y, z, w), any leading shape."""
    return quat[..., [1, 2, 3, 0]]


def body_name(model: mujoco.MjModel, body: int) -> str:
    return model.body(body).name or f"body{body}"


def geom_name(model: mujoco.MjModel, geom: int) -> str:
    return model.geom(geom).name or f"geom{geom}"


def geom_entity(model: mujoco.MjModel, root: str, geom: int) -> str:
    """Entity path of a geom: under its body."""
    body = int(model.geom_bodyid[geom])
    return f"{root}/bodies/{body_name(model, body)}/{geom_name(model, geom)}"


def _rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    material = model.geom_matid[geom]
    rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom]
    return (np.clip(rgba, 0, 1) * 255).astype(np.uint8)


def plane_half_size(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """Half lengths (2,) [m] a plane geom is drawn with (MuJoCo's 0: infinite)."""
    size = model.geom_size[geom, :2]
    return np.where(size > 0, size, _INFINITE_PLANE_HALF_SIZE_M)


def geom_archetype(model: mujoco.MjModel, geom: int):
    """The Rerun archetype drawing one geom in its own frame, or None for an unknown type."""
    kind = mujoco.mjtGeom(model.geom_type[geom])
    size = model.geom_size[geom]
    colors = [_rgba(model, geom)]
    g = mujoco.mjtGeom
    if kind == g.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=colors, fill_mode="solid")
    if kind == g.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=colors, fill_mode="solid")
    if kind == g.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=colors, fill_mode="solid")
    if kind == g.mjGEOM_CAPSULE:
        # Rerun's capsule runs from the origin along +z; MuJoCo's is centred.
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=colors
        )
    if kind == g.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], colors=colors, fill_mode="solid"
        )
    if kind == g.mjGEOM_PLANE:
        return rr.Boxes3D(
            half_sizes=[[*plane_half_size(model, geom), _PLANE_HALF_THICKNESS_M]],
            centers=[[0, 0, -_PLANE_HALF_THICKNESS_M]],
            colors=colors,
            fill_mode="solid",
        )
    if kind == g.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        va, vn = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        fa, fn = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        return rr.Mesh3D(
            vertex_positions=model.mesh_vert[va : va + vn],
            triangle_indices=model.mesh_face[fa : fa + fn],
            albedo_factor=colors[0],
        )
    return None


def visual_geoms(model: mujoco.MjModel) -> list[int]:
    """Geoms a MuJoCo viewer shows by default (groups 0–2) that Rerun can draw."""
    return [
        g
        for g in range(model.ngeom)
        if model.geom_group[g] <= 2 and geom_archetype(model, g) is not None
    ]


def drawn_bodies(model: mujoco.MjModel, environment: bool) -> list[int]:
    """Bodies of the device model a recording draws: all of them; with an environment,
    not the flat wall (the environment replaces it) nor the world body, whose floor the
    environment has too (two coplanar floors z-fight)."""
    if not environment:
        return list(range(model.nbody))
    wall = model.body("wall").id
    return [
        body for body in range(1, model.nbody) if body != wall and model.body_rootid[body] != wall
    ]


def log_geometry(
    rec: rr.RecordingStream, model: mujoco.MjModel, root: str, environment: bool = False
) -> None:
    """Log every visual geom of the drawn bodies once, static, in its body's frame."""
    bodies = set(drawn_bodies(model, environment))
    for geom in visual_geoms(model):
        if model.geom_bodyid[geom] not in bodies:
            continue
        path = geom_entity(model, root, geom)
        rec.log(
            path,
            rr.Transform3D(
                translation=model.geom_pos[geom],
                quaternion=rr.Quaternion(xyzw=wxyz_to_xyzw(model.geom_quat[geom])),
            ),
            static=True,
        )
        rec.log(path, geom_archetype(model, geom), static=True)


def log_body_poses(
    rec: rr.RecordingStream,
    model: mujoco.MjModel,
    trace: Trace,
    trial: int,
    root: str,
    environment: bool = False,
) -> None:
    """Log each drawn body's world pose at the frames of ``trace.frames``."""
    frames = trace.frames
    assert frames is not None
    index = [time_column(frames.time_s)]
    for body in drawn_bodies(model, environment):
        rec.send_columns(
            f"{root}/bodies/{body_name(model, body)}",
            indexes=index,
            columns=rr.Transform3D.columns(
                translation=frames.xpos[trial, :, body],
                quaternion=wxyz_to_xyzw(frames.xquat[trial, :, body]),
            ),
        )


def log_markers(
    rec: rr.RecordingStream, trace: Trace, trial: int, rgb: RGB, root: str, cfg: SceneCfg
) -> None:
    """True and estimated end-effector (in ``rgb``), their magnified difference, and the
    force arrow."""
    frames = trace.frames
    assert frames is not None
    assert trace.ee_true is not None and trace.ee_estimate is not None
    assert trace.force is not None
    ticks, index = frames.tick, [time_column(frames.time_s)]
    true, estimate = trace.ee_true[trial, ticks], trace.ee_estimate[trial, ticks]
    n = len(ticks)
    rec.send_columns(
        f"{root}/markers/ee_true",
        indexes=index,
        columns=rr.Points3D.columns(
            positions=true, radii=np.full(n, 0.006), colors=np.tile(TRUE, (n, 1))
        ),
    )
    rec.send_columns(
        f"{root}/markers/ee_estimate",
        indexes=index,
        columns=rr.Points3D.columns(
            positions=estimate, radii=np.full(n, 0.006), colors=np.tile(rgb, (n, 1))
        ),
    )
    magnified = true + cfg.error_magnification * (estimate - true)
    rec.log(
        f"{root}/markers/estimate_error",
        rr.LineStrips3D([], colors=[rgb], labels=[f"x̂E − xE ×{cfg.error_magnification:g}"]),
        static=True,
    )
    rec.send_columns(
        f"{root}/markers/estimate_error",
        indexes=index,
        columns=rr.LineStrips3D.columns(strips=np.stack([true, magnified], axis=1)),
    )

    force = trace.force[trial, ticks]
    force_n = np.linalg.norm(force, axis=1)
    limit = trace.scenarios[trial].wall.force_limit_n
    arrow_rgb = np.where(
        (force_n >= limit * (1 - 1e-9))[:, None],
        SATURATED,
        np.where((force_n > 0)[:, None], CONTACT, TRUE),
    )
    rec.send_columns(
        f"{root}/markers/force",
        indexes=index,
        columns=rr.Arrows3D.columns(
            vectors=force * cfg.force_arrow_m_per_n, origins=true, colors=arrow_rgb
        ),
    )
