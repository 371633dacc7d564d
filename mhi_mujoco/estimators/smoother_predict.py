"""``smoother_predict``: the paper's smoother applied to the dead-reckoned estimate.

The paper's smoother (equation 2) lags a moving platform: its input, the held
odometry, is on average about half a TM behind, and equation 2 adds v·TH·(1 − K)/K.
Here its input is
``predict``'s dead-reckoned pose x̂DR, which moves with the platform, and its own state
is moved with the same velocity before the step, so that only the innovation, the step
x̂DR makes at each sample, is smoothed:

    y⁻(i) = y(i − 1) + v·TH                                   (the prediction)
    y(i)  = y⁻(i) + K (x̂DR(i) − y⁻(i))                        (equation 2)

with the heading's innovation wrapped and K from equation 3 unless given. With an
exact velocity and exact odometry x̂DR is the true pose and y tracks it with no lag;
otherwise each step of x̂DR is spread over about 1/K ticks, as the paper's smoother
spreads the odometry's steps. The construction is a predictor–corrector: a
complementary filter that takes the velocity's high frequencies and the odometry's
low ones (Ryu et al.'s smoother with the prediction of ``predict`` in front).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.core.validation import Choice, check_fields
from mhi_mujoco.estimators.base import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.estimators.gain import SmootherGain
from mhi_mujoco.estimators.predict import (
    VELOCITY_SOURCES,
    DeadReckoning,
    VelocitySource,
    dead_reckon,
)
from mhi_mujoco.estimators.smoother import resolve_gain
from mhi_mujoco.estimators.smoothing import smoother_step


@dataclasses.dataclass(frozen=True, kw_only=True)
class SmootherPredictParams:
    """Attributes:
    gain: K in (0, 1]; 0 (the default) means equation 3 from the scenario's TH, TM, VM
      and δH (the scenario's ``estimator.gain`` applies here too).
    velocity: the velocity of the prediction, as ``predict``'s: ``"wheel"`` (the
      default) or ``"command"``.
    """

    gain: Annotated[float, SmootherGain()] = 0.0
    velocity: Annotated[VelocitySource, Choice(VELOCITY_SOURCES)] = "wheel"

    def __post_init__(self) -> None:
        check_fields(self, "estimator.smoother_predict.")


class PredictiveSmoother(EstimatorBase):
    """The paper's smoother (Ryu et al., eq. 2–3) on the innovation of dead reckoning
    (Borenstein et al. 1996): the smoother's continuity without its lag."""

    Params = SmootherPredictParams

    def __init__(self, context: EstimatorContext):
        params = parse_params(SmootherPredictParams, context)
        self.gain_K = resolve_gain(params.gain, context)
        self._gain = self.gain_K.reshape(-1, 1)  # (n, 1)
        self._reckoning = DeadReckoning(params.velocity, context.nsim)
        self._y = np.zeros((context.nsim, 3))

    def reset(self, inputs: EstimatorInput) -> None:
        self._reckoning.reset(inputs)
        self._y[:] = inputs.odometry

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        reckoned = self._reckoning.update(inputs)
        # y⁻: moved with the velocity the dead reckoning used over this tick.
        dead_reckon(self._y, self._reckoning.velocity_used, self._reckoning.elapsed_s, out=self._y)
        return smoother_step(self._y, reckoned, self._gain, out=self._y, heading_axis=2)
