"""A renderer plug-in for mhi-mujoco: the flat wall with a passivity controller.

The wall's own law (``mhi_mujoco.rendering.wall``) renders the force; a passivity
observer and controller (Hannaford & Ryu 2002, "Time-domain passivity control of haptic
interfaces") watch the energy the wall has taken from the hand through the force it held over the
last tick (a sampled wall's force is held: that is where its energy leaks),

    W(n) = W(n − 1) − F(n − 1)·(x̂E(n) − x̂E(n − 1)),

and, whenever W < 0 (the sampled wall has given out energy it never received), add the
damping α = −W / (T |v|²), v = (x̂E(n) − x̂E(n − 1)) / T, that dissipates it, capped at
``max_damping_n_s_per_m``: F ← F − α v. Select it with ``renderer.name = "passive_wall"``.

It sees the wall through x̂E, so it keeps what x̂E shows passive: on ``wall_tap`` with
the true pose (``--estimator oracle``) at 25 N/mm, past the sampled wall's boundary, it
cuts the energy the wall gives the hand from 29 to 4 mJ and the limit cycle from 4.5 to
1.0 N; under raw odometry (1.5 N/mm) the energy the odometry's steps put in is mostly
invisible to it (14 mJ either way).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.plugins import Range, RendererBase, RendererContext
from mhi_mujoco.rendering.wall import WallRenderer


@dataclasses.dataclass(frozen=True, kw_only=True)
class Params:
    """``[renderer.passive_wall]``.

    Attributes:
      max_damping_n_s_per_m: the largest damping the controller adds [N·s/m].
    """

    # The framework checks the range and names the full key in its message.
    max_damping_n_s_per_m: Annotated[float, Range(0.0, 1e4)] = 200.0


class PassiveWall(RendererBase):
    """The flat wall of ``[wall]``, kept passive by the observer and controller."""

    Params = Params

    def __init__(self, context: RendererContext):
        self.wall = WallRenderer.from_context(context)
        self.max_damping = np.array([p.max_damping_n_s_per_m for p in context.params])
        self.period = context.period_s
        n = len(context.scenarios)
        self.force = np.zeros((n, 3))
        self.depth = self.wall.depth
        self.energy = np.zeros(n)  # W, the energy the wall has taken from the hand [J]
        self.damping = np.zeros(n)  # α of the last tick [N·s/m]
        self._last = np.zeros((n, 3))

    def reset(self, ee_estimate: np.ndarray) -> None:
        self.wall.reset(ee_estimate)
        self._last[:] = ee_estimate
        self.energy[:] = 0.0

    def render(self, ee_estimate: np.ndarray) -> np.ndarray:
        step = ee_estimate - self._last
        self._last[:] = ee_estimate
        # self.force still holds what was applied over the last tick (after the safety).
        self.energy -= np.einsum("ij,ij->i", self.force, step)
        velocity = step / self.period
        force = self.wall.render(ee_estimate)
        speed2 = np.einsum("ij,ij->i", velocity, velocity)
        needed = -self.energy / (self.period * np.maximum(speed2, 1e-12))
        self.damping = np.where((self.energy < 0.0) & (speed2 > 1e-12), needed, 0.0)
        np.minimum(self.damping, self.max_damping, out=self.damping)
        self.force[:] = force - self.damping[:, None] * velocity
        self.energy += self.damping * speed2 * self.period
        return self.force
