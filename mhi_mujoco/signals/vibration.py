"""The ripple of the rendered force in a frequency band.

Vibration band. The rendered force is sampled at 1/TH (1 kHz in the paper), so it
holds nothing above 1/(2 TH) = 500 Hz. Its ripple is measured in 20–500 Hz: below
20 Hz lie the operator's own deliberate force changes (voluntary hand motion stays
under about 10 Hz), while from about 20 Hz up the skin's vibration channels take
over, the Pacinian one being most sensitive near 250 Hz with thresholds well under a
micrometre there (Verrillo, J. Acoust. Soc. Am. 35, 1963; Bolanowski et al., J.
Acoust. Soc. Am. 84, 1988). Odometry steps every TM = 10 ms put their 100 Hz
fundamental and harmonics right in that band, which is why users call them buzzing.

Not all of the ripple is at 100 Hz and above: a platform crossing one δM every
δM/v seconds, sampled every TM, steps at irregular instants whose pattern beats
between the two rates (at 0.13 m/s, 130 Hz against 100 Hz: about 30 Hz). That slow
sawtooth is a property of the odometry, and a first-order smoother with K ≈ 0.45
(a low-pass near 95 Hz at TH = 1 ms) leaves it mostly in place while it removes the
step edges. ``vibration_above_100hz_rms_n`` reports the 100–500 Hz part separately.

Filtering each contact on its own (:func:`contact_ripple`). The band is applied to
every contact stretch (a run of ticks with a force) separately, point-reflected at
both of its ends, 2·x(end) − x mirrored. A filter over the whole trace, with a
circular FFT, would count the make of contact (the step from 0 to the contact force)
and the jump between the trace's two ends, which the circular transform joins, as
ripple: a ripple-free force (0, a 0.3 s linear ramp to 4 N, then constant for 2.2 s)
scored 21.8 mN in 20–500 Hz and 4.4 mN above 100 Hz that way, against the 2 mN and
0.2 mN its ramp's top corner genuinely holds. The point reflection continues the
force with its own value and slope at a make or break, so the edge puts nothing into
the band; only the curvature changes sign there, which the steady-contact window
(CONTACT_EDGE_S) leaves out. The steady ripple of ``vibration_*`` is what remains in
contact, at least CONTACT_EDGE_S from any make or break; ``vibration_contact_rms_n``
keeps whole contact episodes instead, chatter included.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from mhi_mujoco.signals.contact import (
    CHATTER_GAP_S,
    CONTACT_EDGE_S,
    contact_episodes,
    contact_stretches,
    steady_contact,
)

VIBRATION_BAND_HZ = (20.0, 500.0)


# The upper part of that band, above the odometry rate of 100 Hz, where the Pacinian
# channel's sensitivity peaks: the content a first-order smoother can remove.
HIGH_BAND_HZ = (100.0, 500.0)


# A frequency weighting: gain per frequency [Hz] -> [1], 0 at 0 Hz.
Weight = Callable[[np.ndarray], np.ndarray]


def band_weight(band_hz: tuple[float, float]) -> Weight:
    """The flat band: gain 1 in [low, high] Hz, 0 elsewhere.

    Raises:
      ValueError: the band does not lie above 0 Hz.
    """
    low, high = band_hz
    if not 0.0 < low < high:
        raise ValueError(f"band = {band_hz!r} Hz: must be (low, high) with 0 < low < high")

    def weight(freq_hz: np.ndarray) -> np.ndarray:
        return ((freq_hz >= low) & (freq_hz <= high)).astype(float)

    return weight


def contact_ripple(
    force_n: np.ndarray,
    period_s: float,
    weights: Sequence[Weight],
    stretches: np.ndarray | None = None,
    workers: int = 1,
) -> list[np.ndarray]:
    """The force weighted by frequency within each contact stretch on its own.

    Each stretch x (a run of ticks of ``stretches``) is point-reflected at both of its
    ends, x(a − k) = 2·x(a) − x(a + k) and likewise at its end, again and again: the
    force continued with its own value and slope, so that no edge is a step. That
    extension is the chord through x's two end values (a straight line: nothing above
    0 Hz, so no band passes it) plus the odd, 2(L − 1)-periodic extension of
    r = x − chord (r is 0 at both ends). So one period, r followed by −r mirrored,
    weighted by FFT gives the filter of the whole extension exactly: there is no
    wrap-around for a padding to outlast, and a stretch feels nothing of its
    neighbours. Stretches of one or two ticks are all chord: their ripple is 0.

    Args:
      force_n: force magnitude |F|, (n, T) [N].
      period_s: haptic period [s].
      weights: the frequency weightings, each 0 below its band (at 0 Hz at least).
      stretches: the ticks to filter, (n, T) bool; None: contact, ``force_n > 0``.
      workers: threads sharing the transforms (each stretch's is its own: the result
        does not depend on it).

    Returns:
      One (n, T) array per weighting [N], 0 outside the stretches.

    Raises:
      ValueError: a weighting passes 0 Hz (it would need the chord, which is dropped).
    """
    for weight in weights:
        if weight(np.zeros(1))[0] != 0.0:
            raise ValueError("a ripple weighting must be 0 at 0 Hz")
    stretches = force_n > 0.0 if stretches is None else stretches
    out = [np.zeros(force_n.shape) for _ in weights]
    trial, start, stop = contact_stretches(stretches)
    length = stop - start

    def where(ticks: int) -> tuple[np.ndarray, np.ndarray]:
        """The stretches of ``ticks`` ticks: their rows (m, 1) and ticks (m, L)."""
        same = np.nonzero(length == ticks)[0]
        return trial[same, None], start[same, None] + np.arange(ticks)

    def filtered(ticks: int) -> list[np.ndarray]:
        # Stretches of one length go through one batched transform.
        x = force_n[where(ticks)]
        chord = x[:, :1] + (x[:, -1:] - x[:, :1]) * (np.arange(ticks) / (ticks - 1))
        r = x - chord
        period = np.concatenate([r, -r[:, -2:0:-1]], axis=1)  # (m, 2L − 2)
        spectrum = np.fft.rfft(period, axis=1)
        freq = np.fft.rfftfreq(period.shape[1], d=period_s)
        return [
            np.fft.irfft(spectrum * weight(freq), n=period.shape[1], axis=1)[:, :ticks]
            for weight in weights
        ]

    def write(ticks: int, kept: list[np.ndarray]) -> None:
        rows, cols = where(ticks)
        for target, ripple in zip(out, kept, strict=True):
            target[rows, cols] = ripple

    lengths = [int(ticks) for ticks in np.unique(length[length >= 3])]
    if workers <= 1 or len(lengths) <= 1:
        for ticks in lengths:
            write(ticks, filtered(ticks))
        return out
    # numpy's transforms release the GIL. A window of ``workers`` lengths at a time, each
    # written as it comes back: no more than that many lengths' ripples are held at once.
    with ThreadPoolExecutor(min(workers, len(lengths))) as pool:
        for first in range(0, len(lengths), workers):
            window = lengths[first : first + workers]
            for ticks, kept in zip(window, pool.map(filtered, window), strict=True):
                write(ticks, kept)
    return out


def steady_ripple_rms(
    force_n: np.ndarray,
    period_s: float,
    weights: Sequence[Weight],
    edge_s: float = CONTACT_EDGE_S,
) -> list[np.ndarray]:
    """RMS over steady contact of each weighting's :func:`contact_ripple`, (n,) each [N].

    Steady contact: contact ticks at least ``edge_s`` from any make or break. NaN for a
    trial without steady contact.
    """
    ripples = contact_ripple(force_n, period_s, weights)
    return _steady_rms(ripples, force_n > 0.0, round(edge_s / period_s))


def _steady_rms(ripples: Sequence[np.ndarray], contact: np.ndarray, edge_ticks: int) -> list:
    """Each ripple's RMS over the contact ticks at least ``edge_ticks`` from a make or
    break, (n,) each; NaN for a trial without steady contact."""
    mask = steady_contact(contact, edge_ticks)
    count = mask.sum(axis=1)
    return [
        np.where(count > 0, np.sqrt((ripple**2 * mask).sum(axis=1) / np.maximum(count, 1)), np.nan)
        for ripple in ripples
    ]


def vibration_rms(
    force_n: np.ndarray,
    period_s: float,
    band_hz: tuple[float, float] = VIBRATION_BAND_HZ,
    edge_s: float = CONTACT_EDGE_S,
) -> np.ndarray:
    """RMS of the band-limited force magnitude during steady contact, (n,) [N].

    Args:
      force_n: rendered force magnitude |F|, (n, T) [N]; contact is where it is > 0.
      period_s: haptic period [s].
      band_hz: vibration band [Hz].
      edge_s: time dropped around every make and break of contact [s].

    Returns:
      Ripple RMS per trial; NaN for a trial without steady contact (nothing to feel).
    """
    return vibration_rms_bands(force_n, period_s, (band_hz,), edge_s)[0]


def vibration_rms_bands(
    force_n: np.ndarray,
    period_s: float,
    bands_hz: tuple[tuple[float, float], ...],
    edge_s: float = CONTACT_EDGE_S,
) -> list[np.ndarray]:
    """:func:`vibration_rms` for several bands from one spectrum per stretch, one (n,)
    array each."""
    return steady_ripple_rms(force_n, period_s, [band_weight(b) for b in bands_hz], edge_s)


def vibration_contact_rms(
    force_n: np.ndarray,
    period_s: float,
    band_hz: tuple[float, float] = VIBRATION_BAND_HZ,
    gap_s: float = CHATTER_GAP_S,
) -> np.ndarray:
    """RMS of the band-limited force over whole contact episodes, chatter included, (n,) [N].

    Each episode (:func:`contact_episodes`, gaps under ``gap_s`` merged) is filtered
    as one stretch, its gaps' zero force included, and every tick of it counts: no
    edge is dropped, since the point reflection leaves a make or break out of the band.

    Args:
      force_n: rendered force magnitude |F|, (n, T) [N]; contact is where it is > 0.
      period_s: haptic period [s].
      band_hz: vibration band [Hz].
      gap_s: the shortest gap in contact that ends an episode [s].

    Returns:
      Ripple RMS per trial; NaN for a trial without contact.
    """
    episodes = contact_episodes(force_n > 0.0, round(gap_s / period_s))
    (ripple,) = contact_ripple(force_n, period_s, [band_weight(band_hz)], episodes)
    return _episode_rms(ripple, episodes)


def _episode_rms(ripple: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    """The ripple's RMS over every tick of the episodes, (n,); NaN for a trial without
    contact (``ripple`` is 0 outside the episodes)."""
    count = episodes.sum(axis=1)
    power = (ripple**2).sum(axis=1)
    return np.where(count > 0, np.sqrt(power / np.maximum(count, 1)), np.nan)


def vibration_measures(
    force_n: np.ndarray,
    period_s: float,
    edge_s: float = CONTACT_EDGE_S,
    gap_s: float = CHATTER_GAP_S,
    workers: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three vibration metrics at once, (n,) each [N]: :func:`vibration_rms` in
    20–500 Hz and above 100 Hz, and :func:`vibration_contact_rms` in 20–500 Hz.

    Each is what its own function gives, to the bit (a stretch's transform does not
    depend on the others'). A trial that does not chatter has its episodes equal to its
    contact stretches, so its contact RMS is the 20–500 Hz ripple the steady RMS already
    filtered, over every contact tick; only the chattering trials' episodes are filtered
    again. ``workers`` threads share the transforms (:func:`contact_ripple`).
    """
    contact = force_n > 0.0
    episodes = contact_episodes(contact, round(gap_s / period_s))
    bands = (VIBRATION_BAND_HZ, HIGH_BAND_HZ)
    weights = [band_weight(b) for b in bands]
    ripples = contact_ripple(force_n, period_s, weights, contact, workers)
    vibration, high = _steady_rms(ripples, contact, round(edge_s / period_s))
    ripple = ripples[0]
    chatter = (episodes != contact).any(axis=1)
    if chatter.any():
        (ripple[chatter],) = contact_ripple(
            force_n[chatter], period_s, weights[:1], episodes[chatter], workers
        )
    return vibration, high, _episode_rms(ripple, episodes)
