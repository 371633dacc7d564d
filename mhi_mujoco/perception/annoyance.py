"""Would a subject report the rendered wall as annoying? A vibrotactile detector.

The measure. Mechanoreceptors respond to the deformation of the skin at the grip, and
below the skin's own resonance (several hundred hertz) that deformation follows the
contact force, so the force ripple is weighted with the shape of the vibrotactile
detection threshold curve: the Pacinian channel's U-shaped curve, most sensitive near
250 Hz and rising about 12 dB per octave below it and about 10 dB per octave above
(Verrillo, J. Acoust. Soc. Am. 35, 1963; Bolanowski, Gescheider, Verrillo and
Checkosky, J. Acoust. Soc. Am. 84, 1988), floored below ~25 Hz by the non-Pacinian
channel, whose threshold is flat there about 40 dB above the Pacinian minimum. The
weight W(f) is 1 at the best frequency and 10^(−ΔT(f)/20) elsewhere, ΔT the threshold
above the minimum in dB. The measure is the RMS of the W-weighted force ripple, in the
20–500 Hz band (500 Hz: the Nyquist frequency of the 1 kHz haptic loop), during steady
contact: newtons of ripple as felt at 250 Hz. The ripple is filtered as the flat-band
vibration metrics filter it, each contact on its own (``metrics.contact_ripple``), so
that the make of contact is not felt as vibration.

The decision. A subject reports a trial as annoying with a probability that rises with
the measure along the panel's psychometric function (``report_probability``), 50 % where
the measure equals the panel's annoyance level times the subject's sensitivity factor
(see ``panel``); with the ``step`` function, exactly when it exceeds it. Each report is
one seeded uniform draw u: reported when u < p. Since p rises with the measure, that is
the measure exceeding the subject's level times ``report_quantile(u)``, which is how the
level's fit sees it. The level is the one free constant of the detector, fitted on the
``raw`` condition only (``experiment.protocol.fit_level``); the ``smoother`` condition is then a
prediction.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any

import numpy as np
from scipy import special

from mhi_mujoco.core.components import ComponentTable
from mhi_mujoco.core.validation import Choice, Range, check_fields
from mhi_mujoco.perception.base import MEASURE
from mhi_mujoco.perception.detectors import DetectorInput
from mhi_mujoco.signals.contact import CONTACT_EDGE_S
from mhi_mujoco.signals.vibration import (
    VIBRATION_BAND_HZ,
    Weight,
    band_weight,
    steady_ripple_rms,
)

# Estimators of the raw condition's mean threshold that the level can be fitted to.
CALIBRATION_ESTIMATORS = ("rule", "mle")
# Which level of the fit's plateau is taken (see ``experiment.calibration.plateau_level``).
CALIBRATION_TIES = ("middle", "lowest", "highest")
# ln 4 / ln(4/3): the Weibull's x^β from 25 % to 75 %, so that β = 20·log10(this) / width.
_WEIBULL_QUARTILE_RATIO = math.log(4.0) / math.log(4.0 / 3.0)
# The standard normal's 75 % point: a cumulative normal rises from 25 % to 75 % over 2·this σ.
_NORMAL_QUARTILE = float(special.ndtri(0.75))


@dataclasses.dataclass(frozen=True, kw_only=True)
class AnnoyanceCfg(ComponentTable, kind=MEASURE):
    """The detector.

    Attributes:
      best_frequency_hz: frequency of the lowest vibrotactile threshold [Hz].
      slope_below_db_per_octave: rise of the threshold below it [dB/octave].
      slope_above_db_per_octave: rise of the threshold above it [dB/octave].
      floor_db: the non-Pacinian floor, above the minimum [dB].
      level_n: the annoyance level [N of 250 Hz-equivalent ripple]; 0 means "fit it on
        the raw condition so that the raw mean threshold is ``calibrate_to_n_per_mm``".
      calibrate_to_n_per_mm: the raw mean threshold the fit aims at (Table 2: 0.525).
      calibrate_estimator: which estimate of the raw mean threshold the fit aims with:
        ``"rule"`` (the mean of the paper's rule, edges imputed: the estimand the paper's
        0.525 N/mm is, so the default) or ``"mle"`` (the interval-censored
        maximum-likelihood mean, the one reported as ``mle``).
      calibrate_tie: which of the levels that give the raw condition the same mean
        threshold (a plateau: the raw reports cannot tell them apart) is taken:
        ``"middle"`` (their geometric middle), ``"lowest"`` or ``"highest"``.
      measure: the detector (a registered one, :mod:`mhi_mujoco.perception.detectors`):
        ``"felt"`` (the sensation-weighted ripple, the default), ``"flat_band_20_500hz"``,
        ``"above_100hz"``, ``"force_step"`` or a plug-in's.
      params: each detector's own table, ``[annoyance.<name>]``, by name.
    """

    best_frequency_hz: Annotated[float, Range(20.0, 500.0)] = 250.0
    slope_below_db_per_octave: Annotated[float, Range(0.0, 40.0)] = 12.0
    slope_above_db_per_octave: Annotated[float, Range(0.0, 40.0)] = 10.0
    floor_db: Annotated[float, Range(0.0, 100.0)] = 40.0
    level_n: Annotated[float, Range(0.0, 1e3)] = 0.0
    calibrate_to_n_per_mm: Annotated[float, Range(1e-3, 100.0)] = 0.525
    calibrate_estimator: Annotated[str, Choice(CALIBRATION_ESTIMATORS)] = "rule"
    calibrate_tie: Annotated[str, Choice(CALIBRATION_TIES)] = "middle"
    measure: str = "felt"
    params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        check_fields(self, "annoyance.")
        super().__post_init__()  # the measure registered, each measure's table


def threshold_db(freq_hz: np.ndarray, cfg: AnnoyanceCfg) -> np.ndarray:
    """Vibrotactile threshold above its minimum, by frequency [dB]."""
    octaves = np.log2(np.maximum(freq_hz, 1e-9) / cfg.best_frequency_hz)
    slope = np.where(octaves < 0, -cfg.slope_below_db_per_octave, cfg.slope_above_db_per_octave)
    return np.minimum(slope * octaves, cfg.floor_db)


def sensation_weight(freq_hz: np.ndarray, cfg: AnnoyanceCfg) -> np.ndarray:
    """W(f): sensitivity relative to the best frequency (1 there), by frequency."""
    return 10.0 ** (-threshold_db(freq_hz, cfg) / 20.0)


def felt_weight(cfg: AnnoyanceCfg, band_hz: tuple[float, float] = VIBRATION_BAND_HZ) -> Weight:
    """The detector's frequency weighting: W(f) inside ``band_hz``, 0 outside."""
    band = band_weight(band_hz)

    def weight(freq_hz: np.ndarray) -> np.ndarray:
        return band(freq_hz) * sensation_weight(freq_hz, cfg)

    return weight


