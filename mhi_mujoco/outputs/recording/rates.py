"""The ticks each series of a recording keeps: its rate, chosen by what it shows.

A trace holds every series at the haptic rate (1 kHz); logged so, a 42 s tour takes
about 30 MB per estimator. A series is instead logged at one of three rates:

    haptic    every tick: the forces (|F|, its axes, the force on the true xE), the
              penetration the wall renders, the wall's energy, the safety fade, the
              odometry (held) and its age, the phase: what carries the vibration at
              the odometry rate, or steps
    contact   every tick while the hand (its estimate or the true one) is within
              ``CONTACT_MARGIN_S`` of a contact, the display rate elsewhere: the
              estimate x̂M, the error |x̂E − xE|, the penetration of x̂E and of xE
              along the wall's normal: their ripple reaches the hand through the
              force, in contact
    display   the display rate of the 3D scene: the truth (xM, xE), the script, the
              distance walked, which move no faster than the hand, and x̂E's axes
              (its depth, where it counts, is the rendered penetration)

and then every series drops the samples that draw nothing: those of a line joining
its neighbours straight (the force off contact, a constant gain, the odometry's age
between updates), those of a held step equal to the one before (odometry between
updates, the phase); but every display tick stays, so that no gap between two samples
is longer than a display frame. The first and the last tick are always kept.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from mhi_mujoco.loop.trace import Trace, display_ticks

Rate = Literal["haptic", "contact", "display"]

# How long before a contact starts and after it ends the "contact" series keep every
# tick [s]: the approach and the release are drawn at the haptic rate too.
CONTACT_MARGIN_S = 0.05
# A joined sample this close to the line between its neighbours, as a fraction of the
# series' range, draws nothing the line does not (float rounding of a ramp, 1e-16).
_COLLINEAR = 1e-9


class Ticks:
    """The tick masks of one trial for each rate, (T,) booleans.

    Args:
      trace: the trace the series come from.
      trial: the trial's index.
      display_rate_hz: rate of the "display" series [Hz].
    """

    def __init__(self, trace: Trace, trial: int, display_rate_hz: float) -> None:
        period_s = trace.scenarios[trial].timing.haptic_period_s
        nticks = len(trace.time_s)
        display = np.zeros(nticks, dtype=bool)
        display[display_ticks(nticks, period_s, display_rate_hz)] = True
        display[[0, -1]] = True
        assert trace.force is not None
        touching = np.linalg.norm(trace.force[trial], axis=-1) > 0
        if trace.force_true is not None:
            touching |= np.linalg.norm(trace.force_true[trial], axis=-1) > 0
        self.masks: dict[Rate, np.ndarray] = {
            "haptic": np.ones(nticks, dtype=bool),
            "contact": display | _near(touching, contact_margin_ticks(period_s)),
            "display": display,
        }

    @classmethod
    def of_chunk(
        cls, display: np.ndarray, touching: np.ndarray, before: np.ndarray, last: bool, margin: int
    ) -> Ticks:
        """The masks of one chunk of a run, (c,) each, recorded while the run goes.

        Args:
          display: the run's display ticks (with its first and last) within the chunk.
          touching: where the hand (estimated or true) touches in the chunk.
          before: ``touching`` over the up to ``margin`` ticks before the chunk.
          last: the chunk ends the run; otherwise its last ``margin`` ticks, whose next
            ones are not known yet, count as near a contact.
          margin: ticks of ``CONTACT_MARGIN_S``.
        """
        after = np.ones(0 if last else margin, dtype=bool)
        near = _near(np.concatenate([before, touching, after]), margin)
        ticks = cls.__new__(cls)
        ticks.masks = {
            "haptic": np.ones(len(touching), dtype=bool),
            "contact": display | near[len(before) : len(before) + len(touching)],
            "display": display,
        }
        return ticks

    def kept(self, values: np.ndarray, rate: Rate, step: bool) -> np.ndarray:
        """Indices of the ticks a series (T,) keeps at ``rate``, its runs collapsed.

        Args:
          values: the series at every tick.
          rate: which ticks it is sampled at.
          step: drawn held from one sample to the next (else joined by lines).
        """
        ticks = np.flatnonzero(self.masks[rate])
        needed = _needed(values[ticks], ticks.astype(float), step)
        # Never a gap longer than a display frame: Rerun averages the samples within a
        # pixel's time, and a sample alone at the end of a long gap, averaged with its
        # other neighbours, would draw the gap as a slope.
        return ticks[needed | self.masks["display"][ticks]]


def contact_margin_ticks(period_s: float) -> int:
    """``CONTACT_MARGIN_S`` in whole ticks (at least one)."""
    return max(1, round(CONTACT_MARGIN_S / period_s))


def _near(touching: np.ndarray, margin: int) -> np.ndarray:
    """The ticks within ``margin`` of a touching one, (T,): touching ticks counted in
    [i − margin, i + margin], from a running sum."""
    nticks = len(touching)
    count = np.concatenate([[0], np.cumsum(touching)])
    index = np.arange(nticks)
    upper = count[np.minimum(index + margin + 1, nticks)]
    return upper - count[np.maximum(index - margin, 0)] > 0


def _needed(values: np.ndarray, times: np.ndarray, step: bool) -> np.ndarray:
    """Which samples (n,) a plot needs: for a held series, the first of every run of
    equal values; for a joined one, all but those on the straight line between their
    neighbours (to ``_COLLINEAR`` of the series' range: a constant run, a ramp). The
    first and the last sample stay."""
    n = len(values)
    keep = np.ones(n, dtype=bool)
    if n <= 2:
        return keep
    if step:
        same = (values[1:] == values[:-1]) | (np.isnan(values[1:]) & np.isnan(values[:-1]))
        keep[1:-1] = ~same[:-1]  # held: a sample equal to the one before draws nothing
        return keep
    finite = values[np.isfinite(values)]
    tolerance = _COLLINEAR * (np.ptp(finite) if len(finite) else 0.0)
    before, here, after = values[:-2], values[1:-1], values[2:]
    fraction = (times[1:-1] - times[:-2]) / (times[2:] - times[:-2])
    off_line = np.abs(before + fraction * (after - before) - here)
    both_nan = np.isnan(before) & np.isnan(here) & np.isnan(after)
    keep[1:-1] = ~((off_line <= tolerance) | both_nan)
    return keep
