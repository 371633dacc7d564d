"""The built-in platform controllers (the laws are in :mod:`mhi_mujoco.control.platform`).

- ``velocity``: the ideal inner loop; the platform's velocity servos are commanded
  v = sat_VM(k R(ψ̂)(x̂H − c)), ψ̇ = −kψ wrap(ψ̂ − ψ0).
- ``position_on_odometry``: a PD servo closed on the quantized odometry, its forces held
  for TM (the paper's "position controlled" robot).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.control.base import ControllerContext, ControllerInput
from mhi_mujoco.control.platform import centring_error, platform_command, position_servo
from mhi_mujoco.core.pose import wrap_angle


class VelocityController:
    """``velocity``: the tracking law on the platform's velocity servos.

    Args:
      context: its trials; gains and limits from their ``[platform]`` tables.
    """

    def __init__(self, context: ControllerContext):
        self.centre = context.layout.workspace_centre
        self.tracking_gain = context.column(lambda s: s.platform.tracking_gain_per_s)
        self.yaw_gain = context.column(lambda s: s.platform.yaw_gain_per_s)
        self.max_speed = context.column(lambda s: s.platform.max_speed_m_per_s)
        self.max_yaw_rate = context.column(lambda s: s.platform.max_yaw_rate_rad_per_s)

    def reset(self, odometry: np.ndarray) -> None:
        del odometry

    def error(self, inputs: ControllerInput) -> np.ndarray:
        """The centring error R(ψ̂)(x̂H − c), −wrap(ψ̂ − ψ0), (k, 3)."""
        return centring_error(inputs.arm, self.centre, inputs.odometry[:, 2], inputs.yaw_reference)

    def command(self, inputs: ControllerInput) -> np.ndarray:
        # velocity_command of the centring error, in one compiled pass
        return platform_command(
            inputs.arm, self.centre, inputs.odometry[:, 2], inputs.yaw_reference,
            self.tracking_gain, self.yaw_gain, self.max_speed, self.max_yaw_rate,
        )  # fmt: skip


class PositionServo(VelocityController):
    """``position_on_odometry``: forces F = M ωs² e − 2 ζ M ωs v̂M, v̂M from successive
    odometry samples; its trials' platform actuators become force motors.

    Args:
      context: its trials; bandwidth and damping from their ``[platform]`` tables.
    """

    def __init__(self, context: ControllerContext):
        super().__init__(context)
        self.inertia = context.layout.platform_inertia
        self.period = context.period_s
        self.bandwidth = context.column(lambda s: s.platform.servo_bandwidth_hz)
        self.damping = context.column(lambda s: s.platform.servo_damping_ratio)
        self._before = np.zeros((len(context.trials), 3))

    @classmethod
    def from_context(cls, context: ControllerContext) -> PositionServo:
        """The servo, with its trials' platform servos turned into force motors (gain 1,
        no bias), their controls ranging over the force limits."""
        batch, trials = context.batch, context.trials
        gain, bias = batch.expand("actuator_gainprm"), batch.expand("actuator_biasprm")
        ctrlrange = batch.expand("actuator_ctrlrange")
        for k in context.layout.platform_actuators:
            gain[trials, k, 0] = 1.0
            bias[trials, k, :3] = 0.0
            ctrlrange[trials, k] = context.model.actuator_forcerange[k]
        return cls(context)

    def reset(self, odometry: np.ndarray) -> None:
        self._before = odometry.copy()

    def command(self, inputs: ControllerInput) -> np.ndarray:
        step = inputs.odometry - self._before
        step[:, 2] = wrap_angle(step[:, 2])
        self._before = inputs.odometry.copy()
        return position_servo(
            self.error(inputs), step / self.period, self.inertia, self.bandwidth,
            self.damping, self.max_speed, self.max_yaw_rate,
        )  # fmt: skip
