"""Names, colours and the timeline shared by every part of a recording."""

from __future__ import annotations

import re
import zlib
from collections.abc import Sequence

import numpy as np
import rerun as rr

TIMELINE = "sim_time"

# One colour per role, the same in every plot and in the 3D view.
TRUE = (70, 70, 70)
# The built-in estimators' colours: pairwise distinct (and apart from TRUE and BOUND),
# each of a mid relative luminance, so that it reads on the Rerun viewer's dark
# background ((13, 13, 13) in 0.41; WCAG contrast ≥ 3.5:1), on the light floors of its
# 3D view and on the white of the matplotlib figures (≥ 2.4:1) alike.
ESTIMATOR_COLORS = {
    "raw": (230, 85, 50),  # orange-red
    "smoother": (40, 120, 220),  # blue
    "interpolate": (40, 160, 90),  # green
    "predict": (150, 80, 200),  # purple
    "smoother_predict": (0, 175, 185),  # teal
    "alpha_beta": (200, 160, 40),  # ochre
    "kalman": (215, 60, 150),  # magenta
    "oracle": (150, 95, 40),  # brown
    "fusion": (235, 20, 235),  # fuchsia
}
# Colours for estimators without one of their own (plug-ins), picked by a checksum of
# the name; apart from each other and from the colours above, and as readable.
_PALETTE = (
    (0, 125, 0),  # forest
    (255, 0, 0),  # red
    (90, 165, 5),  # lime
    (155, 0, 255),  # violet
    (210, 0, 80),  # crimson
    (225, 85, 250),  # orchid
    (120, 140, 255),  # periwinkle
    (200, 130, 115),  # rosy brown
    (255, 0, 175),  # hot pink
    (80, 160, 170),  # steel teal
)
# Repeats of a label (``smoother_2``, ``smoother_3``, …): its base colour mixed toward
# white by this fraction, in turn (lighter only: darker would sink into the background;
# the second and third repeats, the usual ones, far apart).
_VARIANTS = (0.35, 0.7, 0.5, 0.85)
_REPEAT = re.compile(r"(?P<base>.+)_(?P<index>[0-9]+)")
CONTACT = (240, 140, 30)
SATURATED = (220, 30, 30)
BOUND = (120, 120, 120)

RGB = tuple[int, int, int]


def color(label: str) -> RGB:
    """Colour of a trial's series, the same in every process.

    Args:
      label: an estimator's name, or a trial label made unique by a suffix
        (``smoother_2``: the second ``smoother`` trial, see ``trial_labels``).

    Returns:
      RGB, 0–255: the built-in estimator's own colour; for another name one of a
      palette chosen by the CRC-32 of the name (stable across runs, unlike ``hash``;
      :func:`run_colors` keeps two such names of one run apart); for a repeat
      ``name_<i>`` (i ≥ 2), a lighter variant of ``name``'s colour, in turn. A name
      that is not a built-in but ends in ``_<digits>`` reads as such a repeat.
    """
    return run_colors([label])[label]


def run_colors(labels: Sequence[str]) -> dict[str, RGB]:
    """Colours of the trial labels of one run: as :func:`color`, but pairwise distinct
    (while the palette lasts): a plug-in's name whose palette colour another name of the
    run already took gets the next free one."""
    taken: dict[str, RGB] = {}  # base name → colour
    colors: dict[str, RGB] = {}
    for label in labels:
        base, mix = _split(label)
        if base not in taken:
            taken[base] = _base_color(base, set(taken.values()))
        r, g, b = (round(c + mix * (255 - c)) for c in taken[base])
        colors[label] = (r, g, b)
    return colors


def rgb(label: str) -> tuple[float, float, float]:
    """:func:`color` as matplotlib's fractions of 1."""
    r, g, b = color(label)
    return r / 255, g / 255, b / 255


def _split(label: str) -> tuple[str, float]:
    """A label's base name and how far its colour is mixed toward white."""
    if label in ESTIMATOR_COLORS:
        return label, 0.0
    repeat = _REPEAT.fullmatch(label)
    if repeat and int(repeat["index"]) >= 2:
        return repeat["base"], _VARIANTS[(int(repeat["index"]) - 2) % len(_VARIANTS)]
    return label, 0.0


def _base_color(name: str, taken: set[RGB]) -> RGB:
    if name in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[name]
    start = zlib.crc32(name.encode("utf-8"))
    for offset in range(len(_PALETTE)):
        candidate = _PALETTE[(start + offset) % len(_PALETTE)]
        if candidate not in taken:
            return candidate
    return _PALETTE[start % len(_PALETTE)]


APPLICATION_ID = "mhi_mujoco"


def time_column(time_s: np.ndarray, timeline: str = TIMELINE) -> rr.TimeColumn:
    """A ``sim_time`` column, rounded to whole nanoseconds so that instants computed as
    tick × TH in floating point (0.001 × 1033 = 1.0329999…) line up across entities."""
    nanoseconds = np.round(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(timeline, duration=nanoseconds.astype("timedelta64[ns]"))
