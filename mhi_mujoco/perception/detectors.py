"""The detector contract: what a subject feels of a trial, one number per trial.

A detector (an annoyance or vibration measure) is a function called with a
:class:`DetectorInput` for the trials of one batch; it returns its measure per trial
(n,), 0 for a trial with nothing to feel. An experiment's subjects report a trial when
its measure exceeds their level (``annoyance.measure`` names the detector; its
parameters are ``[annoyance.<name>]``). Built-ins: ``felt`` (the sensation-weighted force
ripple, the default), ``flat_band_20_500hz``, ``above_100hz`` (the ripple in those bands)
and ``force_step`` (the largest force jump between two ticks); installed packages join
through the entry-point group ``mhi_mujoco.detectors``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from mhi_mujoco.core.components import check_factory
from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.core.registry import Registry
from mhi_mujoco.loop.metrics import (
    HIGH_BAND_HZ,
    VIBRATION_BAND_HZ,
    force_jump_max,
    vibration_rms,
)


class DetectorError(MhiError):
    """A detector is unknown, badly configured, or broke its contract."""


@dataclasses.dataclass(frozen=True)
class DetectorInput:
    """The force of a batch's trials, as a detector reads it.

    Attributes:
      force_n: the rendered force's magnitude per haptic tick, (n, T) [N] (after the
        safety; contact is where it is > 0).
      force: the rendered force per tick, (n, T, 3) [N].
      period_s: TH, the haptic period [s].
      annoyance: the experiment's ``[annoyance]`` table (the weighting curve).
      params: the detector's ``Params`` (None for one without).
    """

    force_n: np.ndarray
    force: np.ndarray
    period_s: float
    annoyance: Any
    params: Any = None


Detector = Callable[[DetectorInput], np.ndarray]

DETECTORS: Registry[Detector] = Registry(
    "detector",
    "mhi_mujoco.detectors",
    check=check_factory("detector", DetectorError),
    builtins={
        "felt": "mhi_mujoco.perception.annoyance:felt_detector",
        "flat_band_20_500hz": "mhi_mujoco.perception.detectors:flat_band",
        "above_100hz": "mhi_mujoco.perception.detectors:above_100hz",
        "force_step": "mhi_mujoco.perception.detectors:force_step",
    },
    reserved=("name", "measure"),
    error=DetectorError,
)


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
            f"detector {name!r}: returned shape {measure.shape}, expected ({n},) (one "
            "measure per trial)"
        )
    healthy = measure if failed is None else measure[~failed]
    if not np.isfinite(healthy).all():
        raise DetectorError(f"detector {name!r}: returned a non-finite measure")
    return measure
