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
wall's law (:mod:`mhi_mujoco.rendering.wall`) to rounding. The geometry itself is in
:mod:`mhi_mujoco.kernels`.

It is the registered renderer ``proxy`` (:class:`~mhi_mujoco.rendering.base.Renderer`):
``reset(ee_estimate)``, ``render(ee_estimate) -> force`` (n, 3), ``depth`` (n,); its
``series()`` add ``proxy`` (n, 3) and ``contacts`` (n,), the active constraints per
trial; ``sliding`` (n,) bool is the friction state. The loop renders the true
end-effector with a second one (``renders_truth``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mhi_mujoco.kernels import (
    MAX_CONSTRAINTS,
    proxy_force_rows,
    proxy_rows,
)
from mhi_mujoco.rendering.base import RendererBase, RendererContext
from mhi_mujoco.rendering.environment import Primitives, wall_plane


class ProxyRenderer(RendererBase):
    """Renders each trial's primitives from its estimated end-effector, every TH.

    Args:
      primitives: one :class:`Primitives` per trial (the same object for a shared
        environment).
      stiffness_n_per_m, damping_n_s_per_m, force_limit_n: per trial, (n,).
      haptic_period_s: TH [s], for the device point's velocity.
      friction_static, friction_kinetic: μs, μk per trial, (n,) (0: none).
    """

    renders_truth = True

    @classmethod
    def from_context(cls, context: RendererContext) -> ProxyRenderer:
        """The environment's primitives for every trial, or each trial's flat wall as one
        plane; stiffness, damping and limit from ``[wall]``, friction from
        ``[environment]``."""
        n = len(context.scenarios)
        primitives = (
            [context.environment.primitives] * n
            if context.environment is not None
            else [wall_plane(p, q) for p, q in zip(context.wall_point, context.normal, strict=True)]
        )
        return cls(
            primitives,
            context.column(lambda s: s.wall.stiffness_n_per_m),
            context.column(lambda s: s.wall.damping_n_s_per_m),
            context.column(lambda s: s.wall.force_limit_n),
            context.period_s,
            np.array([s.environment.friction_static for s in context.scenarios]),
            np.array([s.environment.friction_kinetic for s in context.scenarios]),
        )

    def series(self) -> dict[str, np.ndarray]:
        return {"proxy": self.proxy, "contacts": self.contacts}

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


def _column(value, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (n,)))
