"""A sensor plug-in for mhi-mujoco, and the estimator that reads it: optical-flow
odometry, faster and finer than the wheels'.

``optical_flow`` (a sensor) measures the platform's pose every ``period_s`` (5 ms by
default, against the wheel odometry's TM = 10 ms), with white noise ``noise_m`` on x and
y and quantized to ``quantum_m`` (0.1 mm, against δM = 1 mm), and holds it in between.
``flow`` (an estimator) hands that reading on, as ``raw`` hands on the wheel odometry:
x̂M from the other sensor. Add the sensor to a scenario and compare::

    mhi-mujoco run wall_slide --set 'sensors.extra=["optical_flow"]' --estimator raw,flow

Every estimator then sees ``inputs.sensors["optical_flow"]`` (``.reading`` (n, 3),
``.new`` (n,)), the sensor's parameters in ``[sensors.optical_flow]``.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.plugins import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    Range,
    SensorBase,
    SensorContext,
    SensorError,
    sample_due,
)
from mhi_mujoco.sensing.sensors import quantize


@dataclasses.dataclass(frozen=True, kw_only=True)
class Params:
    """``[sensors.optical_flow]``.

    Attributes:
      period_s: the sensor's period [s], a multiple of TH.
      quantum_m: its resolution on x and y [m] (the heading is not quantized).
      noise_m: the standard deviation of its white noise on x and y [m].
    """

    period_s: Annotated[float, Range(1e-3, 1.0)] = 0.005
    quantum_m: Annotated[float, Range(0.0, 0.01)] = 1e-4
    noise_m: Annotated[float, Range(0.0, 0.01)] = 0.0


class OpticalFlow(SensorBase):
    """The flow sensor of every trial of a batch (one period for the batch)."""

    Params = Params

    def __init__(self, context: SensorContext):
        params = context.params
        periods = {p.period_s for p in params}
        if len(periods) > 1:
            raise SensorError(
                "sensors.optical_flow.period_s: the trials of one batch share it, got "
                f"{sorted(periods)}"
            )
        haptic = context.scenarios[0].timing.haptic_period_s
        self.every = max(1, round(params[0].period_s / haptic))
        quantum = np.array([p.quantum_m for p in params])  # (n,) on x and y
        self.quantized = quantum[:, None] > 0
        self.quantum = np.where(quantum > 0, quantum, 1.0)[:, None]
        # Every sample's noise drawn once, per trial (a trial's noise does not depend on
        # the batch), so that sensing has no loop over trials; none without noise.
        noise = np.array([[p.noise_m, p.noise_m, 0.0] for p in params])  # (n, 3)
        samples = -(-context.nticks // self.every)
        self.noise = None
        if noise.any():
            draws = [
                np.random.default_rng([int(s), 7]).standard_normal((samples, 3))
                for s in context.seeds
            ]
            self.noise = np.stack(draws, axis=1) * noise  # (samples, n, 3)
        self.reading = np.array(context.start_pose, dtype=float)  # (n, 3), held
        self.new = np.zeros(len(context.seeds), dtype=bool)

    def reset(self, start_pose: np.ndarray) -> None:
        self.reading[:] = start_pose
        self.new[:] = False

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        if not sample_due(tick, self.every, self.new):
            return False
        noisy = pose if self.noise is None else pose + self.noise[tick // self.every]
        xy = noisy[:, :2]
        self.reading[:, :2] = np.where(self.quantized, quantize(xy, self.quantum), xy)
        self.reading[:, 2] = noisy[:, 2]
        self.new[:] = True
        return True


class Flow(EstimatorBase):
    """x̂M from the optical-flow sensor: its held reading."""

    def __init__(self, context: EstimatorContext):
        self.n = context.nsim

    def reset(self, inputs: EstimatorInput) -> None:
        if "optical_flow" not in inputs.sensors:
            raise SensorError(
                "estimator 'flow' reads the sensor 'optical_flow': add it with "
                'sensors.extra = ["optical_flow"]'
            )

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        return inputs.sensors["optical_flow"].reading
