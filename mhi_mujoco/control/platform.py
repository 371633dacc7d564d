"""The platform controller: keep the haptic device at the centre of its workspace.

Every TM the platform is commanded a velocity that carries the device base towards
the end-effector (the paper's tracking idea: xH, the end-effector in the device
frame, is the platform's tracking error), limited to VM:

    v = sat_VM( k · R(ψ̂) (x̂H − c) ),   ψ̇ = −kψ wrap(ψ̂ − ψ0),

with c the workspace centre and ψ̂ the odometry heading. The wheel servos that realise
v are MuJoCo velocity actuators acting on the true wheel speed (``control =
"velocity"``, the default): an ideal inner loop.

``control = "position_on_odometry"`` closes the platform's own loop on its quantized
odometry instead, as on a robot that is "position controlled" (the paper's
assumption): every TM a PD servo of bandwidth ωs and damping ratio ζ pushes the
platform towards the pose that centres the device, with forces held for TM,

    F = M ωs² e − 2 ζ M ωs v̂M,   e = sat(R(ψ̂)(x̂H − c)),   v̂M = (x̂M(i) − x̂M(i−1)) / TM,

M the platform's mass (inertia about z for the heading, whose e is −wrap(ψ̂ − ψ0)).
The velocity v̂M comes from differences of quantized samples, δM/TM = 0.1 m/s per
quantum at Table 1's values, so the servo hunts about its set-point: the platform's
own motion then reaches the estimate as the odometry's steps do. e is saturated at
VM/ωs (and the heading's at the yaw rate limit over ωs) so that the servo's speed
stays about VM.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.control.base import CONTROLLERS, ControllerCfg
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import (
    Positive,
    Range,
    check_fields,
    require_range,
)
from mhi_mujoco.kernels import (
    centring_error_rows,
    limit_speed_rows,
    platform_command_rows,
    velocity_command_rows,
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlatformCfg:
    """Platform speed limit, tracking gains and start pose.

    Attributes:
      max_speed_m_per_s: VM, the platform's translational speed limit [m/s] (Table 1: 0.4).
      tracking_gain_per_s: k, commanded speed per metre of workspace offset [1/s].
      yaw_gain_per_s: kψ, heading hold gain [1/s].
      max_yaw_rate_rad_per_s: heading rate limit [rad/s].
      start_pose: initial (x [m], y [m], yaw [rad]).
      control: the platform controller's name (a registered one): "velocity" (ideal
        wheel-speed servos), "position_on_odometry" (a PD servo closed on the quantized
        odometry every TM; see the module docstring), or a plug-in's.
      controller: the ``[platform.controller]`` table: ``name`` (the same choice as
        ``control``, which it overrides) and each controller's parameters.
      servo_bandwidth_hz: ωs/2π of the position servo [Hz].
      servo_damping_ratio: ζ of the position servo.
    """

    max_speed_m_per_s: Annotated[float, Range(1e-6, 5.0)] = 0.4
    tracking_gain_per_s: Annotated[float, Range(0.0, 100.0)] = 5.0
    yaw_gain_per_s: Annotated[float, Range(0.0, 100.0)] = 2.0
    max_yaw_rate_rad_per_s: Annotated[float, Positive()] = 1.0
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    control: str = "velocity"
    controller: ControllerCfg = dataclasses.field(default_factory=ControllerCfg)
    # Above a tenth of the odometry rate a servo closed on it is no longer sampled well
    # (and a 150 kg platform's wheel servos rarely exceed ~20 Hz).
    servo_bandwidth_hz: Annotated[float, Range(0.1, 20.0)] = 5.0
    servo_damping_ratio: Annotated[float, Range(0.05, 5.0)] = 0.7

    def __post_init__(self) -> None:
        check_fields(self, "platform.")
        CONTROLLERS.require("platform.control", self.control)
        if self.controller.name and self.control not in ("velocity", self.controller.name):
            raise ScenarioError(
                f"platform.controller.name = {self.controller.name!r} and platform.control = "
                f"{self.control!r} name two controllers; give one"
            )
        for i, value in enumerate(self.start_pose):
            limit = 1e3 if i < 2 else 100.0  # [m] for x and y, [rad] for the heading
            require_range(f"platform.start_pose[{i}]", value, -limit, limit)


def controller_name(cfg: PlatformCfg) -> str:
    """The platform controller a ``[platform]`` table chooses."""
    return cfg.controller.name or cfg.control


def _rows(value, n: int) -> np.ndarray:
    """``value`` as n floats (one per row; a scalar is every row's)."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,))


def limit_speed(velocity: np.ndarray, max_speed: np.ndarray) -> np.ndarray:
    """Scale each row of ``velocity`` (n, 2) down to at most ``max_speed`` (n,) in norm."""
    velocity = np.asarray(velocity, dtype=float)
    out = np.empty(velocity.shape)
    limit_speed_rows(velocity, _rows(max_speed, len(velocity)), out)
    return out


def centring_error(
    arm_position: np.ndarray,
    workspace_centre: np.ndarray,
    yaw_estimate: np.ndarray,
    yaw_reference: np.ndarray,
) -> np.ndarray:
    """How far the platform is from the pose that centres the device, (n, 3): the
    world-frame offset R(ψ̂)(x̂H − c) in x and y [m], −wrap(ψ̂ − ψ0) for the heading [rad]
    (the heading error the short way round: odometry may report the heading wrapped).

    Args:
      arm_position: x̂H, end-effector in the device frame (encoders), (n, 3) [m].
      workspace_centre: c in the device frame, (3,) [m].
      yaw_estimate: ψ̂, (n,) [rad].
      yaw_reference: ψ0, (n,) [rad].
    """
    arm = np.asarray(arm_position, dtype=float)
    yaw, n = _rows(yaw_estimate, len(arm)), len(arm)
    out = np.empty((n, 3))
    centre = np.asarray(workspace_centre, dtype=float)
    centring_error_rows(arm, centre, np.cos(yaw), np.sin(yaw), yaw, _rows(yaw_reference, n), out)
    return out


def velocity_command(
    error: np.ndarray,
    tracking_gain: np.ndarray,
    yaw_gain: np.ndarray,
    max_speed: np.ndarray,
    max_yaw_rate: np.ndarray,
) -> np.ndarray:
    """Velocity command (vx, vy, ψ̇) in the world frame from the centring error, (n, 3).

    Args:
      error: :func:`centring_error`, (n, 3).
      tracking_gain: k, (n,) [1/s].
      yaw_gain: kψ, (n,) [1/s].
      max_speed: VM, (n,) [m/s].
      max_yaw_rate: (n,) [rad/s].
    """
    error = np.asarray(error, dtype=float)
    n = len(error)
    out = np.empty((n, 3))
    velocity_command_rows(
        error, _rows(tracking_gain, n), _rows(yaw_gain, n), _rows(max_speed, n),
        _rows(max_yaw_rate, n), out,
    )  # fmt: skip
    return out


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
    """Velocity command (vx, vy, ψ̇) in the world frame, (n, 3): :func:`velocity_command`
    of the :func:`centring_error`, in one compiled pass (the same scalar laws).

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
    arm = np.asarray(arm_position, dtype=float)
    n = len(arm)
    yaw = _rows(yaw_estimate, n)
    out = np.empty((n, 3))
    platform_command_rows(
        arm, np.asarray(workspace_centre, dtype=float), np.cos(yaw), np.sin(yaw), yaw,
        _rows(yaw_reference, n), _rows(tracking_gain, n), _rows(yaw_gain, n),
        _rows(max_speed, n), _rows(max_yaw_rate, n), out,
    )  # fmt: skip
    return out


def position_servo(
    error: np.ndarray,
    odometry_velocity: np.ndarray,
    inertia: np.ndarray,
    bandwidth_hz: np.ndarray,
    damping_ratio: np.ndarray,
    max_speed: np.ndarray,
    max_yaw_rate: np.ndarray,
) -> np.ndarray:
    """Forces (Fx, Fy, τz) of the position servo closed on odometry, (n, 3).

    Args:
      error: :func:`centring_error`, (n, 3).
      odometry_velocity: v̂M from successive odometry samples, (n, 3) [m/s, rad/s].
      inertia: the platform's mass along x, y and inertia about z, (3,).
      bandwidth_hz: ωs/2π, (n,) [Hz].
      damping_ratio: ζ, (n,).
      max_speed: VM, (n,) [m/s].
      max_yaw_rate: (n,) [rad/s].
    """
    omega = 2.0 * np.pi * bandwidth_hz
    # Saturate the error so that ωs e stays within VM and the yaw rate limit.
    planar = limit_speed(error[:, :2], max_speed / omega)
    heading = np.clip(error[:, 2], -max_yaw_rate / omega, max_yaw_rate / omega)
    saturated = np.column_stack([planar, heading])
    w = omega[:, None]
    return inertia * (w**2 * saturated - 2.0 * damping_ratio[:, None] * w * odometry_velocity)
