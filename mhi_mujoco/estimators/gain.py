"""The gain K of the paper's first-order smoother of the platform odometry (equation 3).

The odometry x̂M arrives every TM with a quantum δM and is held between samples, so
it is a staircase at the haptic rate. The smoother tracks it with

    yM(i + 1) = yM(i) + K (x̂M(i) − yM(i))                                  (2)

every TH, and K is chosen so that the free evolution from the largest error the
platform can produce, VM·TM, is down to the encoder quantum δH after m steps:

    (1 − K)^m VM TM = δH,   m = floor(TM / TH)  ⇒  K = 1 − (δH / (VM TM))^(1/m)   (3)

The step of equation 2 is :mod:`mhi_mujoco.estimators.smoothing`.
"""

from __future__ import annotations

import math

from mhi_mujoco.core.errors import ScenarioError


def smoother_gain(
    haptic_period_s: float,
    platform_period_s: float,
    max_speed_m_per_s: float,
    encoder_quantum_m: float,
) -> float:
    """Gain K of equation 3.

    Args:
      haptic_period_s: TH [s].
      platform_period_s: TM [s], at least TH.
      max_speed_m_per_s: VM, the platform's maximum speed [m/s].
      encoder_quantum_m: δH, the haptic device's quantization [m], below VM·TM.

    Returns:
      K in (0, 1].

    Raises:
      ScenarioError: when equation 3 gives no valid K for these values.
    """
    named = {
        "haptic_period_s (TH)": haptic_period_s,
        "platform_period_s (TM)": platform_period_s,
        "max_speed_m_per_s (VM)": max_speed_m_per_s,
        "encoder_quantum_m (δH)": encoder_quantum_m,
    }
    for name, value in named.items():
        if not (math.isfinite(value) and value > 0):
            raise ScenarioError(f"gain: {name} = {value!r}: must be a finite number > 0")
    if platform_period_s < haptic_period_s:
        raise ScenarioError(
            f"gain: TM = {platform_period_s!r} s is shorter than TH = {haptic_period_s!r} s; "
            "equation 3 needs TM >= TH (m = floor(TM/TH) >= 1)"
        )
    largest_error_m = max_speed_m_per_s * platform_period_s
    if encoder_quantum_m >= largest_error_m:
        raise ScenarioError(
            f"gain: δH = {encoder_quantum_m!r} m is not below VM·TM = {largest_error_m!r} m; "
            "equation 3 gives K <= 0 (no smoothing is needed or possible)"
        )
    m = math.floor(platform_period_s / haptic_period_s + 1e-9)
    return 1.0 - (encoder_quantum_m / largest_error_m) ** (1.0 / m)


def validate_gain(gain: float, field: str = "estimator.gain") -> float:
    """Return ``gain`` if it lies in (0, 1], else raise naming ``field``."""
    if not (math.isfinite(gain) and 0.0 < gain <= 1.0):
        raise ScenarioError(
            f"{field} = {gain!r}: K must be in (0, 1] (0 would freeze the estimate, "
            "above 1 the smoother overshoots and above 2 it diverges)"
        )
    return gain
