"""``interpolate``: linear interpolation between the last two odometry samples.

At each new sample x̂M(k), arriving at ak, a segment starts from the value the estimate
has at ak (for regular samples, exactly x̂M(k − 1)) and runs linearly to x̂M(k) over
Tk, the interval between the two samples' times (TM when there is none), then holds
x̂M(k) (so a dropped sample holds the last one, and the next segment spans the gap):

    x̂(t) = s + clip((t − ak) / Tk, 0, 1) · wrap(x̂M(k) − s),   s = x̂(ak)

The estimate has no steps and one TM of delay: it reproduces the path the odometry
took one sample late, a causal first-order hold (the "triangle hold" of Franklin,
Powell and Workman, *Digital Control of Dynamic Systems*, 3rd ed., 1998, delayed by one
sample to be causal).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.estimators.base import EstimatorBase, EstimatorContext, EstimatorInput


def segment_value(
    start: np.ndarray,
    delta: np.ndarray,
    start_time_s: np.ndarray,
    duration_s: np.ndarray,
    time_s: float,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The point of a linear segment at ``time_s``, clamped at its ends.

    Args:
      start: where the segment starts, (n, 3) [m, m, rad].
      delta: its displacement, heading wrapped, (n, 3).
      start_time_s: when it starts, (n,) [s].
      duration_s: how long it runs, (n,) [s], > 0.
      time_s: the instant [s].
      out: optional (n, 3) buffer.

    Returns:
      start + clip((time_s − start_time_s) / duration_s, 0, 1)·delta, heading wrapped.
    """
    fraction = np.clip((time_s - start_time_s) / duration_s, 0.0, 1.0)[:, None]  # (n, 1)
    out = np.add(start, fraction * delta, out=out)
    wrap_angle(out[:, 2], out=out[:, 2])
    return out


class LinearInterpolation(EstimatorBase):
    """Linear interpolation between the last two samples (a causal first-order hold,
    Franklin, Powell and Workman 1998): continuous, one TM late."""

    def __init__(self, context: EstimatorContext):
        n = context.nsim
        self._period_s = context.timing.platform_period_s
        self._start = np.zeros((n, 3))
        self._delta = np.zeros((n, 3))
        self._start_time_s = np.zeros(n)
        self._duration_s = np.full(n, self._period_s)
        self._sample_time_s = np.zeros(n)  # odometry_time_s of the segment's target
        self._out = np.zeros((n, 3))

    def reset(self, inputs: EstimatorInput) -> None:
        # A segment of length zero at the start pose.
        self._start[:] = inputs.odometry
        self._delta[:] = 0.0
        self._start_time_s[:] = inputs.time_s
        self._duration_s[:] = self._period_s
        self._sample_time_s[:] = inputs.odometry_time_s
        self._out[:] = inputs.odometry

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        out = segment_value(
            self._start,
            self._delta,
            self._start_time_s,
            self._duration_s,
            inputs.time_s,
            out=self._out,
        )
        new = inputs.odometry_new
        if new.any():
            # The new segment starts where the estimate is now, so out stays as it is.
            interval_s = inputs.odometry_time_s - self._sample_time_s
            duration_s = np.where(interval_s > 0.0, interval_s, self._period_s)
            delta = np.subtract(inputs.odometry, out)
            wrap_angle(delta[:, 2], out=delta[:, 2])
            np.copyto(self._start, out, where=new[:, None])
            np.copyto(self._delta, delta, where=new[:, None])
            np.copyto(self._start_time_s, inputs.time_s, where=new)
            np.copyto(self._duration_s, duration_s, where=new)
            np.copyto(self._sample_time_s, inputs.odometry_time_s, where=new)
        return out
