"""The stability of a contact: its oscillation's growth rate with its interval, and the
verdict.

``unstable``: the contact's oscillation does not die out (True, False, or None:
undecided), derived from a continuous stability measure with its uncertainty
(:func:`stability`), read while the operator holds still (the script's holds; release
and approach excluded; without a hold, each contact episode SETTLE_S in from its make
and its break):

- ``growth_rate_per_s``: the slope of the log envelope of the hand's penetration over
  the hold's settled part (its last SETTLED_SHARE) [1/s]: < 0 the ring dies out (a
  linear contact's −(b − K·T/2)/2m), ≈ 0 a limit cycle, > 0 it grows;
- ``cycle_amplitude_n``, ``cycle_amplitude_m``: the oscillation's envelope at the end of
  the hold, of the force [N] and of the penetration [m];
- ``cycle_frequency_hz``: its spectral peak over the settled part [Hz];
- ``airtime_share``: the share of the settled part with the hand off the wall;
- ``growth_rate_low_per_s``, ``growth_rate_high_per_s``: the growth rate's
  GROWTH_CONFIDENCE (95 %) interval, from the log envelope's scatter about its line with
  the scatter's autocorrelation counted, widened by what the window reads on a steady
  sine (:func:`growth_interval`);
- ``cycle_rms_n``: the RMS of the force's oscillation over the settled part [N];
  ``cycle_rms_share`` that over the mean force, ``cycle_rms_over_jnd`` that over the
  force JND (FORCE_JND_SHARE, 7 % of the mean force);
- ``envelope_regularity``: 1 − CV/CV_RAYLEIGH of the penetration's envelope about its
  trend: 1 constant (a cycle or a clean ring), 0 the Rayleigh envelope of noise.

The verdict (:func:`verdicts_from`) names the case, ``verdict``, with a reason,
``verdict_reason``, and ``unstable`` follows from it: ``stable`` (the growth rate
significantly below zero, or no oscillation: False), ``unstable`` (significantly above
zero with an envelope that is not random: True), ``limit_cycle`` (a bouncing hand, or a
regular cycle of at least CYCLE_JND_MIN JNDs RMS whose growth is shown to be within
SUSTAINED_RESOLUTIONS resolutions of zero: True), ``forced`` (a random envelope, driven
by noise or the operator, the loop not shown to sustain it: False), ``undecided``
(None). A growth that cannot be told from zero is not read as either side: close to a
stability boundary (±3 % in K at a light grip is ±0.03 /s) a trial is undecided rather
than wrong. The cases built to fool a stability test (a release bounce, bouncing with long
airtime, a sustained cycle after a larger ring, a slow stable decay, an isolated
odometry step; cycles under a tenth of the force, slow growth, a beat, white noise, a
loss of contact, a kick; MuJoCo runs either side of the boundary and a loop driven by
odometry noise) are tests/test_stability.py's; the rules they fooled are kept in
tests/old_stability_rule.py. The measure is a finite-time one, of what a user meets over
a hold: the stability scenarios hold for at least 3 s so that its settled part comes
after a lightly damped ring (2m/b ≈ 1.1 s with a light grip).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mhi_mujoco.signals.contact import CHATTER_GAP_S, contact_episodes, contact_stretches

# The stability measure (see the module docstring). The oscillation is what passes a
# high-pass at HIGH_PASS_HZ: the contact's modes lie at 5–50 Hz (a 0.5–0.6 kg hand on
# 0.25–50 N/mm walls), the operator's deliberate force changes under 1 Hz during a hold.
HIGH_PASS_HZ = 2.0


# The envelope is the Hilbert amplitude of that oscillation averaged over bins of
# ENVELOPE_BIN_S; its growth rate is the Theil–Sen slope (robust to the few bins an
# isolated odometry step kicks) of its logarithm over the assessed stretch's
# SETTLED_SHARE (its later part: a tap's ring decays first, and a limit cycle that
# follows a larger ring must not be read as a decay).
ENVELOPE_BIN_S = 0.05


# Bins past this many over a stretch grow longer: Theil–Sen takes every pair of bins.
MAX_BINS = 240


SETTLED_SHARE = 0.5


# The verdict of the rule before this one (growth ≥ GROWTH_RATE_MIN_PER_S with an end
# amplitude of CYCLE_FRACTION of the force, or airtime ≥ AIRTIME_SHARE_MIN with growth ≥
# BOUNCE_GROWTH_MIN_PER_S): kept for the studies that read a cycle by these thresholds
# (the quantization study), no longer the verdict's (tests/old_stability_rule.py).
GROWTH_RATE_MIN_PER_S = -0.1


BOUNCE_GROWTH_MIN_PER_S = -0.5


CYCLE_FRACTION = 0.1


AIRTIME_SHARE_MIN = 0.02


# The growth rate's confidence interval: GROWTH_CONFIDENCE two-sided, from the scatter of
# the log envelope's bins about the fitted line, the slope's standard error inflated for
# the residuals' lag-1 autocorrelation ρ by √((1 + ρ)/(1 − ρ)) and Student's t taken at
# the effective n(1 − ρ)/(1 + ρ) − 2 degrees of freedom (at least 1), widened on either
# side by what the measure reads on a clean steady sine of 5–30 Hz at any phase, a bias
# no scatter shows, and the slow deterministic wiggles of a real ring (a second mode,
# the operator's force loop) that its residuals understate (growth_resolution_per_s).
# A steady sine reads max |growth| 0.0081, 0.0050, 0.0047, 0.0001 /s over settled parts
# of 1, 1.25, 1.5, 2 s (holds of 2–4 s, 9 phases); GROWTH_RESOLUTION_PER_S ·
# GROWTH_RESOLUTION_S / settled gives 0.015, 0.012, 0.010, 0.0075. The margin over the
# sine's bias is wall_press's: with 0.010 /s at 1 s, the oracle's light grip ±3 % from
# its boundary (true growth ±0.028 /s, 8 seeds each) read intervals of ±0.010 that held
# the linear growth in 13 of 16 trials, with 0.015 in all 16. Checked on wall_press with
# the oracle at ±3 % of the boundary (b = 1, 4, 10 N·s/m, 8 seeds each): the interval
# held the linear growth 0.42 /s per N/mm · ΔK in 34 of the 40 trials whose loop stays
# linear (the 8 of b = 10, +3 % saturate into a bouncing cycle), the misses at b = 4
# and 10, where that linear rate is itself uncertain by about 0.02 /s.
GROWTH_CONFIDENCE = 0.95


GROWTH_RESOLUTION_PER_S = 0.015


GROWTH_RESOLUTION_S = 1.0


# The force JND: 7 % of the force (Jones, Exp. Brain Res. 77, 1989; 5–10 %, Pang, Tan
# & Durlach, Percept. Psychophys. 49, 1991).
FORCE_JND_SHARE = 0.07


# A sustained cycle counts when its swing, peak to peak 2√2 · RMS for a sine, reaches
# one JND: the force then moves between two levels a user can tell apart. That is an
# RMS of CYCLE_JND_MIN = 1/(2√2) ≈ 0.35 JND, 2.5 % of the force (a sine of 3.5 % peak).
# The RMS, not a peak, because the envelope's peak over a window is the largest of its
# fluctuations and a noise-driven response's peaks are rare outliers of its level.
CYCLE_JND_MIN = 1.0 / (2.0 * np.sqrt(2.0))


# The envelope's regularity: 1 − CV/CV_RAYLEIGH, CV the coefficient of variation of the
# penetration's Hilbert envelope (every tick of the settled part, its edges excluded)
# about the fitted exponential trend: 1 for a constant or purely exponential envelope,
# 0 for Gaussian noise through a filter (a Rayleigh envelope, CV = √(4/π − 1) = 0.523),
# below 0 for bursts (a kick, a loss of contact). Measured on wall_press (8 seeds each):
# rings and limit cycles of the oracle's wall (2–21 N/mm, b = 1–10 N·s/m) 0.88–1.00;
# raw odometry at 2 N/mm with 0.4 mm noise −0.15 to 0.25, without the noise (a
# quantization-driven response) −0.29 to 0.44.
CV_RAYLEIGH = float(np.sqrt(4.0 / np.pi - 1.0))


REGULAR_MIN = 0.7  # regular: CV ≤ 0.16


RANDOM_MAX = 0.5  # random: CV ≥ 0.26


# A spectrum of lines: this share of the penetration's oscillation power (Hann window,
# above HIGH_PASS_HZ) within LINE_BINS bins of its peak (the window's main lobe). Two
# sines closer than the resolution (a beat) are lines there although their envelope is
# as irregular as noise's (|cos|: CV 0.48). Measured on wall_press: the oracle's rings
# and cycles 1.00, raw odometry with 0.4 mm noise 0.30–0.92, without it 0.23–0.71.
LINE_SHARE_MIN = 0.95


LINE_BINS = 2


# A regular cycle is self-sustained when its growth interval lies within
# ±SUSTAINED_RESOLUTIONS resolutions (growth_resolution_per_s) of 0: shown to neither
# grow nor decay beyond half a resolution more than the window's own bias allows. Over
# a 3 s hold that is ±0.015 /s (decaying by e would take over a minute). A ring closer
# to the boundary than that reads as a steady cycle: at a light grip (0.42 /s per N/mm)
# within 0.015/0.42 = 0.036 N/mm, 1.6 % of its 2.2 N/mm boundary; one further away whose
# interval merely holds 0 is not shown to be sustained: undecided.
SUSTAINED_RESOLUTIONS = 1.5


# A bouncing limit cycle: the hand off the wall for AIRTIME_SHARE_MIN of the settled
# part and in each of its BOUNCE_PARTS parts (a single loss of contact is an event).
BOUNCE_PARTS = 3


# The verdicts, and what each makes ``unstable``: a noise- or operator-driven response
# (``forced``) is not an unstable loop.
VERDICTS = ("stable", "limit_cycle", "unstable", "forced", "undecided")


VERDICT_UNSTABLE = {
    "stable": 0.0, "limit_cycle": 1.0, "unstable": 1.0, "forced": 0.0, "undecided": np.nan
}  # fmt: skip


# The envelope's first and last EDGE_S of a stretch are not read: the Hilbert transform
# there leans on the stretch's padding (a period of the slowest contact mode, 5 Hz).
EDGE_S = 0.2


# An oscillation of the penetration below this has no growth rate of the loop's: the
# encoders' quantum (δH = 10 µm, Table 1), under which what oscillates is the quantizer's
# own noise driving the contact, not the loop's mode. Measured on wall_press and wall_tap
# with the oracle and a firm grip, whose press or tap ring dies out within the press:
# 2–9 µm left in the settled part at 2–16 N/mm, the envelope's slope reading −0.4 to
# +0.65 /s where the loop decays at 2–7 /s, and a seed or two in eight then read
# "unstable" with a floor of 1 or 5 µm [m].
OSCILLATION_FLOOR_M = 1e-5


# The share of the settled part's envelope bins that must lie above the floor for the
# growth to be read there; below it, the growth is read over the whole stretch (how fast
# the oscillation died out).
LIVE_SHARE_MIN = 0.5


# The share of an assessed stretch at its end over which the cycle's amplitude is read.
CYCLE_END_SHARE = 0.2


# The shortest stretch assessed [s]: over less, the envelope's growth reads a steady
# cycle as decaying or growing by more than the verdict allows for (±0.022 /s
# over 1.5 s, ±0.008 over 2 s, measured on sines of 5–30 Hz at every phase; ±0.14 and
# ±0.05 before the high-pass's padding took the level, not the end value).
MIN_HOLD_S = 2.0


# Without a hold in the script, each contact episode is assessed from SETTLE_S after its
# make to SETTLE_S before its break (a touch and a release are deliberate transients).
SETTLE_S = 0.5


# The stability measures, in their order in METRIC_NAMES.
STABILITY_MEASURES = (
    "growth_rate_per_s",
    "cycle_amplitude_n",
    "cycle_amplitude_m",
    "cycle_frequency_hz",
    "airtime_share",
    "growth_rate_low_per_s",
    "growth_rate_high_per_s",
    "cycle_rms_n",
    "cycle_rms_share",
    "cycle_rms_over_jnd",
    "envelope_regularity",
)


def oscillation(values: np.ndarray, period_s: float, cutoff_hz: float = HIGH_PASS_HZ) -> np.ndarray:
    """What of ``values`` (..., L) oscillates along its last axis: a zero-phase
    4th-order Butterworth high-pass at ``cutoff_hz`` (scipy.signal.sosfiltfilt); its
    gain is 0.999 at 5 Hz and 0.12 at 1 Hz. A stretch too short to filter is returned
    less its mean."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, cutoff_hz, btype="highpass", fs=1.0 / period_s, output="sos")
    # The held level is large against what oscillates: take it off first.
    centred = values - values.mean(axis=-1, keepdims=True)
    if values.shape[-1] <= 3 * (2 * len(sos) + 1):
        return centred
    # A padding long enough for the filter's transient to settle (about 1/cutoff): the
    # stretch point-reflected about its level at each end, 2·m − x mirrored, m the
    # mean of its first or last EDGE_S. About the end value itself (2·x(end) − x), a
    # stretch that ends on a crest of its oscillation A would continue 2A off its level,
    # a step whose high-pass transient reaches half a second in: steady sines of 5–30 Hz
    # read a growth of up to 0.045 /s over a 2 s stretch that way, 0.008 /s this way.
    n = values.shape[-1]
    padlen = min(n - 1, round(2.0 / (cutoff_hz * period_s)))
    width = max(1, min(n, round(EDGE_S / period_s)))
    head = 2.0 * centred[..., :width].mean(axis=-1, keepdims=True) - centred[..., padlen:0:-1]
    tail = 2.0 * centred[..., -width:].mean(axis=-1, keepdims=True)
    tail = tail - centred[..., -2 : -padlen - 2 : -1]
    extended = np.concatenate([head, centred, tail], axis=-1)
    return sosfiltfilt(sos, extended, axis=-1, padtype=None)[..., padlen : padlen + n]


