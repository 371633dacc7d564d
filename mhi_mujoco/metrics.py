"""Metrics: pure functions of a :class:`Trace`, one value per trial.

Vibration band. The rendered force is sampled at 1/TH (1 kHz in the paper), so it
holds nothing above 1/(2 TH) = 500 Hz. Its ripple is measured in 20–500 Hz: below
20 Hz lie the operator's own deliberate force changes (voluntary hand motion stays
under about 10 Hz), while from about 20 Hz up the skin's vibration channels take
over, the Pacinian one being most sensitive near 250 Hz with thresholds well under a
micrometre there (Verrillo, J. Acoust. Soc. Am. 35, 1963; Bolanowski et al., J.
Acoust. Soc. Am. 84, 1988). Odometry steps every TM = 10 ms put their 100 Hz
fundamental and harmonics right in that band, which is why users call them buzzing.
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.trace import Trace

VIBRATION_BAND_HZ = (20.0, 500.0)
# Contact edges excluded from the ripple [s]: making and breaking contact are
# deliberate force changes whose broadband edges are not vibration.
CONTACT_EDGE_S = 0.05


def estimate_error(trace: Trace) -> np.ndarray:
    """|x̂E − xE| per tick, (n, T) [m]."""
    return np.linalg.norm(trace.ee_estimate - trace.ee_true, axis=2)


def estimate_error_bound(trace: Trace) -> np.ndarray:
    """The paper's bound on the estimation error, VM·TM per trial, (n,) [m]."""
    return np.array(
        [s.platform.max_speed_m_per_s * s.timing.platform_period_s for s in trace.scenarios]
    )


def quantization_error_bound(trace: Trace) -> np.ndarray:
    """The quantization terms the paper's VM·TM leaves out, per trial, (n,) [m].

    Rounding errs by at most half a quantum per axis: δM/2 on x and y of the odometry
    (δM/√2 in the plane), δH/2 on each of the three encoder axes (δH √3/2), and half
    the heading quantum times the lever from the platform origin to the end-effector.
    """
    lever = np.linalg.norm(trace.ee_true[..., :2] - trace.platform_true[..., :2], axis=2).max(1)
    return np.array(
        [
            s.sensing.odometry_quantum_m / np.sqrt(2)
            + s.sensing.encoder_quantum_m * np.sqrt(3) / 2
            + s.sensing.odometry_yaw_quantum_rad / 2 * lever[i]
            for i, s in enumerate(trace.scenarios)
        ]
    )


def force_magnitude(trace: Trace) -> np.ndarray:
    """|F| per tick, (n, T) [N]."""
    return np.linalg.norm(trace.force, axis=2)


def force_jump_max(trace: Trace) -> np.ndarray:
    """Largest |F(i + 1) − F(i)| between two haptic ticks, (n,) [N]."""
    return np.linalg.norm(np.diff(trace.force, axis=1), axis=2).max(axis=1)


def in_contact(trace: Trace) -> np.ndarray:
    """Ticks at which a force is rendered, (n, T) bool."""
    return force_magnitude(trace) > 0.0


def steady_contact(trace: Trace, edge_s: float = CONTACT_EDGE_S) -> np.ndarray:
    """Contact ticks at least ``edge_s`` away from any make or break, (n, T) bool."""
    contact = in_contact(trace)
    width = max(1, round(edge_s / trace.scenarios[0].timing.haptic_period_s))
    # A tick is kept when every tick within `width` of it is in contact: erosion by a
    # running count over a window of 2·width + 1.
    padded = np.pad(contact.astype(np.int32), ((0, 0), (width, width)))
    csum = np.concatenate([np.zeros((contact.shape[0], 1), np.int64), padded.cumsum(1)], axis=1)
    window = csum[:, 2 * width + 1 :] - csum[:, : -2 * width - 1]
    return window == 2 * width + 1


def band_limited(
    signal: np.ndarray, period_s: float, band_hz: tuple[float, float] = VIBRATION_BAND_HZ
) -> np.ndarray:
    """Zero-phase band-pass of each row of ``signal`` (n, T) by FFT masking."""
    spectrum = np.fft.rfft(signal - signal.mean(axis=1, keepdims=True), axis=1)
    freq = np.fft.rfftfreq(signal.shape[1], d=period_s)
    spectrum[:, (freq < band_hz[0]) | (freq > band_hz[1])] = 0.0
    return np.fft.irfft(spectrum, n=signal.shape[1], axis=1)


def vibration_rms(trace: Trace, band_hz: tuple[float, float] = VIBRATION_BAND_HZ) -> np.ndarray:
    """RMS of the band-limited rendered force during steady contact, (n,) [N].

    NaN for a trial without steady contact (nothing to feel).
    """
    ripple = band_limited(
        force_magnitude(trace), trace.scenarios[0].timing.haptic_period_s, band_hz
    )
    mask = steady_contact(trace)
    count = mask.sum(axis=1)
    power = np.where(mask, ripple**2, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, np.sqrt(power / np.maximum(count, 1)), np.nan)


def summarize(trace: Trace) -> list[dict[str, float | None]]:
    """The headline metrics of every trial, as JSON-ready dicts (NaN becomes None)."""
    error = estimate_error(trace)
    period = trace.scenarios[0].timing.haptic_period_s
    columns = {
        "estimate_error_max_m": error.max(axis=1),
        "estimate_error_rms_m": np.sqrt((error**2).mean(axis=1)),
        "estimate_error_bound_m": estimate_error_bound(trace),
        "estimate_error_quantization_m": quantization_error_bound(trace),
        "penetration_max_m": np.maximum(trace.depth_true.max(axis=1), 0.0),
        "rendered_penetration_max_m": np.maximum(trace.depth_estimate.max(axis=1), 0.0),
        "force_max_n": force_magnitude(trace).max(axis=1),
        "force_jump_max_n": force_jump_max(trace),
        "vibration_rms_n": vibration_rms(trace),
        "contact_time_s": in_contact(trace).sum(axis=1) * period,
    }
    return [
        {k: (None if np.isnan(v[i]) else float(v[i])) for k, v in columns.items()}
        for i in range(trace.nsim)
    ]
