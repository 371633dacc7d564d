"""An operator plug-in for mhi-mujoco: approach the flat wall, press to a depth, hold.

The hand's reference moves along the wall's normal at ``speed_m_per_s`` until it is
``depth_m`` behind the wall's surface, then stays there (the phase ``hold``, which the
stability measures read). Select it with ``operator.name = "press_hold"``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.operators.base import DONE, OperatorBase, OperatorContext


@dataclasses.dataclass(frozen=True, kw_only=True)
class Params:
    """``[operator.press_hold]``.

    Attributes:
      speed_m_per_s: the reference's speed towards the wall [m/s].
      depth_m: how far behind the surface the reference stops [m].
    """

    speed_m_per_s: float = 0.05
    depth_m: float = 0.01

    def __post_init__(self) -> None:
        if not 1e-4 <= self.speed_m_per_s <= 1.0:
            raise ScenarioError(
                f"operator.press_hold.speed_m_per_s = {self.speed_m_per_s!r}: must be in "
                "[0.0001, 1]"
            )
        if not 0.0 <= self.depth_m <= 0.1:
            raise ScenarioError(
                f"operator.press_hold.depth_m = {self.depth_m!r}: must be in [0, 0.1]"
            )


class PressHold(OperatorBase):
    """The reference of every trial: in along the normal, then still."""

    Params = Params
    phases = ("approach", "hold", DONE)

    def __init__(self, context: OperatorContext):
        params = [p if p is not None else Params() for p in context.params]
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
