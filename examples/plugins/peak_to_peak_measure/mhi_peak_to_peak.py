"""A measure plug-in for mhi-mujoco: the force's swing during steady contact.

``force_peak_to_peak`` is, per trial, max |F| − min |F| over the ticks in steady contact
(at least ``edge_s`` from any make or break of contact, as the vibration metrics read
it) [N]: the largest force change a hand feels while it leans on the wall, the odometry's
steps included; 0 for a trial without steady contact. Ask for it on any run with
``mhi-mujoco run wall_slide --measure force_peak_to_peak``: ``summary.json`` and the
leaderboard gain it under that name; an experiment can use it as its detector
(``annoyance.measure = "force_peak_to_peak"``).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.plugins import MeasureInput, Range
from mhi_mujoco.signals.contact import CONTACT_EDGE_S, steady_contact


@dataclasses.dataclass(frozen=True, kw_only=True)
class Params:
    """``[annoyance.force_peak_to_peak]``.

    Attributes:
      edge_s: how far from a make or break of contact a tick must be to count [s].
    """

    edge_s: Annotated[float, Range(0.0, 1.0)] = CONTACT_EDGE_S


def force_peak_to_peak(inputs: MeasureInput) -> np.ndarray:
    """The swing per trial, (n,) [N]."""
    force = inputs.force_n
    edge = round(inputs.params.edge_s / inputs.period_s)  # its Params, parsed and checked
    steady = steady_contact(force > 0, edge)
    high = np.where(steady, force, -np.inf).max(axis=1)
    low = np.where(steady, force, np.inf).min(axis=1)
    return np.where(steady.any(axis=1), high - low, 0.0)


force_peak_to_peak.Params = Params  # type: ignore[attr-defined]  # its parameters' table
