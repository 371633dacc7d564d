"""The platform controller: keep the haptic device at the centre of its workspace.

Every TM the platform is commanded a velocity that carries the device base towards
the end-effector (the paper's tracking idea: xH, the end-effector in the device
frame, is the platform's tracking error), limited to VM:

    v = sat_VM( k · R(ψ̂) (x̂H − c) ),   ψ̇ = −kψ wrap(ψ̂ − ψ0),

with c the workspace centre and ψ̂ the odometry heading.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mhi_mujoco.pose import rotate_z, wrap_angle
from mhi_mujoco.validation import require_positive, require_range


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlatformCfg:
    """Platform speed limit, tracking gains and start pose.

    Attributes:
      max_speed_m_per_s: VM, the platform's translational speed limit [m/s] (Table 1: 0.4).
      tracking_gain_per_s: k, commanded speed per metre of workspace offset [1/s].
      yaw_gain_per_s: kψ, heading hold gain [1/s].
      max_yaw_rate_rad_per_s: heading rate limit [rad/s].
      start_pose: initial (x [m], y [m], yaw [rad]).
    """

    max_speed_m_per_s: float = 0.4
    tracking_gain_per_s: float = 5.0
    yaw_gain_per_s: float = 2.0
    max_yaw_rate_rad_per_s: float = 1.0
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        require_range("platform.max_speed_m_per_s", self.max_speed_m_per_s, 1e-6, 5.0)
        require_range("platform.tracking_gain_per_s", self.tracking_gain_per_s, 0.0, 100.0)
        require_range("platform.yaw_gain_per_s", self.yaw_gain_per_s, 0.0, 100.0)
        require_positive("platform.max_yaw_rate_rad_per_s", self.max_yaw_rate_rad_per_s)
        for i, value in enumerate(self.start_pose):
            limit = 1e3 if i < 2 else 100.0  # [m] for x and y, [rad] for the heading
            require_range(f"platform.start_pose[{i}]", value, -limit, limit)


def limit_speed(velocity: np.ndarray, max_speed: np.ndarray) -> np.ndarray:
    """Scale each row of ``velocity`` (n, 2) down to at most ``max_speed`` (n,) in norm."""
    speed = np.linalg.norm(velocity, axis=1)
    scale = np.minimum(1.0, max_speed / np.maximum(speed, 1e-12))
    return velocity * scale[:, None]


def platform_command(
    arm_position: np.ndarray,
    workspace_centre: np.ndarray,
    yaw_estimate: np.ndarray,
    yaw_reference: np.ndarray,
    tracking_gain: np.ndarray,
    yaw_gain: np.ndarray,
    max_speed: np.ndarray,
    max_yaw_rate: np.ndarray,
) -> np.ndarray:
    """Velocity command (vx, vy, ψ̇) in the world frame, (n, 3).

    Args:
      arm_position: x̂H, end-effector in the device frame (encoders), (n, 3) [m].
      workspace_centre: c in the device frame, (3,) [m].
      yaw_estimate: ψ̂, (n,) [rad].
      yaw_reference: ψ0, (n,) [rad].
      tracking_gain: k, (n,) [1/s].
      yaw_gain: kψ, (n,) [1/s].
      max_speed: VM, (n,) [m/s].
      max_yaw_rate: (n,) [rad/s].
    """
    offset_world = rotate_z(arm_position - workspace_centre, yaw_estimate)
    velocity = limit_speed(tracking_gain[:, None] * offset_world[:, :2], max_speed)
    # The heading error the short way round: odometry may report the heading wrapped.
    yaw_error = wrap_angle(yaw_estimate - yaw_reference)
    yaw_rate = np.clip(-yaw_gain * yaw_error, -max_yaw_rate, max_yaw_rate)
    return np.column_stack([velocity, yaw_rate])
