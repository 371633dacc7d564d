"""An operator plug-in for mhi-mujoco: approach the flat wall, press to a depth, hold.

The hand's reference moves along the wall's normal at ``speed_m_per_s`` until it is
``depth_m`` behind the wall's surface, then stays there (the phase ``hold``, which the
stability measures read). Select it with ``operator.name = "press_hold"``.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.plugins import DONE, OperatorBase, OperatorContext, Range


@dataclasses.dataclass(frozen=True, kw_only=True)
class Params:
    """``[operator.press_hold]``.

    Attributes:
      speed_m_per_s: the reference's speed towards the wall [m/s].
      depth_m: how far behind the surface the reference stops [m].
    """

    speed_m_per_s: Annotated[float, Range(1e-4, 1.0)] = 0.05
    depth_m: Annotated[float, Range(0.0, 0.1)] = 0.01


class PressHold(OperatorBase):
    """The reference of every trial: in along the normal, then still."""

    Params = Params
    phases = ("approach", "hold", DONE)

    def __init__(self, context: OperatorContext):
        params = context.params  # each trial's Params, parsed and range-checked
        self.start, self.normal = context.start, context.normal
        self.speed = np.array([p.speed_m_per_s for p in params])
        self.travel = context.wall_distance_m + np.array([p.depth_m for p in params])

    def references(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        moved = self.speed[:, None] * np.asarray(times_s)[None, :]  # (n, B)
        moving = moved < self.travel[:, None]
        along = np.minimum(moved, self.travel[:, None])
        reference = self.start[:, None] + along[..., None] * self.normal[:, None]
        velocity = np.where(
            moving[..., None], self.speed[:, None, None] * self.normal[:, None], 0.0
        )
        return reference, velocity, np.where(moving, 0, 1)