def envelope(values: np.ndarray) -> np.ndarray:
    """The amplitude of an oscillation (..., L) along its last axis: the modulus of its
    analytic signal (the Hilbert transform, scipy.signal.hilbert), the stretch
    reflected oddly at both ends. A sine's envelope is its amplitude, but within about a
    period of either end it leans on the padding (the measure does not read EDGE_S
    there)."""
    from scipy.signal import hilbert

    n = values.shape[-1]
    if n < 4:
        return np.abs(values)
    pad = n // 4
    head = -values[..., pad:0:-1]
    tail = -values[..., -2 : -pad - 2 : -1]
    analytic = hilbert(np.concatenate([head, values, tail], axis=-1), axis=-1)
    return np.abs(analytic[..., pad : pad + n])


def assessed_stretches(
    holding: np.ndarray,
    inside: np.ndarray,
    period_s: float,
    min_hold_s: float = MIN_HOLD_S,
    settle_s: float = SETTLE_S,
) -> list[list[tuple[int, int]]]:
    """The stretches whose stability each trial's verdict reads, (start, stop) ticks.

    A trial whose script holds still is assessed over each of its holds (release and
    approach excluded) that lasts at least ``min_hold_s`` and in which the hand touches
    the wall. Without such a hold, each contact episode (:func:`contact_episodes`) from
    ``settle_s`` after its make to ``settle_s`` before its end, if that leaves
    ``min_hold_s``.

    Args:
      holding: ticks of the script's holds, (n, T) bool.
      inside: ticks with the hand truly in the wall, (n, T) bool.
      period_s: haptic period [s].
    """
    shortest, settle = round(min_hold_s / period_s), round(settle_s / period_s)
    out: list[list[tuple[int, int]]] = [[] for _ in range(holding.shape[0])]
    trial, start, stop = contact_stretches(holding)
    for k, a, b in zip(trial, start, stop, strict=True):
        if b - a >= shortest and inside[k, a:b].any():
            out[k].append((int(a), int(b)))
    rest = np.array([k for k in range(holding.shape[0]) if not out[k]], dtype=int)
    if rest.size:
        episodes = contact_episodes(inside[rest], round(CHATTER_GAP_S / period_s))
        trial, start, stop = contact_stretches(episodes)
        for k, a, b in zip(rest[trial], start + settle, stop - settle, strict=True):
            if b - a >= shortest:
                out[k].append((int(a), int(b)))
    return out


