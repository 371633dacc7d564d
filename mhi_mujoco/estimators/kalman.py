"""``kalman``: a constant-velocity Kalman filter per axis, run at the haptic rate.

Each of x, y and yaw is an independent state [p, v] (Bar-Shalom, Li and Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, Wiley 2001, chapter 6:
the discrete white-noise-acceleration model). Every tick, over the time dt since the last:

    x⁻ = F x,   P⁻ = F P Fᵀ + Q,   F = [[1, dt], [0, 1]],
    Q = σa² [[dt⁴/4, dt³/2], [dt³/2, dt²]]

and each scalar measurement z = H x + noise (variance R) that arrived updates it:

    S = H P Hᵀ + R,   K = P Hᵀ / S,   x += K (z − H x),   P −= K S Kᵀ

- odometry, at each new sample: H = [1, −τ] with τ the sample's age (t minus its
  ``odometry_time_s``, 0 without delay: the pose τ ago under constant velocity), R the
  quantization and noise δ²/12 + noise² (δM on x and y, the heading quantum on yaw);
  the heading's innovation is wrapped to (−π, π];
- velocity, H = [0, 1], one of: the wheel encoders' velocity at each new wheel sample,
  R = (encoder quantum / wheel period)²/12 + noise² (the counts over a period are
  quantized; the sample is the mean velocity over the period, treated as the velocity
  now, which is half a period stale); or the command at every tick, as a
  pseudo-measurement with R = σcmd² (the command is not the velocity: the servos
  reach it with a ~50 ms time constant, so while the platform accelerates the command
  leads it by far more than σcmd, and the filter leads with it); or none.

The covariance is kept per trial and axis as three elementwise arrays (p00, p01, p11),
so that the filter is vectorised over both without per-trial objects. It starts at the
first sample with P = diag(R, VM²) and v = 0 (VM per trial; the heading-rate limit for
yaw); reset fuses that sample, so update does not fuse it again.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal, NamedTuple

import numpy as np

from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import Choice, Range, check_fields
from mhi_mujoco.estimators.alpha_beta import (
    DEFAULT_ACCELERATION_STD_M_PER_S2,
    DEFAULT_YAW_ACCELERATION_STD_RAD_PER_S2,
    odometry_noise_std,
    per_axis,
    validate_acceleration_std,
)
from mhi_mujoco.estimators.base import (
    EstimatorBase,
    EstimatorContext,
    EstimatorInput,
    parse_params,
)
from mhi_mujoco.sensing.sensors import SensingCfg
from mhi_mujoco.sensing.timing import TimingCfg

KalmanVelocity = Literal["wheel", "command", "none"]
KALMAN_VELOCITIES: tuple[str, ...] = ("wheel", "command", "none")


class CvState(NamedTuple):
    """The filter's state and covariance, elementwise: each array (..., 3) for (x, y, yaw).

    Attributes:
      position: p [m, m, rad].
      velocity: v [m/s, m/s, rad/s].
      p00, p01, p11: the covariance [[p00, p01], [p01, p11]] of (p, v).
    """

    position: np.ndarray
    velocity: np.ndarray
    p00: np.ndarray
    p01: np.ndarray
    p11: np.ndarray


def cv_predict(state: CvState, dt: float, q: np.ndarray | float) -> CvState:
    """The prediction over ``dt``: x⁻ = F x, P⁻ = F P Fᵀ + Q (the module doc's model).

    Args:
      state: the state at t.
      dt: the prediction interval [s], >= 0.
      q: σa², the white acceleration's variance, broadcastable to the state's arrays.

    Returns:
      The state at t + dt (new arrays).
    """
    p, v, p00, p01, p11 = state
    return CvState(
        position=p + dt * v,
        velocity=v,
        p00=p00 + dt * (2.0 * p01 + dt * p11) + q * dt**4 / 4.0,
        p01=p01 + dt * p11 + q * dt**3 / 2.0,
        p11=p11 + q * dt**2,
    )


def cv_update(
    state: CvState,
    innovation: np.ndarray,
    h: tuple[np.ndarray | float, np.ndarray | float],
    variance: np.ndarray | float,
    weight: np.ndarray | None = None,
) -> CvState:
    """The update with one scalar measurement per element, z = h0·p + h1·v + noise.

    Args:
      state: the predicted state.
      innovation: z − (h0·p + h1·v), the heading's already wrapped, (..., 3).
      h: (h0, h1), the measurement row H, each broadcastable to the state's arrays.
      variance: R, the measurement noise's variance, broadcastable.
      weight: 1 (or True) where a measurement came, 0 where not (the state is then
        left exactly as it is); None: everywhere.

    Returns:
      The updated state (new arrays).
    """
    p, v, p00, p01, p11 = state
    h0, h1 = h
    ph0 = h0 * p00 + h1 * p01  # P Hᵀ, first row
    ph1 = h0 * p01 + h1 * p11  # P Hᵀ, second row
    innovation_variance = h0 * ph0 + h1 * ph1 + variance  # S
    k0 = ph0 / innovation_variance
    k1 = ph1 / innovation_variance
    if weight is not None:
        k0 = k0 * weight
        k1 = k1 * weight
    # P − K S Kᵀ = P − K (P Hᵀ)ᵀ, symmetric by construction.
    return CvState(
        position=p + k0 * innovation,
        velocity=v + k1 * innovation,
        p00=p00 - k0 * ph0,
        p01=p01 - k0 * ph1,
        p11=p11 - k1 * ph1,
    )


def wheel_velocity_variance(sensing: SensingCfg, timing: TimingCfg) -> np.ndarray:
    """R of a wheel-velocity sample per axis: (quantum / period)²/12 + noise², (3,)."""
    period_s = sensing.wheel_period_s(timing)
    quantum = per_axis(sensing.wheel_encoder_quantum_m, sensing.wheel_encoder_yaw_quantum_rad)
    noise = per_axis(sensing.wheel_velocity_noise_m_per_s, sensing.wheel_yaw_rate_noise_rad_per_s)
    return (quantum / period_s) ** 2 / 12.0 + noise**2


@dataclasses.dataclass(frozen=True, kw_only=True)
class KalmanParams:
    """Attributes:
    velocity: the velocity measurement: ``"wheel"`` (the default: each wheel-encoder
      sample), ``"command"`` (the commanded velocity every tick, a pseudo-measurement
      that leads the real velocity by the servos' lag) or ``"none"``.
    acceleration_std_m_per_s2: σa of x and y, the white acceleration of the model
      [m/s²] (the same default and reasoning as ``alpha_beta``'s).
    yaw_acceleration_std_rad_per_s2: σa of the heading [rad/s²].
    command_velocity_std_m_per_s: σcmd of x and y with ``velocity = "command"`` [m/s].
    command_yaw_rate_std_rad_per_s: σcmd of the heading rate [rad/s].
    """

    velocity: Annotated[KalmanVelocity, Choice(KALMAN_VELOCITIES)] = "wheel"
    acceleration_std_m_per_s2: float = DEFAULT_ACCELERATION_STD_M_PER_S2
    yaw_acceleration_std_rad_per_s2: float = DEFAULT_YAW_ACCELERATION_STD_RAD_PER_S2
    command_velocity_std_m_per_s: Annotated[float, Range(1e-6, 10.0)] = 0.05
    command_yaw_rate_std_rad_per_s: Annotated[float, Range(1e-6, 10.0)] = 0.05

    def __post_init__(self) -> None:
        check_fields(self, "estimator.kalman.")
        validate_acceleration_std(
            "kalman", self.acceleration_std_m_per_s2, self.yaw_acceleration_std_rad_per_s2
        )


class ConstantVelocityKalman(EstimatorBase):
    """A constant-velocity Kalman filter per axis (Bar-Shalom et al. 2001, ch. 6)
    fusing the odometry with the wheel or commanded velocity.

    Attributes:
      state: the filter's state and covariance, each (n, 3).
    """

    Params = KalmanParams

    def __init__(self, context: EstimatorContext):
        params = parse_params(KalmanParams, context)
        self._velocity_source = params.velocity
        self._q = (
            per_axis(params.acceleration_std_m_per_s2, params.yaw_acceleration_std_rad_per_s2) ** 2
        )  # σa², (3,)
        self._odometry_variance = odometry_noise_std(context.sensing) ** 2  # (3,)
        if params.velocity == "wheel":
            self._velocity_variance = wheel_velocity_variance(context.sensing, context.timing)
        else:  # "command" (unused with "none")
            self._velocity_variance = (
                per_axis(params.command_velocity_std_m_per_s, params.command_yaw_rate_std_rad_per_s)
                ** 2
            )
        speed = np.asarray(context.max_speed_m_per_s, dtype=float)
        yaw_rate = np.asarray(context.max_yaw_rate_rad_per_s, dtype=float)
        self._initial_p11 = np.stack([speed, speed, yaw_rate], axis=1) ** 2  # (n, 3)
        n = context.nsim
        zeros = np.zeros((n, 3))
        self.state = CvState(zeros, zeros, zeros, zeros, zeros)
        self._sample_time_s = np.zeros(n)  # odometry_time_s of the last fused sample
        self._time_s = 0.0

    def reset(self, inputs: EstimatorInput) -> None:
        n = len(inputs.odometry)
        self.state = CvState(
            position=np.array(inputs.odometry, dtype=float),
            velocity=np.zeros((n, 3)),
            p00=np.tile(self._odometry_variance, (n, 1)),
            p01=np.zeros((n, 3)),
            p11=self._initial_p11.copy(),
        )
        self._sample_time_s[:] = inputs.odometry_time_s
        self._time_s = inputs.time_s

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        state = self.state
        elapsed_s = inputs.time_s - self._time_s
        self._time_s = inputs.time_s
        if elapsed_s > 0.0:
            state = cv_predict(state, elapsed_s, self._q)
        # A sample is fused once: not again at the update right after reset.
        new = inputs.odometry_new & (inputs.odometry_time_s > self._sample_time_s)
        if new.any():
            age_s = (inputs.time_s - inputs.odometry_time_s)[:, None]  # (n, 1)
            innovation = inputs.odometry - (state.position - age_s * state.velocity)
            wrap_angle(innovation[:, 2], out=innovation[:, 2])
            state = cv_update(
                state, innovation, (1.0, -age_s), self._odometry_variance, new[:, None]
            )
            np.copyto(self._sample_time_s, inputs.odometry_time_s, where=new)
        if self._velocity_source == "wheel":
            fresh = inputs.wheel_velocity_new
            if fresh.any():
                state = cv_update(
                    state,
                    inputs.wheel_velocity - state.velocity,
                    (0.0, 1.0),
                    self._velocity_variance,
                    fresh[:, None],
                )
        elif self._velocity_source == "command":
            state = cv_update(
                state, inputs.command - state.velocity, (0.0, 1.0), self._velocity_variance
            )
        wrap_angle(state.position[:, 2], out=state.position[:, 2])
        self.state = state
        return state.position
