"""The proxy (god-object) renderer: the wall's law generalised to a whole environment.

A proxy p follows the device point x̂E through free space and stays on the surface when
x̂E goes in (Zilles & Salisbury 1995, "A constraint-based god-object method for haptic
display"; Ruspini, Kolarov & Khatib 1997, "The haptic display of complex graphical
environments"). Each tick it moves towards x̂E as far as the surfaces allow: a segment
that would enter a primitive stops on its surface, whose tangent plane becomes a
constraint, and the proxy slides to the point nearest x̂E that satisfies up to three of
them (an edge or a corner of a room); constraints the goal pulls away from are
released. Because the proxy moves by segments, a thin wall cannot be popped through
however fast x̂E crosses it. The force is

    F = K (p − x̂E) − B P ẋE,     P: projection on the constraints' normals,

pushing only, saturated at the device's force limit, with optional friction on the
proxy: the friction cone of Salisbury et al. 1995 ("Haptic rendering: programming touch
interaction with force-feedback devices") with two states kept from tick to tick, as
Hayward & Armstrong 2000 ("A new computational model of friction applied to haptic
rendering") keep the contact's state rather than re-deciding it every tick. Sticking,
the proxy stays while its tangential offset r from the frictionless goal is inside the
static cone, |r| ≤ μs·d (d: the depth of x̂E); past it the proxy breaks away and slides,
dragged at the kinetic cone |r| = μk·d behind the goal, until its slip is slower than
``kernels.STICK_SPEED_M_PER_S`` or the goal comes back inside the kinetic cone (the hand
stopped or reversed). So steady sliding holds μk, where re-testing the static cone every
tick would stick and slip in turn, a sawtooth between μk and μs. The state is per trial
(``sliding``) and starts sticking on every new contact. On one plane the renderer is the
wall's law (:mod:`mhi_mujoco.wall`) to rounding. The geometry itself is in
:mod:`mhi_mujoco.kernels`.

It follows the renderer contract of :class:`~mhi_mujoco.wall.WallRenderer`:
``reset(ee_estimate)``, ``render(ee_estimate) -> force`` (n, 3), ``depth`` (n,); and
adds ``proxy`` (n, 3), ``contacts`` (n,), the active constraints per trial, and
``sliding`` (n,) bool, the friction state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mhi_mujoco.environment import Primitives
from mhi_mujoco.kernels import (
    MAX_CONSTRAINTS,
    environment_distance_rows,
    face_normal_local,
    nearest_face,
    proxy_force_rows,
    proxy_rows,
    signed_distance_local,
    to_local,
)


class ProxyRenderer:
    """Renders each trial's primitives from its estimated end-effector, every TH.

    Args:
      primitives: one :class:`Primitives` per trial (the same object for a shared
        environment).
      stiffness_n_per_m, damping_n_s_per_m, force_limit_n: per trial, (n,).
      haptic_period_s: TH [s], for the device point's velocity.
      friction_static, friction_kinetic: μs, μk per trial, (n,) (0: none).
    """

    def __init__(
        self,
        primitives: Sequence[Primitives],
        stiffness_n_per_m: np.ndarray,
        damping_n_s_per_m: np.ndarray,
        force_limit_n: np.ndarray,
        haptic_period_s: float,
        friction_static: np.ndarray | None = None,
        friction_kinetic: np.ndarray | None = None,
    ):
        n = len(primitives)
        width = max(len(p) for p in primitives)
        self.kinds = np.zeros((n, width), dtype=np.int64)
        self.pos = np.zeros((n, width, 3))
        self.rot = np.tile(np.eye(3), (n, width, 1, 1))
        self.size = np.zeros((n, width, 3))
        self.count = np.array([len(p) for p in primitives], dtype=np.int64)
        for i, p in enumerate(primitives):
            k = len(p)
            self.kinds[i, :k], self.pos[i, :k], self.rot[i, :k], self.size[i, :k] = (
                p.kinds, p.pos, p.rot, p.size,
            )  # fmt: skip
        self.stiffness = _column(stiffness_n_per_m, n)
        self.damping = _column(damping_n_s_per_m, n)
        self.limit = _column(force_limit_n, n)
        self.mu_static = _column(0.0 if friction_static is None else friction_static, n)
        self.mu_kinetic = _column(0.0 if friction_kinetic is None else friction_kinetic, n)
        self.period = float(haptic_period_s)
        self.proxy = np.zeros((n, 3))
        self.contacts = np.zeros(n, dtype=np.int64)
        self.sliding = np.zeros(n, dtype=np.bool_)  # friction: sliding (else sticking)
        self.depth = np.zeros(n)
        self.force = np.zeros((n, 3))
        self._prim = np.zeros((n, MAX_CONSTRAINTS), dtype=np.int64)
        self._face = np.zeros((n, MAX_CONSTRAINTS), dtype=np.int64)
        self._normal = np.zeros((n, MAX_CONSTRAINTS, 3))
        self._point = np.zeros((n, MAX_CONSTRAINTS, 3))
        self._last = np.zeros((n, 3))

    def reset(self, ee_estimate: np.ndarray) -> None:
        """Start with the proxy on the device point (which starts in free space)."""
        self.proxy[:] = ee_estimate
        self._last[:] = ee_estimate
        self.contacts[:] = 0
        self.sliding[:] = False

    def render(self, ee_estimate: np.ndarray) -> np.ndarray:
        """The force for the estimated end-effector x̂E (n, 3), (n, 3) [N]."""
        proxy_rows(
            ee_estimate, self.kinds, self.pos, self.rot, self.size, self.count, self.proxy,
            self.contacts, self._prim, self._face, self._normal, self._point,
            self.mu_static, self.mu_kinetic, self.sliding, self.period,
        )  # fmt: skip
        proxy_force_rows(
            ee_estimate, self._last, self.proxy, self.contacts, self._normal, self.kinds,
            self.pos, self.rot, self.size, self.count, self.stiffness, self.damping,
            self.limit, self.period, self.depth, self.force,
        )  # fmt: skip
        return self.force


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


def _column(value, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (n,)))
