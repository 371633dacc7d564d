"""``smoother``: the paper's first-order smoother of the odometry (its equations 2 and 3).

    yM(i + 1) = yM(i) + K (x̂M(i) − yM(i))                                  (2)
    K = 1 − (δH / (VM TM))^(1/m),   m = floor(TM / TH)                      (3)

The law itself is in :mod:`mhi_mujoco.estimators.gain`; the heading's innovation is wrapped,
``y += K·wrap(ψ̂ − y)``, so that a heading reported near ±π is smoothed the short way.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.core.validation import check_fields
from mhi_mujoco.estimators.base import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.estimators.gain import SmootherGain, smoother_gain
from mhi_mujoco.estimators.smoothing import Smoother
from mhi_mujoco.kernels import smoother_law
from mhi_mujoco.kernels.fuse import CompiledLaw


@dataclasses.dataclass(frozen=True, kw_only=True)
class SmootherParams:
    """Attributes:
    gain: K in (0, 1]; 0 (the default) means equation 3 from the scenario's TH, TM, VM
      and δH.
    """

    gain: Annotated[float, SmootherGain()] = 0.0

    def __post_init__(self) -> None:
        check_fields(self, "estimator.smoother.")


def resolve_gain(gain: float, context: EstimatorContext) -> np.ndarray:
    """K per trial, (n,): ``gain`` if given, else equation 3 with each trial's VM."""
    if gain:
        return np.full(context.nsim, gain)
    timing, sensing = context.timing, context.sensing
    return np.array(
        [
            smoother_gain(
                timing.haptic_period_s,
                timing.platform_period_s,
                float(vm),
                sensing.encoder_quantum_m,
            )
            for vm in context.max_speed_m_per_s
        ]
    )


class OdometrySmoother(EstimatorBase):
    """The paper's smoother (Ryu et al., "smoothing MP localization signal", eq. 2–3),
    started at the odometry's first sample (the paper's yM(0))."""

    Params = SmootherParams

    def __init__(self, context: EstimatorContext):
        params = parse_params(SmootherParams, context)
        self.gain_K = resolve_gain(params.gain, context)
        self._smoother = Smoother(self.gain_K)
        self.gain_K_rows = self._smoother.gain  # K per trial, (n, 1)

    def reset(self, inputs: EstimatorInput) -> None:
        self._smoother.reset(inputs.odometry)

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        return self._smoother.update(inputs.odometry)

    def compiled_law(self, inputs: EstimatorInput) -> CompiledLaw:
        """``update`` as a step law of the compiled tick (the estimator contract): equation
        2 in place on the state ``reset`` started, which is its output."""
        y = self._smoother.state
        return CompiledLaw(smoother_law, (y, inputs.odometry, self.gain_K_rows), output=y)
