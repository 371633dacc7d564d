"""``alpha_beta``: an α–β tracker per axis, with Kalata's gains (Kalata 1984).

Each of x, y and yaw carries a position and a velocity. Every tick the position is
predicted, x += v·TH, and that prediction is the estimate; at a new odometry sample z
(period T = TM) the residual corrects both:

    r = wrap(z − x),   x += α r,   v += (β / T) r

The gains are those of the steady-state Kalman filter for a constant-velocity target
driven by white acceleration of standard deviation σa, sampled every T with white
measurement noise σn. Kalata ("The tracking index: a generalized parameter for α–β
and α–β–γ target trackers", IEEE Trans. Aerospace and Electronic Systems 20(2),
1984) writes them through one number, the tracking index Λ = σa T² / σn:

    α = −(Λ² + 8Λ − (Λ + 4)·√(Λ² + 8Λ)) / 8
    β = (Λ² + 4Λ − Λ·√(Λ² + 8Λ)) / 4             (so that Λ² = β² / (1 − α))

The odometry's noise is its quantization, σn² = δ²/12 (δM on x and y, the heading
quantum on yaw), plus the scenario's white noise. A sample that arrives late (its
``odometry_time_s`` before the tick) is compared with the prediction carried back to
its time, x − v·(age), so that a constant delay does not bias the estimate.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import Range, check_fields, require_range
from mhi_mujoco.estimators.base import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.estimators.predict import dead_reckon
from mhi_mujoco.sensing.sensors import SensingCfg

# Process noise: the platform follows a hand that walks and reaches. It speeds up to
# VM (0.4 m/s) over a few tenths of a second and otherwise moves nearly steadily, so
# its acceleration is of the order of 1 m/s² (the servos' peak, VM over their 50 ms
# time constant, lasts only while a commanded step settles); its heading, limited to
# 1 rad/s, likewise turns with about 1 rad/s².
DEFAULT_ACCELERATION_STD_M_PER_S2 = 1.0
DEFAULT_YAW_ACCELERATION_STD_RAD_PER_S2 = 1.0
_ACCELERATION_STD_RANGE = (1e-6, 1e3)  # [m/s²] or [rad/s²]; 0 would never correct


def per_axis(linear: float, yaw: float) -> np.ndarray:
    """A parameter of x and y and one of the heading as a (3,) array for (x, y, yaw)."""
    return np.array([linear, linear, yaw], dtype=float)


def odometry_noise_std(sensing: SensingCfg) -> np.ndarray:
    """The odometry's measurement noise per axis: quantization and white noise.

    Args:
      sensing: the sensing configuration (δM, the heading quantum, the noise).

    Returns:
      σn = √(δ²/12 + noise²) for (x, y, yaw), (3,) [m, m, rad].
    """
    quantum = per_axis(sensing.odometry_quantum_m, sensing.odometry_yaw_quantum_rad)
    noise = per_axis(sensing.odometry_noise_m, sensing.odometry_yaw_noise_rad)
    return np.sqrt(quantum**2 / 12.0 + noise**2)


def validate_acceleration_std(name: str, linear: float, yaw: float) -> None:
    """Check the process-noise parameters of estimator ``name``."""
    low, high = _ACCELERATION_STD_RANGE
    require_range(f"estimator.{name}.acceleration_std_m_per_s2", linear, low, high)
    require_range(f"estimator.{name}.yaw_acceleration_std_rad_per_s2", yaw, low, high)


def tracking_index(
    acceleration_std: np.ndarray | float, period_s: float, noise_std: np.ndarray | float
) -> np.ndarray:
    """Kalata's tracking index Λ = σa T² / σn (dimensionless).

    Args:
      acceleration_std: σa, the white acceleration's standard deviation [m/s²].
      period_s: T, the measurement period [s].
      noise_std: σn, the measurement noise's standard deviation [m].
    """
    return np.asarray(acceleration_std) * period_s**2 / np.asarray(noise_std)


def alpha_beta_gains(tracking_index: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Kalata's (1984) steady-state α and β for the tracking index Λ.

    Args:
      tracking_index: Λ > 0, any shape.

    Returns:
      (α, β), each the shape of ``tracking_index``: α in (0, 1), β in (0, 2).
    """
    lam = np.asarray(tracking_index, dtype=float)
    root = np.sqrt(lam**2 + 8.0 * lam)
    alpha = -(lam**2 + 8.0 * lam - (lam + 4.0) * root) / 8.0
    beta = (lam**2 + 4.0 * lam - lam * root) / 4.0
    return alpha, beta