def felt_vibration(
    force_n: np.ndarray,
    period_s: float,
    cfg: AnnoyanceCfg,
    band_hz: tuple[float, float] = VIBRATION_BAND_HZ,
    edge_s: float = CONTACT_EDGE_S,
) -> np.ndarray:
    """RMS of the sensation-weighted force ripple during steady contact, (n,) [N].

    The ripple is :func:`metrics.contact_ripple` (each contact filtered on its own,
    point-reflected at its make and break) with the weighting of :func:`felt_weight`:
    the law of ``vibration_rms_n`` with W(f) in place of the flat band.

    Args:
      force_n: rendered force magnitude, (n, T) [N]; contact is where it is > 0.
      period_s: haptic period [s].
      cfg: the detector's threshold curve.
      band_hz: band of the ripple [Hz].
      edge_s: time left out around every make and break of contact [s].

    Returns:
      The measure per trial; 0 for a trial without steady contact (nothing to feel).
    """
    (rms,) = steady_ripple_rms(force_n, period_s, [felt_weight(cfg, band_hz)], edge_s)
    return np.where(np.isnan(rms), 0.0, rms)


def felt_detector(inputs: DetectorInput) -> np.ndarray:
    """The detector ``felt``: :func:`felt_vibration` with the experiment's weighting."""
    return felt_vibration(inputs.force_n, inputs.period_s, inputs.annoyance)


def annoyed(measure_n: np.ndarray, level_n: float, sensitivity: np.ndarray) -> np.ndarray:
    """Whether each trial is reported under the ``step`` function: its measure above the
    subject's own level."""
    return measure_n > level_n * sensitivity


def report_probability(
    measure_n: np.ndarray,
    level_n: np.ndarray | float,
    shape: str,
    width_db: float,
) -> np.ndarray:
    """The psychometric function: the probability of a report at each measure (see
    ``panel``), 0.5 where the measure equals ``level_n``.

    Args:
      measure_n: the felt measure per trial [N].
      level_n: the subject's own level per trial (the panel's level times its
        sensitivity) [N].
      shape: ``"normal"`` (cumulative normal in dB), ``"weibull"`` or ``"step"``.
      width_db: the rise from 25 % to 75 % [dB].
    """
    m = np.asarray(measure_n, dtype=float)
    x = m / np.asarray(level_n, dtype=float)
    if shape == "step":
        return (x > 1.0).astype(float)
    with np.errstate(divide="ignore"):
        decibels = 20.0 * np.log10(x)  # -inf for no measure: never reported
    if shape == "normal":
        return special.ndtr(decibels / (width_db / (2.0 * _NORMAL_QUARTILE)))
    if shape == "weibull":
        beta = 20.0 * math.log10(_WEIBULL_QUARTILE_RATIO) / width_db
        return -np.expm1(-math.log(2.0) * x**beta)
    raise ValueError(f"shape = {shape!r}: not one of normal, weibull, step")


def report_quantile(u: np.ndarray, shape: str, width_db: float) -> np.ndarray:
    """The measure, relative to the subject's level, at which the report probability is
    ``u``: a trial with draw u is reported exactly when its measure exceeds the subject's
    level times this (the inverse of ``report_probability``)."""
    u = np.asarray(u, dtype=float)
    if shape == "step":
        return np.ones_like(u)
    if shape == "normal":
        sigma_db = width_db / (2.0 * _NORMAL_QUARTILE)
        with np.errstate(divide="ignore"):
            return 10.0 ** (sigma_db * special.ndtri(u) / 20.0)
    if shape == "weibull":
        beta = 20.0 * math.log10(_WEIBULL_QUARTILE_RATIO) / width_db
        return (-np.log1p(-u) / math.log(2.0)) ** (1.0 / beta)
    raise ValueError(f"shape = {shape!r}: not one of normal, weibull, step")
