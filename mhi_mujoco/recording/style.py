"""Names, colours and the timeline shared by every part of a recording."""

from __future__ import annotations

import numpy as np
import rerun as rr

TIMELINE = "sim_time"

# One colour per role, the same in every plot and in the 3D view.
TRUE = (70, 70, 70)
ESTIMATOR_COLORS = {"raw": (230, 85, 50), "smoother": (40, 120, 220)}
_SPARE = [(40, 160, 90), (150, 80, 200), (200, 160, 40)]
CONTACT = (240, 140, 30)
SATURATED = (220, 30, 30)
BOUND = (120, 120, 120)


def color(label: str) -> tuple[int, int, int]:
    """Colour of a trial's series: its estimator's, or a spare one for repeats."""
    base = label.split("_")[0]
    if label in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[label]
    if base in ESTIMATOR_COLORS:
        return _SPARE[hash(label) % len(_SPARE)]
    return _SPARE[0]


APPLICATION_ID = "mhi_mujoco"


def time_column(time_s: np.ndarray, timeline: str = TIMELINE) -> rr.TimeColumn:
    """A ``sim_time`` column, rounded to whole nanoseconds so that instants computed as
    tick × TH in floating point (0.001 × 1033 = 1.0329999…) line up across entities."""
    nanoseconds = np.round(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(timeline, duration=nanoseconds.astype("timedelta64[ns]"))
