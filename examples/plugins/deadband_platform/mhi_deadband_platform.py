"""A platform controller plug-in for mhi-mujoco: the tracking law with a deadband.

The built-in ``velocity`` controller moves the platform as soon as the hand leaves the
workspace centre. This one lets the hand roam a disc of ``radius_m`` around it with the
platform standing still (no odometry steps while the hand stays inside), and tracks
only the offset beyond it:

    e' = e · max(0, 1 − r / |e|),   v = sat_VM(k R(ψ̂) e').

Select it with ``platform.controller.name = "deadband"``.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.control.platform import centring_error, velocity_command
from mhi_mujoco.plugins import ControllerContext, ControllerInput, Range


@dataclasses.dataclass(frozen=True, kw_only=True)
class Params:
    """``[platform.controller.deadband]``.

    Attributes:
      radius_m: the deadband's radius around the workspace centre [m].
    """

    radius_m: Annotated[float, Range(0.0, 0.2)] = 0.02


class Deadband:
    """The velocity law on the centring error beyond the deadband."""

    Params = Params

    def __init__(self, context: ControllerContext):
        self.radius = np.array([p.radius_m for p in context.params])
        self.centre = context.layout.workspace_centre
        self.gain = context.column(lambda s: s.platform.tracking_gain_per_s)
        self.yaw_gain = context.column(lambda s: s.platform.yaw_gain_per_s)
        self.max_speed = context.column(lambda s: s.platform.max_speed_m_per_s)
        self.max_yaw_rate = context.column(lambda s: s.platform.max_yaw_rate_rad_per_s)

    def reset(self, odometry: np.ndarray) -> None:
        del odometry

    def command(self, inputs: ControllerInput) -> np.ndarray:
        error = centring_error(inputs.arm, self.centre, inputs.odometry[:, 2], inputs.yaw_reference)
        distance = np.linalg.norm(error[:, :2], axis=1)
        error[:, :2] *= np.maximum(0.0, 1.0 - self.radius / np.maximum(distance, 1e-12))[:, None]
        return velocity_command(error, self.gain, self.yaw_gain, self.max_speed, self.max_yaw_rate)
