"""Virtual environments: haptic primitives read from MJCF, rendered by the controller.

An environment is an ordinary MJCF file (viewable in MuJoCo's viewer). The geoms of its
body named ``haptic`` (and of that body's children) are the surfaces the hand can
touch: boxes, planes, cylinders, capsules and spheres (a sphere is a capsule of no
length). They never enter the physics: the controller renders them
(:mod:`mhi_mujoco.rendering.proxy`), and the recording draws them. Every other geom of the file is
scenery, drawn and never felt.

Bundled: ``room`` (a 4 m × 3 m room with a corner, a doorway, a pillar and a table),
``corridor`` (6 m long, with thin panels and a handrail) and ``table`` (a table alone).

Without an environment file the scenario's flat ``[wall]`` is the environment; with
``renderer = "proxy"`` it is rendered by the proxy as one plane (the single-plane case
in which the proxy and the wall's law agree).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Literal

import mujoco
import numpy as np

from mhi_mujoco.core.errors import ModelError, ScenarioError
from mhi_mujoco.core.resources import find
from mhi_mujoco.core.validation import Range, check_fields
from mhi_mujoco.kernels import (
    BOX,
    CAPSULE,
    CYLINDER,
    PLANE,
    environment_distance_rows,
    face_normal_local,
    nearest_face,
    signed_distance_local,
    to_local,
)

HAPTIC_BODY = "haptic"

_KINDS = {
    mujoco.mjtGeom.mjGEOM_PLANE: PLANE,
    mujoco.mjtGeom.mjGEOM_BOX: BOX,
    mujoco.mjtGeom.mjGEOM_CYLINDER: CYLINDER,
    mujoco.mjtGeom.mjGEOM_CAPSULE: CAPSULE,
    mujoco.mjtGeom.mjGEOM_SPHERE: CAPSULE,
}
KIND_NAMES = {PLANE: "plane", BOX: "box", CYLINDER: "cylinder", CAPSULE: "capsule"}
# Most haptic primitives in one environment (each costs every tick).
MAX_PRIMITIVES = 256


@dataclasses.dataclass(frozen=True, kw_only=True)
class EnvironmentCfg:
    """The virtual environment and how it is rendered.

    Attributes:
      file: an MJCF file (relative to the scenario file) or a bundled name (``room``,
        ``corridor``, ``table``); empty: the scenario's flat ``[wall]``.
      renderer: "wall" (the wall's law, one plane: only without a file) or "proxy"
        (the god-object); default: "proxy" with a file, "wall" without. Both use the
        ``[wall]`` section's stiffness, damping and force limit.
      friction_static, friction_kinetic: μs and μk of the proxy's stick–slip friction
        (0: frictionless); μk ≤ μs.
    """

    file: str = ""
    renderer: Literal["wall", "proxy"] | None = None
    friction_static: Annotated[float, Range(0.0, 5.0)] = 0.0
    friction_kinetic: Annotated[float, Range(0.0, 5.0)] = 0.0

    def __post_init__(self) -> None:
        if len(self.file) > 4096 or "\x00" in self.file:
            raise ScenarioError(f"environment.file = {self.file!r}: must be a file name or path")
        if self.file and self.renderer == "wall":
            raise ScenarioError(
                f"environment.renderer = 'wall' with environment.file = {self.file!r}: the "
                "wall's law renders one flat wall; an environment needs renderer = 'proxy'"
            )
        check_fields(self, "environment.")
        if self.friction_kinetic > self.friction_static:
            raise ScenarioError(
                f"environment.friction_kinetic = {self.friction_kinetic!r}: must not exceed "
                f"environment.friction_static = {self.friction_static!r}"
            )

    @property
    def uses_proxy(self) -> bool:
        return self.renderer == "proxy" or (self.renderer is None and bool(self.file))


@dataclasses.dataclass(frozen=True)
class Primitives:
    """Haptic primitives, in the kernels' layout (P = primitives).

    Attributes:
      kinds: PLANE, BOX, CYLINDER or CAPSULE, (P,).
      pos: centres in the world, (P, 3) [m].
      rot: orientations, local axes as columns (world = pos + rot·local), (P, 3, 3).
      size: MuJoCo's sizes (box half sizes; radius and half length), (P, 3) [m].
      names: the geoms' names, (P,).
      rgba: their colours, (P, 4), for the recording.
    """

    kinds: np.ndarray
    pos: np.ndarray
    rot: np.ndarray
    size: np.ndarray
    names: tuple[str, ...]
    rgba: np.ndarray

    def __len__(self) -> int:
        return len(self.kinds)


@dataclasses.dataclass(frozen=True)
class Environment:
    """A loaded environment: its primitives and the model they came from (for drawing
    its scenery), or None for the flat wall."""

    primitives: Primitives
    path: Path | None
    model: mujoco.MjModel | None


def load_environment(name: str, relative_to: Path | None = None) -> Environment:
    """Read an environment's haptic primitives from its MJCF file.

    Raises:
      ModelError: a missing or invalid file, no ``haptic`` body, a haptic geom of a
        type the renderer cannot feel, or a haptic body that moves.
    """
    path = find("environment", name, relative_to, field="environment.file")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, OSError) as error:
        raise ModelError(f"environment {path}: {' '.join(str(error).split())}") from None
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, HAPTIC_BODY)
    if root < 0:
        raise ModelError(
            f"environment {path}: no body named {HAPTIC_BODY!r}; put the surfaces to feel "
            f'in <body name="{HAPTIC_BODY}"> in the worldbody'
        )
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geoms = []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if not _descends(model, body, root):
            continue
        if model.body_jntnum[body] or model.body_mocapid[body] >= 0:
            raise ModelError(
                f"environment {path}: haptic body {_name(model, mujoco.mjtObj.mjOBJ_BODY, body)!r} "
                "moves (joints or mocap); haptic surfaces are static"
            )
        kind = mujoco.mjtGeom(model.geom_type[g])
        if kind not in _KINDS:
            raise ModelError(
                f"environment {path}: haptic geom {_name(model, mujoco.mjtObj.mjOBJ_GEOM, g)!r} "
                f"is a {kind.name.removeprefix('mjGEOM_').lower()}; haptic geoms are boxes, "
                "planes, cylinders, capsules or spheres"
            )
        geoms.append(g)
    if not geoms:
        raise ModelError(f"environment {path}: body {HAPTIC_BODY!r} holds no geoms")
    if len(geoms) > MAX_PRIMITIVES:
        raise ModelError(f"environment {path}: {len(geoms)} haptic geoms; at most {MAX_PRIMITIVES}")
    size = model.geom_size[geoms].copy()
    spheres = model.geom_type[geoms] == mujoco.mjtGeom.mjGEOM_SPHERE
    size[spheres, 1] = 0.0  # a sphere: a capsule of no length
    primitives = Primitives(
        kinds=np.array([_KINDS[mujoco.mjtGeom(model.geom_type[g])] for g in geoms]),
        pos=data.geom_xpos[geoms].copy(),
        rot=data.geom_xmat[geoms].reshape(-1, 3, 3).copy(),
        size=size,
        names=tuple(_name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in geoms),
        rgba=model.geom_rgba[geoms].copy(),
    )
    return Environment(primitives, path, model)


def wall_plane(wall_point: np.ndarray, normal: np.ndarray) -> Primitives:
    """The flat wall as one plane primitive: the half-space behind its surface, its
    local z axis the outward normal −n."""
    z = -np.asarray(normal, dtype=float)
    x = np.cross([0.0, 0.0, 1.0], z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return Primitives(
        kinds=np.array([PLANE]),
        pos=np.asarray(wall_point, dtype=float)[None].copy(),
        rot=np.stack([x, y, z], axis=1)[None],
        size=np.zeros((1, 3)),
        names=("wall",),
        rgba=np.array([[0.85, 0.35, 0.25, 0.45]]),
    )


def _descends(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body != root and body != 0:
        body = int(model.body_parentid[body])
    return body == root


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, index: int) -> str:
    return mujoco.mj_id2name(model, kind, index) or f"#{index}"


# --- the primitives' geometry (the tour's operator and metrics, the proxy's tests) ---


def primitives_near(primitives: Primitives, point: np.ndarray, radius_m: float) -> list[int]:
    """The primitives whose surface lies within ``radius_m`` of ``point`` (3,)."""
    near = []
    for j in range(len(primitives)):
        local = to_local(primitives.pos[j], primitives.rot[j], *point)
        distance = signed_distance_local(int(primitives.kinds[j]), primitives.size[j], *local)
        if abs(distance) <= radius_m:
            near.append(j)
    return near


def outward_normal(primitives: Primitives, index: int, point: np.ndarray) -> np.ndarray:
    """The outward unit normal of primitive ``index`` at its surface point nearest
    ``point`` (3,), in the world (the face the point is nearest, as the proxy takes it)."""
    kind, size = int(primitives.kinds[index]), primitives.size[index]
    local = to_local(primitives.pos[index], primitives.rot[index], *point)
    face = nearest_face(kind, size, *local, 0.0, 0.0, 0.0)
    return primitives.rot[index] @ np.array(face_normal_local(kind, size, face, *local))


def signed_distance(primitives: Primitives, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance of points (..., 3) to the nearest primitive [m] (< 0 inside one)
    and that primitive's index."""
    points = np.asarray(points, dtype=float)
    flat = points.reshape(-1, 3)
    distance, which = np.empty(len(flat)), np.empty(len(flat), dtype=np.int64)
    kinds = np.ascontiguousarray(primitives.kinds, dtype=np.int64)
    pos, rot = np.ascontiguousarray(primitives.pos), np.ascontiguousarray(primitives.rot)
    size, count = np.ascontiguousarray(primitives.size), len(primitives)
    environment_distance_rows(
        np.ascontiguousarray(flat), kinds, pos, rot, size, count, distance, which
    )
    return distance.reshape(points.shape[:-1]), which.reshape(points.shape[:-1])