@dataclasses.dataclass(frozen=True, kw_only=True)
class AlphaBetaParams:
    """Attributes:
    alpha: α in (0, 1]; 0 (the default) means Kalata's from the tracking index.
    beta: β in (0, 2]; 0 (the default) means Kalata's from the tracking index.
    acceleration_std_m_per_s2: σa of x and y, the white acceleration the tracker
      expects [m/s²] (see DEFAULT_ACCELERATION_STD_M_PER_S2 for the choice).
    yaw_acceleration_std_rad_per_s2: σa of the heading [rad/s²].
    """

    alpha: Annotated[float, Range(0.0, 1.0)] = 0.0
    beta: Annotated[float, Range(0.0, 2.0)] = 0.0
    acceleration_std_m_per_s2: float = DEFAULT_ACCELERATION_STD_M_PER_S2
    yaw_acceleration_std_rad_per_s2: float = DEFAULT_YAW_ACCELERATION_STD_RAD_PER_S2

    def __post_init__(self) -> None:
        check_fields(self, "estimator.alpha_beta.")
        if self.alpha and self.beta and 2.0 * self.alpha + self.beta >= 4.0:
            raise ScenarioError(
                f"estimator.alpha_beta.beta = {self.beta!r}: with alpha = {self.alpha!r} "
                "the tracker is unstable (it needs 2·alpha + beta < 4)"
            )
        validate_acceleration_std(
            "alpha_beta", self.acceleration_std_m_per_s2, self.yaw_acceleration_std_rad_per_s2
        )


class AlphaBetaTracker(EstimatorBase):
    """An α–β tracker per axis with the gains of Kalata's tracking index (Kalata,
    IEEE Trans. AES 20(2), 1984), started at rest at the first sample.

    Attributes:
      alpha, beta: the gains used for (x, y, yaw), (3,).
    """

    Params = AlphaBetaParams

    def __init__(self, context: EstimatorContext):
        params = parse_params(AlphaBetaParams, context)
        period_s = context.timing.platform_period_s
        sigma_a = per_axis(params.acceleration_std_m_per_s2, params.yaw_acceleration_std_rad_per_s2)
        index = tracking_index(sigma_a, period_s, odometry_noise_std(context.sensing))
        alpha, beta = alpha_beta_gains(index)
        self.alpha = np.full(3, params.alpha) if params.alpha else alpha
        self.beta = np.full(3, params.beta) if params.beta else beta
        self._beta_per_s = self.beta / period_s
        self._position = np.zeros((context.nsim, 3))
        self._velocity = np.zeros((context.nsim, 3))
        self._time_s = 0.0

    def reset(self, inputs: EstimatorInput) -> None:
        self._position[:] = inputs.odometry
        self._velocity[:] = 0.0
        self._time_s = inputs.time_s

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        x, v = self._position, self._velocity
        dead_reckon(x, v, inputs.time_s - self._time_s, out=x)
        self._time_s = inputs.time_s
        new = inputs.odometry_new
        if new.any():
            age_s = (inputs.time_s - inputs.odometry_time_s)[:, None]  # (n, 1)
            residual = inputs.odometry - (x - v * age_s)
            wrap_angle(residual[:, 2], out=residual[:, 2])
            residual *= new[:, None]  # no correction where no sample came
            x += self.alpha * residual
            v += self._beta_per_s * residual
            wrap_angle(x[:, 2], out=x[:, 2])
        return x
