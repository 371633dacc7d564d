"""The ``unstable`` rule this project used before its stability measure, kept only so
that the tests can show each case built to fool it does fool it (tests/test_stability.py).

It flagged late chatter (the hand leaving the wall and back within 0.1 s, 0.5 s or
more after the make and until 0.5 s before the end of the episode) or a held
oscillation (the hold's last 40 % oscillating at least 80 % as much as its first 40 %
and at least 10 % of the force).
"""

import numpy as np

from mhi_mujoco.signals.contact import contact_stretches

CHATTER_GAP_S = 0.1
SETTLE_S = 0.5
HOLD_WINDOW = 0.4
DECAY_RATIO = 0.8
RIPPLE_FRACTION = 0.1
MIN_HOLD_S = 0.4


def late_chatter(
    contact: np.ndarray,
    period_s: float,
    gap_s: float = CHATTER_GAP_S,
    settle_s: float = SETTLE_S,
) -> np.ndarray:
    """Contact that keeps chattering: the first test of ``unstable``, (n,) bool.

    A break is chatter when contact is made again within ``gap_s``. An episode (a run of
    contact merged across chatter, :func:`contact_episodes`) chatters late when it
    chatters ``settle_s`` or more after its first make and has not stopped chattering
    ``settle_s`` before its end: a few bounces after a disturbance that then die out
    (a sensor fault, say) are not flagged; a limit cycle, which chatters until the
    hand lets go, is.

    Args:
      contact: ticks with the hand in the wall, (n, T) bool.
      period_s: haptic period [s].
      gap_s: the longest gap that is chatter [s].
      settle_s: how long a stable contact may bounce [s].
    """
    gap, settle = round(gap_s / period_s), round(settle_s / period_s)
    trial, start, stop = contact_stretches(contact)
    flagged = np.zeros(contact.shape[0], dtype=bool)
    first = 0  # the index of the current episode's first stretch
    for i in range(len(trial)):
        if i > 0 and (trial[i] != trial[i - 1] or start[i] - stop[i - 1] >= gap):
            first = i  # a new episode
        ends = i + 1 == len(trial) or trial[i + 1] != trial[i] or start[i + 1] - stop[i] >= gap
        if not ends or i == first:
            continue
        # The episode's stretches first..i; its chatter breaks end stretches first..i-1.
        breaks = stop[first:i]
        late = breaks[breaks - start[first] >= settle]
        if late.size and late.max() >= stop[i] - settle:
            flagged[trial[i]] = True
    return flagged


def held_oscillation(
    force_n: np.ndarray,
    holding: np.ndarray,
    period_s: float,
    window: float = HOLD_WINDOW,
    decay_ratio: float = DECAY_RATIO,
    ripple_fraction: float = RIPPLE_FRACTION,
    min_hold_s: float = MIN_HOLD_S,
) -> np.ndarray:
    """Whether a hold's force oscillation does not die out, per trial, (n,) bool.

    For every stretch of ``holding`` in contact at least ``min_hold_s`` long: the force's
    oscillation about a straight line fitted to it (its median absolute deviation: the
    RMS of a sine, deaf to spikes), over the stretch's first and last ``window`` (a
    share of its length). Flagged when the last is at least
    ``decay_ratio`` of the first and at least ``ripple_fraction`` of the mean force.

    Args:
      force_n: rendered force magnitude, (n, T) [N].
      holding: ticks where the operator holds still, (n, T) bool.
      period_s: haptic period [s].
    """
    trial, start, stop = contact_stretches(holding & (force_n > 0.0))
    flagged = np.zeros(force_n.shape[0], dtype=bool)
    for k, a, b in zip(trial, start, stop, strict=True):
        if (b - a) * period_s < min_hold_s:
            continue
        width = max(int(window * (b - a)), 3)
        first = _ripple(force_n[k, a : a + width])
        last = _ripple(force_n[k, b - width : b])
        if last >= decay_ratio * first and last >= ripple_fraction * force_n[k, a:b].mean():
            flagged[k] = True
    return flagged


def _ripple(values: np.ndarray) -> float:
    """The oscillation of ``values`` about their least-squares straight line: the median
    of its absolute deviation, which equals the RMS for a sine (the median of |sin| is
    sin(π/4) = 1/√2) and ignores isolated spikes (a sensor fault is not an oscillation)."""
    x = np.arange(len(values), dtype=float)
    fit = np.polyval(np.polyfit(x, values, 1), x)
    return float(np.median(np.abs(values - fit)))


def old_unstable(inside: np.ndarray, force_n: np.ndarray, holding: np.ndarray, period_s: float):
    """The old verdict, (n,) bool."""
    return late_chatter(inside, period_s) | held_oscillation(force_n, holding, period_s)


# --- the threshold rule that followed it (issue 29 replaced it by a verdict with its
# uncertainty): mhi_mujoco.loop.metrics.unstable_from as it was, with its constants ---

GROWTH_RATE_MIN_PER_S = -0.1
BOUNCE_GROWTH_MIN_PER_S = -0.5
CYCLE_FRACTION = 0.1
AIRTIME_SHARE_MIN = 0.02


def threshold_unstable(growth_rate_per_s, cycle_amplitude_n, airtime_share, mean_force_n):
    """The threshold verdict, broadcast over its arguments, (…) bool.

    Unstable: a cycle (growth rate ≥ GROWTH_RATE_MIN_PER_S and an end amplitude of at
    least CYCLE_FRACTION of the mean force) or a bounce (the hand off the wall for
    AIRTIME_SHARE_MIN or more of the settled part, its growth rate ≥
    BOUNCE_GROWTH_MIN_PER_S). NaN (nothing assessed) gives False.
    """
    growth = np.nan_to_num(np.asarray(growth_rate_per_s, dtype=float), nan=-np.inf)
    large = np.asarray(cycle_amplitude_n) >= CYCLE_FRACTION * np.asarray(mean_force_n)
    bouncing = np.nan_to_num(np.asarray(airtime_share, dtype=float)) >= AIRTIME_SHARE_MIN
    cycle = (growth >= GROWTH_RATE_MIN_PER_S) & large
    return cycle | ((growth >= BOUNCE_GROWTH_MIN_PER_S) & bouncing)
