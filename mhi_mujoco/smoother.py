"""The paper's first-order smoother of the platform odometry (equations 2 and 3).

The odometry x̂M arrives every TM with a quantum δM and is held between samples, so
it is a staircase at the haptic rate. The smoother tracks it with

    yM(i + 1) = yM(i) + K (x̂M(i) − yM(i))                                  (2)

every TH, and K is chosen so that the free evolution from the largest error the
platform can produce, VM·TM, is down to the encoder quantum δH after m steps:

    (1 − K)^m VM TM = δH,   m = floor(TM / TH)  ⇒  K = 1 − (δH / (VM TM))^(1/m)   (3)
"""

from __future__ import annotations

import math

import numpy as np

from mhi_mujoco.errors import ScenarioError
from mhi_mujoco.kernels import equation_2_rows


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


def smoother_step(
    y: np.ndarray,
    odometry: np.ndarray,
    gain: np.ndarray | float,
    out: np.ndarray | None = None,
    *,
    heading_axis: int | None = None,
) -> np.ndarray:
    """One step of equation 2: ``y + K (odometry − y)``.

    Args:
      y: yM(i), (..., d).
      odometry: x̂M(i), the held odometry, same shape.
      gain: K, a scalar or broadcastable against ``y`` (per trial: (nsim, 1)).
      out: optional buffer for the result (``y`` itself for an in-place step).
      heading_axis: the component that is a heading (2 for a pose (x, y, yaw)): its
        innovation is wrapped to (−π, π] before the gain, ``y += K·wrap(ψ̂ − y)``, and the
        result too, so that a heading reported near ±π is smoothed the short way round.

    Returns:
      yM(i + 1).
    """
    if (
        type(y) is np.ndarray and type(odometry) is np.ndarray and type(gain) is np.ndarray
        and y.ndim == 2 and odometry.shape == y.shape and gain.shape == (len(y), 1)
        and out is not None and out.shape == y.shape
    ):  # fmt: skip
        # Every tick of the Smoother: straight to the loop.
        heading = -1 if heading_axis is None else heading_axis % y.shape[1]
        equation_2_rows(y, odometry, gain, heading, out)
        return out
    y = np.asarray(y, dtype=float)
    if out is None:
        out = np.empty(y.shape)
    d = y.shape[-1] if y.ndim else 1
    rows = (-1, d)
    result = out.reshape(rows)  # a view for every buffer the callers pass
    odometry = np.asarray(odometry, dtype=float)
    if odometry.shape != y.shape:
        odometry = np.broadcast_to(odometry, y.shape)
    gain = np.asarray(gain, dtype=float)
    # K as rows of 1 or d columns (a scalar, one per trial (n, 1), or per component).
    gain_rows = gain.reshape(-1, 1) if gain.ndim == 0 or gain.shape[-1] == 1 else gain
    if gain_rows.shape[0] not in (1, result.shape[0]):
        gain_rows = np.broadcast_to(gain, y.shape).reshape(rows)
    equation_2_rows(
        y.reshape(rows),
        odometry.reshape(rows),
        gain_rows.reshape(-1, gain_rows.shape[-1]),
        -1 if heading_axis is None else heading_axis % d,
        result,
    )
    if not np.may_share_memory(result, out):  # reshape had to copy
        out[...] = result.reshape(out.shape)
    return out


class Smoother:
    """Equation 2 applied to each component of the odometry pose, per trial.

    Attributes:
      gain: K per trial, (nsim, 1).
    """

    def __init__(self, gain: np.ndarray):
        self.gain = np.asarray(gain, dtype=float).reshape(-1, 1)  # (nsim, 1)
        self._y: np.ndarray | None = None

    def reset(self, pose: np.ndarray) -> None:
        """Start at ``pose`` (nsim, 3): the odometry's known initial pose (the paper's yM(0))."""
        self._y = np.array(pose, dtype=float)

    def update(self, odometry: np.ndarray) -> np.ndarray:
        """Advance one haptic tick with the held odometry (nsim, 3); return yM(i + 1)."""
        if self._y is None:
            raise RuntimeError("Smoother.update called before reset")
        # In place: this runs every haptic tick.
        return smoother_step(self._y, odometry, self.gain, out=self._y, heading_axis=2)
