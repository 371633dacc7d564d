"""The detector contract: what a subject feels of a trial, one number per trial.

A detector (an annoyance or vibration measure) is a function called with a
:class:`DetectorInput` for the trials of one batch; it returns its measure per trial
(n,), 0 for a trial with nothing to feel. An experiment's subjects report a trial when
its measure exceeds their level (``annoyance.measure`` names the detector; its
parameters are ``[annoyance.<name>]``). Built-ins: ``felt`` (the sensation-weighted force
ripple, the default), ``flat_band_20_500hz``, ``above_100hz`` (the ripple in those bands)
and ``force_step`` (the largest force jump between two ticks); installed packages join
through the entry-point group ``mhi_mujoco.detectors``. The contract and the registry are
in :mod:`mhi_mujoco.perception.base` (re-exported here: plug-ins import either).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.perception.base import (
    DETECTORS,
    MEASURES,
    Detector,
    DetectorError,
    DetectorInput,
    Measure,
    MeasureError,
    MeasureInput,
)
from mhi_mujoco.signals.contact import force_jump_max
from mhi_mujoco.signals.vibration import HIGH_BAND_HZ, VIBRATION_BAND_HZ, vibration_rms

__all__ = [
    "DETECTORS", "MEASURES", "Detector", "DetectorError", "DetectorInput", "Measure",
    "MeasureError", "MeasureInput", "above_100hz", "detect", "flat_band", "force_step",
]  # fmt: skip


def flat_band(inputs: DetectorInput) -> np.ndarray:
    """``flat_band_20_500hz``: the ripple's RMS in 20–500 Hz during steady contact [N]."""
    return np.nan_to_num(vibration_rms(inputs.force_n, inputs.period_s, VIBRATION_BAND_HZ))


def above_100hz(inputs: DetectorInput) -> np.ndarray:
    """``above_100hz``: the ripple's RMS above 100 Hz during steady contact [N]."""
    return np.nan_to_num(vibration_rms(inputs.force_n, inputs.period_s, HIGH_BAND_HZ))


def force_step(inputs: DetectorInput) -> np.ndarray:
    """``force_step``: the largest force jump between two ticks [N]."""
    return force_jump_max(inputs.force)


def detect(name: str, inputs: DetectorInput, failed: np.ndarray | None = None) -> np.ndarray:
    """Detector ``name``'s measure per trial, checked: an (n,) array, finite but for the
    ``failed`` trials (a mask; their force ends in NaN).

    Raises:
      DetectorError: the detector returned another shape or a non-finite value.
    """
    n = len(inputs.force_n)
    measure = np.asarray(DETECTORS.make(name, inputs), dtype=float)
    if measure.shape != (n,):
        raise DetectorError(
            f"measure {name!r}: returned shape {measure.shape}, expected ({n},) (one "
            "value per trial)"
        )
    healthy = measure if failed is None else measure[~failed]
    if not np.isfinite(healthy).all():
        raise DetectorError(f"measure {name!r}: returned a non-finite value")
    return measure
