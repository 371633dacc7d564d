"""Names, colours and the timeline shared by every part of a recording."""

from __future__ import annotations

import re
import zlib

import numpy as np
import rerun as rr

TIMELINE = "sim_time"

# One colour per role, the same in every plot and in the 3D view.
TRUE = (70, 70, 70)
# The built-in estimators' colours, pairwise distinct (and apart from TRUE and BOUND).
ESTIMATOR_COLORS = {
    "raw": (230, 85, 50),  # orange-red
    "smoother": (40, 120, 220),  # blue
    "interpolate": (40, 160, 90),  # green
    "predict": (150, 80, 200),  # purple
    "smoother_predict": (0, 175, 185),  # teal
    "alpha_beta": (200, 160, 40),  # ochre
    "kalman": (215, 60, 150),  # magenta
    "oracle": (150, 95, 40),  # brown
    "fusion": (25, 25, 25),  # near black
}
# Colours for estimators without one of their own, picked by a checksum of the name;
# apart from each other and from the colours above.
_PALETTE = (
    (120, 180, 20),  # lime
    (70, 50, 170),  # indigo
    (245, 140, 190),  # pink
    (0, 100, 110),  # dark teal
    (150, 20, 60),  # crimson
    (100, 100, 0),  # dark olive
    (110, 190, 250),  # sky
    (200, 150, 240),  # lavender
    (20, 40, 110),  # navy
    (20, 90, 30),  # forest
)
# Repeats of a label (``smoother_2``, ``smoother_3``, …): its base colour mixed toward
# white (+) or black (−) by this fraction, in turn.
_VARIANTS = (0.4, -0.4, 0.65, -0.65)
_REPEAT = re.compile(r"(?P<base>.+)_(?P<index>[0-9]+)")
CONTACT = (240, 140, 30)
SATURATED = (220, 30, 30)
BOUND = (120, 120, 120)


def color(label: str) -> tuple[int, int, int]:
    """Colour of a trial's series, the same in every process.

    Args:
      label: an estimator's name, or a trial label made unique by a suffix
        (``smoother_2``: the second ``smoother`` trial, see ``trial_labels``).

    Returns:
      RGB, 0–255: the built-in estimator's own colour; for another name one of a
      palette chosen by the CRC-32 of the name (stable across runs, unlike ``hash``,
      though two such names may share a colour); for a repeat ``name_<i>`` (i ≥ 2),
      a lighter or darker variant of ``name``'s colour, in turn. A name that is not
      a built-in but ends in ``_<digits>`` reads as such a repeat.
    """
    if label in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[label]
    repeat = _REPEAT.fullmatch(label)
    if repeat and int(repeat["index"]) >= 2:
        base = _base_color(repeat["base"])
        mix = _VARIANTS[(int(repeat["index"]) - 2) % len(_VARIANTS)]
        target = 255 if mix > 0 else 0
        r, g, b = (round(c + abs(mix) * (target - c)) for c in base)
        return r, g, b
    return _base_color(label)


def rgb(label: str) -> tuple[float, float, float]:
    """:func:`color` as matplotlib's fractions of 1."""
    r, g, b = color(label)
    return r / 255, g / 255, b / 255


def _base_color(name: str) -> tuple[int, int, int]:
    if name in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[name]
    return _PALETTE[zlib.crc32(name.encode("utf-8")) % len(_PALETTE)]


APPLICATION_ID = "mhi_mujoco"


def time_column(time_s: np.ndarray, timeline: str = TIMELINE) -> rr.TimeColumn:
    """A ``sim_time`` column, rounded to whole nanoseconds so that instants computed as
    tick × TH in floating point (0.001 × 1033 = 1.0329999…) line up across entities."""
    nanoseconds = np.round(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(timeline, duration=nanoseconds.astype("timedelta64[ns]"))
