"""The detector kind: its contract and its registry, without the signal processing of
the built-ins (:mod:`mhi_mujoco.perception.detectors`), so that naming the detectors
(``mhi-mujoco list``) imports no filter.

A detector (an annoyance or vibration measure) is a function called with a
:class:`DetectorInput` for the trials of one batch; it returns its measure per trial
(n,), 0 for a trial with nothing to feel. Installed packages join through the entry-point
group ``mhi_mujoco.detectors``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from mhi_mujoco.core.components import check_factory
from mhi_mujoco.core.errors import MhiError
from mhi_mujoco.core.registry import Registry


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
