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

import dataclasses
import math
from typing import Any

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import FieldCheck, field_checks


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


@dataclasses.dataclass(frozen=True)
class SmootherGain(FieldCheck):
    """Marks a ``Params`` field as the smoother gain K of equation 3, and checks it: 0
    means "from equation 3", anything else must lie in (0, 1].

        gain: Annotated[float, SmootherGain()] = 0.0

    What follows the mark, not the field's name: the older ``estimator.gain`` key, the
    sweep's "smoother gain K" axis and its equation-3 line. A plug-in's own parameter
    called ``gain`` (a filter's, a controller's) is left alone.
    """

    def __call__(self, field: str, value: Any) -> None:
        if value != 0.0:
            validate_gain(value, field)


def smoother_gain_field(params_type: type | None) -> str | None:
    """The field of ``params_type`` marked :class:`SmootherGain`, if any."""
    if params_type is None or not dataclasses.is_dataclass(params_type):
        return None
    for name, checks in field_checks(params_type):
        if any(isinstance(check, SmootherGain) for check in checks):
            return name
    return None