def stretch_stability(
    force_n: np.ndarray, depth_m: np.ndarray, period_s: float
) -> dict[str, float]:
    """The stability measure of one assessed stretch (the force and the hand's true
    penetration over it, (L,) each): :func:`stretch_stability_rows` of one row."""
    rows = stretch_stability_rows(force_n[None], depth_m[None], period_s)
    return {name: float(values[0]) for name, values in rows.items()}


def stretch_stability_rows(
    force_n: np.ndarray, depth_m: np.ndarray, period_s: float
) -> dict[str, np.ndarray]:
    """The stability measure of stretches of one length, (m, L) each (the force and the
    hand's true penetration over them), (m,) per measure.

    Each stretch is filtered on its own, padded at its ends: the trace around a hold
    holds the press and the release, deliberate motions whose corners a zero-phase
    filter would carry into the hold. Over a stretch of MIN_HOLD_S = 2 s a steady sine
    of 5–30 Hz, at any phase, reads a growth within 0.009 /s and its amplitude within
    1 %; over 3 s, within 0.005 /s and 0.4 % (tests/test_stability.py).

    Returns:
      ``growth_rate_per_s``: the slope of the log envelope over the stretch's settled
      part (SETTLED_SHARE at its end) [1/s]: < 0 dies out, 0 a limit cycle, > 0 grows;
      ``growth_rate_low_per_s``, ``growth_rate_high_per_s``: its GROWTH_CONFIDENCE
      interval (:func:`growth_interval`) [1/s];
      ``cycle_amplitude_n``, ``cycle_amplitude_m``: the envelope of the force [N] and of
      the penetration [m] over the last CYCLE_END_SHARE; ``cycle_frequency_hz``: the
      penetration's spectral peak over the settled part; ``airtime_share``: the
      share of the settled part with the hand off the wall; ``cycle_rms_n``: the RMS of
      the force's oscillation over the settled part [N], ``cycle_rms_share`` that over
      the mean force, ``cycle_rms_over_jnd`` that over FORCE_JND_SHARE;
      ``envelope_regularity`` (see REGULAR_MIN); ``line_share`` (see LINE_SHARE_MIN),
      ``growth_resolution_per_s`` (:func:`growth_resolution_per_s`), ``bouncing`` (1.0
      or 0.0, see BOUNCE_PARTS) and ``mean_force_n``, which the verdict reads.
    """
    length = force_n.shape[1]
    settled = length - max(int(SETTLED_SHARE * length), 2)
    motion = oscillation(depth_m, period_s)
    force_motion = oscillation(force_n, period_s)
    # Bins of ENVELOPE_BIN_S, longer past MAX_BINS (Theil–Sen takes every pair of them).
    edges = _bin_edges(length, max(1, round(ENVELOPE_BIN_S / period_s), -(-length // MAX_BINS)))
    force_bins = _bins(envelope(force_motion), edges)  # (m, B)
    depth_envelope = envelope(motion)  # (m, L)
    depth_bins = _bins(depth_envelope, edges)
    times = 0.5 * (edges[:-1] + edges[1:]) * period_s  # the bins' centres [s]
    # The envelope leans on the stretch's padding over its first and last EDGE_S: not
    # read there.
    edge = round(EDGE_S / period_s)
    inner = (edges[:-1] >= edge) & (edges[1:] <= length - edge)
    if not inner.any():
        inner[:] = True
    settled_bins = inner & (times >= settled * period_s)
    end_bins = inner & (times >= (1.0 - CYCLE_END_SHARE) * length * period_s)
    if not end_bins.any():
        end_bins = inner & (times >= times[inner].max())
    log_envelope = _read_log_envelope(depth_bins, inner, settled_bins)
    growth = _theil_sen(log_envelope, times)
    resolution = growth_resolution_per_s((length - settled) * period_s)
    low, high, intercept = growth_interval(log_envelope, times, growth, resolution)
    # The frequency of the hand's motion: a force kicked by odometry steps rings at the
    # contact's mode between them, the penetration follows the cycle's fundamental.
    peak, line_share = _spectral_peak(motion[:, settled:], period_s)
    # The settled part less the envelope's unread end: where the cycle is measured.
    window = slice(settled, max(length - edge, settled + 2))
    mean_force = force_n[:, settled:].mean(axis=1)
    rms = np.sqrt(np.mean(force_motion[:, window] ** 2, axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        share = rms / mean_force
    airtime, bouncing = _bounces(depth_m[:, settled:])
    ticks_s = np.arange(window.start, window.stop) * period_s
    regularity = envelope_regularity(depth_envelope[:, window], ticks_s, growth, intercept)
    return {
        "growth_rate_per_s": growth,
        "cycle_amplitude_n": np.median(force_bins[:, end_bins], axis=1),
        "cycle_amplitude_m": np.median(depth_bins[:, end_bins], axis=1),
        "cycle_frequency_hz": peak,
        "airtime_share": airtime,
        "growth_rate_low_per_s": low,
        "growth_rate_high_per_s": high,
        "cycle_rms_n": rms,
        "cycle_rms_share": share,
        "cycle_rms_over_jnd": share / FORCE_JND_SHARE,
        "envelope_regularity": regularity,
        "line_share": line_share,
        "growth_resolution_per_s": np.full(len(growth), resolution),
        "bouncing": bouncing.astype(float),
        "mean_force_n": mean_force,
    }


def _read_log_envelope(
    depth_bins: np.ndarray, inner: np.ndarray, settled_bins: np.ndarray
) -> np.ndarray:
    """ln of the penetration's envelope bins (m, B) that the growth reads, NaN elsewhere.

    The growth is read on the penetration, which stays smooth where the force is clipped
    (the hand off the wall, the force limit), over the settled part's bins above
    OSCILLATION_FLOOR_M; where fewer than LIVE_SHARE_MIN of them (or 3) are above it,
    over the whole stretch's (``inner``: how fast it died out); NaN if it never rose above
    it.
    """
    live = depth_bins > OSCILLATION_FLOOR_M
    settled = max(int(settled_bins.sum()), 1)
    dead = ((live & settled_bins).sum(axis=1) < 3) | (
        (live & settled_bins).sum(axis=1) < LIVE_SHARE_MIN * settled
    )
    read = live & np.where(dead[:, None], inner, settled_bins)
    with np.errstate(divide="ignore"):
        return np.where(read, np.log(depth_bins), np.nan)


def _spectral_peak(part: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The spectral peak of each row of an oscillation ``part`` (m, W) above HIGH_PASS_HZ
    (a Hann window) [Hz], and the share of its power within LINE_BINS bins of it, (m,)
    each."""
    power = np.abs(np.fft.rfft(part * np.hanning(part.shape[1]), axis=1)) ** 2
    freq = np.fft.rfftfreq(part.shape[1], d=period_s)
    if len(freq) < 2:
        return np.full(len(part), np.nan), np.full(len(part), np.nan)
    power[:, freq < HIGH_PASS_HZ] = 0.0
    peak_bin = 1 + np.argmax(power[:, 1:], axis=1)
    near = np.abs(np.arange(len(freq))[None] - peak_bin[:, None]) <= LINE_BINS
    with np.errstate(invalid="ignore", divide="ignore"):
        return freq[peak_bin], (power * near).sum(axis=1) / power.sum(axis=1)


def _bounces(depth_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The share of the settled part's ticks (m, W) with the hand off the wall, and
    whether it bounces through it (AIRTIME_SHARE_MIN, off in each of BOUNCE_PARTS parts),
    (m,) each."""
    off = depth_m <= 0.0
    airtime = off.mean(axis=1)
    parts = np.array_split(off, BOUNCE_PARTS, axis=1)
    return airtime, (airtime >= AIRTIME_SHARE_MIN) & np.all([p.any(axis=1) for p in parts], axis=0)


def growth_resolution_per_s(settled_s: float) -> float:
    """What the growth interval adds to its scatter's part over a settled part of
    ``settled_s`` [s], on either side [1/s]: GROWTH_RESOLUTION_PER_S at
    GROWTH_RESOLUTION_S, as 1/settled about it, a bound on what a steady sine reads with
    the margin wall_press's rings call for (see GROWTH_RESOLUTION_PER_S)."""
    return GROWTH_RESOLUTION_PER_S * GROWTH_RESOLUTION_S / settled_s


def growth_interval(
    log_envelope: np.ndarray,
    times: np.ndarray,
    growth: np.ndarray,
    resolution_per_s: float,
    confidence: float = GROWTH_CONFIDENCE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The growth rate's confidence interval from the scatter of the log envelope about
    its line, and that line's intercept, (m,) each.

    The residuals r of the bins read (``log_envelope`` (m, B), NaN where not read) about
    the line of slope ``growth`` through their median are autocorrelated (the envelope
    is smooth over a period, a noise-driven one over its bandwidth's inverse): the
    least-squares slope's standard error s/√Σ(t − t̄)² is inflated by √((1 + ρ)/(1 − ρ))
    for their lag-1 autocorrelation ρ (clipped to [0, 0.95]; the trend regressor's own
    autocorrelation is 1), and the t quantile taken at n(1 − ρ)/(1 + ρ) − 2 degrees of
    freedom (at least 1). The interval is then widened by ``resolution_per_s`` (the
    window's own bias, :func:`growth_resolution_per_s`) on each side. NaN where
    ``growth`` is NaN.

    Args:
      log_envelope: ln of the envelope's bins, (m, B), NaN where not read.
      times: the bins' centres, (B,) [s].
      growth: the fitted slopes, (m,) [1/s].
      resolution_per_s: the bias the window may read on a steady sine [1/s].
      confidence: two-sided level.
    """
    from scipy.stats import t as student

    ok = np.isfinite(log_envelope)  # (m, B)
    n = ok.sum(axis=1)
    intercept = np.full(len(growth), np.nan)
    some = ok.any(axis=1) & np.isfinite(growth)
    if some.any():
        offsets = log_envelope[some] - growth[some, None] * times
        intercept[some] = np.nanmedian(offsets, axis=1)
    residual = np.where(ok, log_envelope - intercept[:, None] - growth[:, None] * times, 0.0)
    t_mean = (ok * times).sum(axis=1) / np.maximum(n, 1)
    spread = (ok * (times - t_mean[:, None]) ** 2).sum(axis=1)
    scatter = (residual**2).sum(axis=1) / np.maximum(n - 2, 1)
    pairs = ok[:, 1:] & ok[:, :-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = (residual[:, 1:] * residual[:, :-1] * pairs).sum(axis=1) / (residual**2).sum(axis=1)
    rho = np.clip(np.nan_to_num(rho), 0.0, 0.95)
    inflation = (1.0 + rho) / (1.0 - rho)
    dof = np.maximum(n / inflation - 2.0, 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        se = np.sqrt(scatter * inflation / spread)
    half = student.ppf(0.5 + confidence / 2.0, dof) * se + resolution_per_s
    bad = ~np.isfinite(growth) | (n < 3)
    half = np.where(bad, np.nan, half)
    return growth - half, growth + half, intercept


def envelope_regularity(
    envelope_m: np.ndarray, times_s: np.ndarray, growth: np.ndarray, intercept: np.ndarray
) -> np.ndarray:
    """How regular an envelope is, 1 − CV/CV_RAYLEIGH per row, (m,).

    CV is the coefficient of variation of ``envelope_m`` (m, W) divided by its fitted
    exponential trend exp(intercept + growth·t): 0 for a constant or exponential
    envelope (regularity 1), √(4/π − 1) for the Rayleigh envelope of Gaussian noise
    through any filter (regularity 0). NaN where there is no trend (no growth rate).

    Args:
      envelope_m: the envelope over the window, (m, W).
      times_s: the window's ticks' times, on the growth fit's clock, (W,) [s].
      growth, intercept: the trend's slope [1/s] and intercept, (m,) each.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        ratio = envelope_m / np.exp(intercept[:, None] + growth[:, None] * times_s)
        cv = ratio.std(axis=1) / ratio.mean(axis=1)
    return 1.0 - cv / CV_RAYLEIGH


def _theil_sen(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The Theil–Sen slope of each row of ``values`` (m, B) over ``times`` (B,): the
    median of the slopes between every pair of points that are not NaN (Sen, J. Am.
    Stat. Assoc. 63, 1968; scipy.stats.theilslopes for one row); NaN for a row with
    fewer than 3 such points."""
    i, j = np.triu_indices(len(times), k=1)
    slopes = (values[:, j] - values[:, i]) / (times[j] - times[i])  # (m, pairs)
    enough = np.isfinite(values).sum(axis=1) >= 3
    out = np.full(len(values), np.nan)
    if enough.any():
        out[enough] = np.nanmedian(slopes[enough], axis=1)
    return out


def _bin_edges(length: int, per_bin: int) -> np.ndarray:
    """The edges of consecutive bins of about ``per_bin`` ticks over ``length`` ticks
    (at least one bin), (B + 1,) int."""
    nbins = max(length // per_bin, 1)
    return np.linspace(0, length, nbins + 1).round().astype(int)


def _bins(values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Means of ``values`` (m, L) over the bins between ``edges`` along the last axis."""
    return np.add.reduceat(values, edges[:-1], axis=-1) / np.diff(edges)


def verdicts_from(measure: dict[str, np.ndarray]) -> tuple[list[str | None], list[str | None]]:
    """The verdict of each stretch from its measure (``stretch_stability_rows``'s
    dict), and its reason, two lists of (m,) str (None where nothing was assessed).

    In order:

    - ``stable``: no oscillation above OSCILLATION_FLOOR_M, or a growth rate
      significantly below zero (its interval's top < 0): the oscillation dies out;
    - ``unstable``: a growth rate significantly above zero (its interval's bottom > 0)
      of an envelope that is not random (regularity > RANDOM_MAX: a kick or a loss of
      contact late in the settled part reads as growth, with an envelope far from its
      exponential trend);
    - ``limit_cycle``: neither, and a self-sustained cycle: a bouncing hand
      (BOUNCE_PARTS), or a regular envelope (≥ REGULAR_MIN) of an RMS of at least
      CYCLE_JND_MIN force JNDs whose growth interval lies within ±SUSTAINED_RESOLUTIONS
      resolutions (:func:`growth_resolution_per_s`) of 0 (shown not to grow or decay:
      a ring that merely cannot be told from a steady one is undecided);
    - ``forced``: neither, and a random envelope (≤ RANDOM_MAX) that is not a spectrum
      of lines (line share < LINE_SHARE_MIN): a response driven by noise or the
      operator, the loop itself not shown to sustain it;
    - ``undecided``: anything else (a regular cycle too small to count, an envelope
      neither regular nor random, an irregular envelope of spectral lines: a beat).
    """
    growth, low, high = (
        measure[k] for k in ("growth_rate_per_s", "growth_rate_low_per_s", "growth_rate_high_per_s")
    )
    jnd, regularity = measure["cycle_rms_over_jnd"], measure["envelope_regularity"]
    verdicts: list[str | None] = []
    reasons: list[str | None] = []
    for i in range(len(growth)):
        if not np.isfinite(measure["mean_force_n"][i]):
            verdicts.append(None)
            reasons.append(None)
            continue
        rate = f"growth {_signed(growth[i])} /s ({_signed(low[i])} to {_signed(high[i])})"
        cycle = f"cycle {jnd[i]:.2f} JND RMS, regularity {regularity[i]:.2f}"
        # Self-sustained: held by the contact's nonlinearity (the hand bouncing), or a
        # regular cycle that neither grows nor decays, to within SUSTAINED_RESOLUTIONS.
        band = SUSTAINED_RESOLUTIONS * measure["growth_resolution_per_s"][i]
        steady = low[i] >= -band and high[i] <= band
        sustained = measure["bouncing"][i] > 0 or (
            steady and regularity[i] >= REGULAR_MIN and jnd[i] >= CYCLE_JND_MIN
        )
        if not np.isfinite(growth[i]):
            verdict, why = "stable", "no oscillation above 1 µm"
        elif high[i] < 0.0:
            verdict, why = "stable", f"{rate}: dies out"
        elif low[i] > 0.0 and regularity[i] > RANDOM_MAX:
            verdict, why = "unstable", f"{rate}: grows"
        elif low[i] > 0.0:  # a late kick or contact loss reads as growth: not shown
            verdict, why = "undecided", f"{rate}, {cycle}: grows, but a random envelope"
        elif sustained:
            bounce = ", bouncing" if measure["bouncing"][i] > 0 else ""
            verdict, why = "limit_cycle", f"{rate}, {cycle}{bounce}: sustained"
        elif regularity[i] <= RANDOM_MAX and not measure["line_share"][i] >= LINE_SHARE_MIN:
            verdict, why = "forced", f"{rate}, {cycle}: a random envelope"
        else:
            if regularity[i] >= REGULAR_MIN and jnd[i] >= CYCLE_JND_MIN:
                what = "a regular cycle, shown neither to decay nor to be steady"
            elif regularity[i] >= REGULAR_MIN:
                what = "a regular cycle under the threshold"
            elif measure["line_share"][i] >= LINE_SHARE_MIN:
                what = "spectral lines in an irregular envelope"
            else:
                what = "an envelope neither regular nor random"
            verdict, why = "undecided", f"{rate}, {cycle}: {what}"
        verdicts.append(verdict)
        reasons.append(why)
    return verdicts, reasons


def _signed(value: float) -> str:
    """A rate with its sign, a minus sign for a minus (−0.31, +0.05)."""
    return f"{value:+.2f}".replace("-", "\u2212")


def stability(
    force_n: np.ndarray,
    depth_m: np.ndarray,
    holding: np.ndarray,
    period_s: float,
) -> dict[str, np.ndarray]:
    """The stability measure and the verdict of every trial, (n,) each.

    Each trial's assessed stretches (:func:`assessed_stretches`) are measured
    (:func:`stretch_stability_rows`) and judged (:func:`verdicts_from`); the trial
    reports its first unstable stretch (``unstable`` or ``limit_cycle``), else its first
    undecided one, else the one whose cycle is largest against its force. NaN (None for
    the text) where nothing is assessed.

    Args:
      force_n: rendered force magnitude, (n, T) [N].
      depth_m: the hand's true penetration, (n, T) [m] (> 0: in the wall).
      holding: ticks of the script's holds, (n, T) bool.
      period_s: haptic period [s].

    Returns:
      Each of STABILITY_MEASURES, ``unstable`` (1.0, 0.0 or NaN), (n,) float, and
      ``verdict``, ``verdict_reason``, (n,) object (str or None).
    """
    n = force_n.shape[0]
    out: dict[str, np.ndarray] = {
        name: np.full(n, np.nan) for name in (*STABILITY_MEASURES, "unstable")
    }
    out["verdict"] = np.full(n, None, dtype=object)
    out["verdict_reason"] = np.full(n, None, dtype=object)
    finite = np.isfinite(depth_m) & np.isfinite(force_n)
    # Trials of one batch share the script: their stretches mostly share their ticks,
    # and each such group is measured as one array.
    groups: dict[tuple[int, int], list[int]] = {}
    for k, stretches in enumerate(assessed_stretches(holding, finite & (depth_m > 0), period_s)):
        for a, b in stretches:
            if finite[k, a:b].all():  # a failed trial's data is blanked from its failure on
                groups.setdefault((a, b), []).append(k)
    measured: dict[int, list[tuple[int, dict[str, Any]]]] = {}
    for (a, b), trials in groups.items():
        rows = stretch_stability_rows(force_n[trials, a:b], depth_m[trials, a:b], period_s)
        verdicts, reasons = verdicts_from(rows)
        for i, k in enumerate(trials):
            measure: dict[str, Any] = {name: float(values[i]) for name, values in rows.items()}
            measure["verdict"], measure["verdict_reason"] = verdicts[i], reasons[i]
            verdict = verdicts[i]
            measure["unstable"] = np.nan if verdict is None else VERDICT_UNSTABLE[verdict]
            measured.setdefault(k, []).append((a, measure))
    for k, found in measured.items():
        found.sort(key=lambda pair: pair[0])
        unstable = [m for _, m in found if m["unstable"] == 1.0]
        undecided = [m for _, m in found if m["verdict"] == "undecided"]
        first = unstable or undecided
        best = (
            first[0]
            if first
            else max(
                (m for _, m in found),
                key=lambda m: m["cycle_amplitude_n"] / max(m["mean_force_n"], 1e-12),
            )
        )
        for name in (*STABILITY_MEASURES, "unstable", "verdict", "verdict_reason"):
            out[name][k] = best[name]
    return out


def hold_phases(phase_names: Sequence[str]) -> np.ndarray:
    """Which of the script's phases hold still (its ``hold`` phases), by phase index, bool.

    The last phase is the script's ``done``, which holds nothing: index −1 (a failed
    trial's phase) reads it."""
    return np.array([name == "hold" for name in phase_names], dtype=bool)


def holding(phase: np.ndarray, phase_names: Sequence[str]) -> np.ndarray:
    """Ticks where the operator's script holds still (any of its ``hold`` phases), (n, T)
    bool; a failed trial's phase -1 holds nothing."""
    return hold_phases(phase_names)[phase]
