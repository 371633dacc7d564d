"""``predict``: dead reckoning from the last odometry sample with a measured velocity.

Between samples the pose is integrated with the velocity in force over the last tick;
at a sample it restarts from the sample, carried forward over the sample's age:

    x̂(t) = x̂M(k) + v·(t − tk)       at a new sample (tk: when its pose was true)
    x̂(t) = x̂(t − TH) + v·TH          otherwise

so that the estimate has no lag between samples and a delayed sample is predicted
forward. What remains is a step at each sample of the integration's error over TM
(velocity error times TM, plus the odometry's quantization), which ``smoother_predict``
smooths away. This is the textbook dead-reckoning predictor of mobile robotics
(Borenstein, Everett and Feng, "Where am I? Sensors and methods for mobile robot
positioning", University of Michigan, 1996, chapter 1).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

import numpy as np

from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import Choice, check_fields, require_choice
from mhi_mujoco.estimators.base import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)

VelocitySource = Literal["command", "wheel"]
VELOCITY_SOURCES: tuple[str, ...] = ("command", "wheel")

# The EstimatorInput attribute each velocity source reads.
_VELOCITY_FIELDS = {"command": "command", "wheel": "wheel_velocity"}


def dead_reckon(
    pose: np.ndarray,
    velocity: np.ndarray,
    duration_s: np.ndarray | float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The pose reached from ``pose`` after moving at ``velocity`` for ``duration_s``.

    Args:
      pose: (x, y, yaw), (n, 3) [m, m, rad].
      velocity: world-frame (vx, vy, yaw rate), (n, 3) [m/s, m/s, rad/s].
      duration_s: a scalar or per trial, (n, 1) [s].
      out: optional (n, 3) buffer (``pose`` itself for an in-place step).

    Returns:
      pose + velocity·duration, the heading wrapped to (−π, π], (n, 3).
    """
    out = np.add(pose, np.multiply(velocity, duration_s), out=out)
    wrap_angle(out[:, 2], out=out[:, 2])
    return out


class DeadReckoning:
    """The dead-reckoned pose of a group of trials (the law of the module doc).

    Each update integrates the velocity read at the previous update (the one in force
    over the tick just past: a command takes effect after it is issued, and a wheel
    sample is read when it arrives), so a new value is used from the next tick on.

    Args:
      source: ``"wheel"`` (the wheel encoders' velocity) or ``"command"`` (the
        commanded velocity, which the platform's servos follow with a lag).
      nsim: trials in the group (n).

    Attributes:
      pose: the estimate, (n, 3) [m, m, rad], updated in place.
      velocity_used: the velocity integrated over the last update's interval, (n, 3).
      elapsed_s: that interval [s]: TH, and 0 at the update at t = 0 after ``reset``.
    """

    def __init__(self, source: str, nsim: int):
        require_choice("velocity", source, VELOCITY_SOURCES)
        self._field = _VELOCITY_FIELDS[source]
        self.pose = np.zeros((nsim, 3))
        self.velocity_used = np.zeros((nsim, 3))
        self.elapsed_s = 0.0
        self._velocity = np.zeros((nsim, 3))  # read at the last update
        self._time_s = 0.0

    def reset(self, inputs: EstimatorInput) -> None:
        """Start at the first odometry sample (the known start pose)."""
        self.pose[:] = inputs.odometry
        self._velocity[:] = getattr(inputs, self._field)
        self._time_s = inputs.time_s

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        """Advance to ``inputs.time_s``; return the dead-reckoned pose, (n, 3)."""
        self.elapsed_s = inputs.time_s - self._time_s
        self._time_s = inputs.time_s
        self.velocity_used[:] = self._velocity
        dead_reckon(self.pose, self.velocity_used, self.elapsed_s, out=self.pose)
        new = inputs.odometry_new
        if new.any():
            age_s = (inputs.time_s - inputs.odometry_time_s)[:, None]  # (n, 1)
            restart = dead_reckon(inputs.odometry, self.velocity_used, age_s)
            np.copyto(self.pose, restart, where=new[:, None])
        self._velocity[:] = getattr(inputs, self._field)
        return self.pose


@dataclasses.dataclass(frozen=True, kw_only=True)
class PredictParams:
    """Attributes:
    velocity: the velocity integrated: ``"wheel"`` (the default: the wheel encoders'
      measurement, held between its samples) or ``"command"`` (the last commanded
      velocity; the servos reach it with a ~50 ms lag, so it leads the motion).
    """

    velocity: Annotated[VelocitySource, Choice(VELOCITY_SOURCES)] = "wheel"

    def __post_init__(self) -> None:
        check_fields(self, "estimator.predict.")


class DeadReckoningPredictor(EstimatorBase):
    """Dead reckoning from the last odometry sample (Borenstein et al. 1996, ch. 1):
    no lag and no smoothing; a step at each sample of the prediction's error."""

    Params = PredictParams

    def __init__(self, context: EstimatorContext):
        params = parse_params(PredictParams, context)
        self._reckoning = DeadReckoning(params.velocity, context.nsim)

    def reset(self, inputs: EstimatorInput) -> None:
        self._reckoning.reset(inputs)

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        return self._reckoning.update(inputs)
