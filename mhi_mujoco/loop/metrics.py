"""Metrics: pure functions of a :class:`Trace`, one value per trial.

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

Chatter and energy. A wall that makes the hand bounce shows as contact breaks
(``contact_breaks``), and a wall that generates energy shows in the passivity
observer (:func:`wall_energy`; Hannaford and Ryu, IEEE Trans. Robot. Autom. 18(1),
2002): the work the force the device applies has done on the hand, in the world
frame, over the hand's true motion.

Two flags, for two different things. ``non_passive``: the wall gave out more energy
than sampling explains (NON_PASSIVE_ENERGY_J): what the passivity bounds of
:mod:`mhi_mujoco.studies.zwidth.analysis` are about. ``unstable``: the contact's
oscillation does not die out (True, False, or None: undecided), derived from a
continuous stability measure with its uncertainty (:func:`stability`), read while the
operator holds still (the script's holds; release and approach excluded; without a
hold, each contact episode SETTLE_S in from its make and its break):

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

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mhi_mujoco.core.pose import rotate_cs
from mhi_mujoco.kernels import fold_tick, jump_rows, magnitude_rows
from mhi_mujoco.loop.trace import Trace

VIBRATION_BAND_HZ = (20.0, 500.0)
# The upper part of that band, above the odometry rate of 100 Hz, where the Pacinian
# channel's sensitivity peaks: the content a first-order smoother can remove.
HIGH_BAND_HZ = (100.0, 500.0)
# Contact edges excluded from the ripple [s]: making and breaking contact are
# deliberate force changes whose broadband edges are not vibration.
CONTACT_EDGE_S = 0.05
# Gaps in contact shorter than this are chatter, not releases [s]: a hand bouncing off
# a wall re-makes contact within tens of milliseconds (wall_slide's hand off walls of
# 1–4 N/mm with raw odometry: gaps of 1 to 70 ms), while a deliberate release and
# re-touch takes longer (voluntary motion stays under about 10 Hz, so a lift and a
# return take 0.1 s or more).
CHATTER_GAP_S = 0.1
# Net energy a wall may give out before its trial is called non-passive [J]. A passive
# wall's observer stays ≤ 0. Sampling leaves a stable wall a little above that: the
# zero-order hold of a spring K gives out K/2 · ΣΔx² over a contact (Colgate and
# Schenkel, J. Robot. Syst. 14(1), 1997), tens of micro-joules for 1 ms ticks at hand
# speeds (wall_slide's oracle wall: 0.08 mJ at 0.5 N/mm, 0.17 mJ at 4 N/mm). A wall
# that makes the hand bounce gives out millijoules: wall_slide with raw odometry gives
# out 0.2 mJ at 0.5 N/mm, where it buzzes but holds contact, 4 mJ (3 bounces) at
# 1 N/mm and 31 mJ (10) at 4 N/mm. A tap (wall_tap) rings the contact, and with odometry
# in the loop its walls give out 0.4–1.8 mJ at 0.3–1 N/mm, seed to seed: the threshold
# lies inside that spread, so there ``non_passive`` is a coin toss per seed, and its
# share over seeds, or the energy itself, is what to read.
NON_PASSIVE_ENERGY_J = 1e-3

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
# The per-trial metrics of ``summarize`` (and ``summary.json``), in their order.
METRIC_NAMES = (
    "estimate_error_max_m",
    "estimate_error_rms_m",
    "estimate_error_bound_m",
    "estimate_error_quantization_m",
    "penetration_max_m",
    "rendered_penetration_max_m",
    "force_max_n",
    "force_jump_max_n",
    "vibration_rms_n",
    "vibration_above_100hz_rms_n",
    "contact_time_s",
    "contact_breaks",
    "contact_breaks_per_s",
    "vibration_contact_rms_n",
    "wall_energy_max_j",
    "non_passive",
    *STABILITY_MEASURES,
    "verdict",
    "verdict_reason",
    "unstable",
)
# The metrics that are flags: a bool per trial (None where undefined), not a float.
FLAG_METRICS = frozenset({"non_passive", "unstable"})
# The metrics that are text: a str per trial (None where undefined).
TEXT_METRICS = frozenset({"verdict", "verdict_reason"})

# A frequency weighting: gain per frequency [Hz] -> [1], 0 at 0 Hz.
Weight = Callable[[np.ndarray], np.ndarray]


def estimate_error(trace: Trace) -> np.ndarray:
    """|x̂E − xE| per tick, (n, T) [m]."""
    assert trace.ee_estimate is not None and trace.ee_true is not None
    return np.linalg.norm(trace.ee_estimate - trace.ee_true, axis=2)


def vm_tm(scenarios) -> np.ndarray:
    """The paper's bound on the estimation error, VM·TM per trial, (n,) [m]."""
    return np.array([s.platform.max_speed_m_per_s * s.timing.platform_period_s for s in scenarios])


def quantization_terms(scenarios, lever_m: np.ndarray) -> np.ndarray:
    """The quantization terms the paper's VM·TM leaves out, per trial, (n,) [m].

    Rounding errs by at most half a quantum per axis: δM/2 on x and y of the odometry
    (δM/√2 in the plane), δH/2 on each of the three encoder axes (δH √3/2), and half
    the heading quantum times the lever from the platform origin to the end-effector.

    Args:
      scenarios: the trials' scenarios.
      lever_m: largest horizontal distance from platform origin to end-effector, (n,) [m].
    """
    return np.array(
        [
            s.sensing.odometry_quantum_m / np.sqrt(2)
            + s.sensing.encoder_quantum_m * np.sqrt(3) / 2
            + s.sensing.odometry_yaw_quantum_rad / 2 * lever_m[i]
            for i, s in enumerate(scenarios)
        ]
    )


def estimate_error_bound(trace: Trace) -> np.ndarray:
    """:func:`vm_tm` of a trace's trials, (n,) [m]."""
    return vm_tm(trace.scenarios)


def quantization_error_bound(trace: Trace) -> np.ndarray:
    """:func:`quantization_terms` of a trace's trials, (n,) [m]."""
    assert trace.ee_true is not None and trace.platform_true is not None
    lever = np.linalg.norm(trace.ee_true[..., :2] - trace.platform_true[..., :2], axis=2).max(1)
    return quantization_terms(trace.scenarios, lever)


def force_magnitude(force: np.ndarray) -> np.ndarray:
    """|F| per tick, (n, T) [N], of forces (n, T, 3)."""
    rows = np.ascontiguousarray(force, dtype=float).reshape(-1, 3)
    out = np.empty(len(rows))
    magnitude_rows(rows, out)  # the law the streaming metrics fold every tick
    return out.reshape(np.shape(force)[:-1])


def force_jump_max(force: np.ndarray) -> np.ndarray:
    """Largest |F(i + 1) − F(i)| between two haptic ticks of forces (n, T, 3), (n,) [N]."""
    return np.linalg.norm(np.diff(force, axis=1), axis=2).max(axis=1)


def steady_contact(contact: np.ndarray, edge_ticks: int) -> np.ndarray:
    """Contact ticks at least ``edge_ticks`` away from any make or break, (n, T) bool.

    The trace's two ends count as edges: what came before and comes after is unknown.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
      edge_ticks: ticks to drop on either side of every contact edge.
    """
    if edge_ticks <= 0:
        return contact.copy()
    w = edge_ticks
    # Erosion: keep a tick when all 2w + 1 ticks centred on it are in contact.
    padded = np.pad(contact.astype(np.int64), ((0, 0), (w, w)))
    csum = np.concatenate([np.zeros((contact.shape[0], 1), np.int64), padded.cumsum(1)], axis=1)
    return csum[:, 2 * w + 1 :] - csum[:, : -2 * w - 1] == 2 * w + 1


def contact_breaks(contact: np.ndarray) -> np.ndarray:
    """Contact breaks (a contact tick followed by one without), per trial, (n,).

    A trial still in contact at its last tick has no break for that contact.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
    """
    return (contact[:, :-1] & ~contact[:, 1:]).sum(axis=1)


def contact_episodes(contact: np.ndarray, gap_ticks: int) -> np.ndarray:
    """Contact with its short gaps filled: the ticks of whole episodes, (n, T) bool.

    An episode is a run of contact merged across gaps (ticks without contact between
    two contact ticks) of fewer than ``gap_ticks`` ticks: chatter stays inside it.

    Args:
      contact: ticks with a rendered force, (n, T) bool.
      gap_ticks: the shortest gap that separates two episodes [ticks].
    """
    n, nticks = contact.shape
    tick = np.broadcast_to(np.arange(nticks), (n, nticks))
    last = np.maximum.accumulate(np.where(contact, tick, -1), axis=1)  # latest contact ≤ t
    following = np.minimum.accumulate(np.where(contact, tick, nticks)[:, ::-1], axis=1)[:, ::-1]
    inside = (last >= 0) & (following < nticks)
    return contact | (inside & (following - last - 1 < gap_ticks))


def contact_stretches(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every run of True in ``mask`` (n, T): its trial, first tick and end (one past the
    last tick), three (k,) integer arrays in trial then time order."""
    edges = np.diff(np.pad(mask.astype(np.int8), ((0, 0), (1, 1))), axis=1)
    trial, start = np.nonzero(edges == 1)
    _, stop = np.nonzero(edges == -1)
    return trial, start, stop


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
    # Stretches of one length go through one batched transform.
    for ticks in np.unique(length[length >= 3]):
        same = np.nonzero(length == ticks)[0]
        rows = trial[same, None]
        cols = start[same, None] + np.arange(ticks)  # (m, L)
        x = force_n[rows, cols]
        chord = x[:, :1] + (x[:, -1:] - x[:, :1]) * (np.arange(ticks) / (ticks - 1))
        r = x - chord
        period = np.concatenate([r, -r[:, -2:0:-1]], axis=1)  # (m, 2L − 2)
        spectrum = np.fft.rfft(period, axis=1)
        freq = np.fft.rfftfreq(period.shape[1], d=period_s)
        for target, weight in zip(out, weights, strict=True):
            kept = np.fft.irfft(spectrum * weight(freq), n=period.shape[1], axis=1)
            target[rows, cols] = kept[:, :ticks]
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
    mask = steady_contact(force_n > 0.0, round(edge_s / period_s))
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
    count = episodes.sum(axis=1)
    power = (ripple**2).sum(axis=1)  # 0 outside the episodes
    return np.where(count > 0, np.sqrt(power / np.maximum(count, 1)), np.nan)


def device_force(force: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """The force the device commands in its own frame, R(−ψ̂)·F, (n, T, 3) [N].

    Args:
      force: rendered force, world frame, (n, T, 3) [N].
      heading_rad: the heading ψ̂ the controller used, (n, T) [rad].
    """
    heading = heading_rad.reshape(-1)
    flat = rotate_cs(force.reshape(-1, 3), np.cos(heading), -np.sin(heading))
    return flat.reshape(force.shape)


def applied_force(command: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """The force the device applies to the hand, world frame, R(ψ)·F_dev, (n, T, 3) [N].

    The device renders its command in the frame it is truly turned to: a heading error
    ψ − ψ̂ turns the rendered force, and while the hand slides that turned force does
    work along the wall.

    Args:
      command: force commanded in the device frame (:func:`device_force`), (n, T, 3) [N].
      heading_rad: the platform's true heading ψ, (n, T) [rad].
    """
    heading = heading_rad.reshape(-1)
    flat = rotate_cs(command.reshape(-1, 3), np.cos(heading), np.sin(heading))
    return flat.reshape(command.shape)


def wall_energy(force: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The passivity observer: energy the wall has given to the hand by each tick, (n, T) [J].

    E(k) = Σ_{j<k} F(j)·(x(j + 1) − x(j)), E(0) = 0 (Hannaford and Ryu, IEEE Trans.
    Robot. Autom. 18(1), 2002). The device holds F(j) over tick j (zero-order hold), so
    the sum is the work of the held force over the motion. A passive wall gives back at
    most what it took: E ≤ 0 up to sampling effects; E > 0 is energy the rendering
    generated.

    The port is the hand's, in the world frame (``summarize`` passes
    :func:`applied_force` and the true end-effector position), not the device's own
    frame: the device rides on the platform, so the work of its commanded force over
    the encoders' reading also holds the work the platform does carrying the arm as it
    follows the hand (on ``wall_slide`` about +23 mJ for every estimator, the oracle's
    wall included, against its 0.08 mJ at the hand).

    Args:
      force: force on the hand, (n, T, 3) [N].
      position: the hand's (end-effector's) position in the same frame, (n, T, 3) [m].
    """
    work = np.einsum("ntj,ntj->nt", force[:, :-1], np.diff(position, axis=1))
    energy = np.zeros((work.shape[0], work.shape[1] + 1))
    np.cumsum(work, axis=1, out=energy[:, 1:])
    return energy


def trace_wall_energy(trace: Trace) -> np.ndarray:
    """:func:`wall_energy` of a trace's trials: the force the device applied (its command,
    R(−ψ̂)F, turned by the true heading) over the true end-effector motion, (n, T) [J]."""
    assert trace.force is not None and trace.estimate is not None
    assert trace.platform_true is not None and trace.ee_true is not None
    command = device_force(trace.force, trace.estimate[..., 2])
    return wall_energy(applied_force(command, trace.platform_true[..., 2]), trace.ee_true)


def non_passive(
    wall_energy_max_j: np.ndarray, threshold_j: float = NON_PASSIVE_ENERGY_J
) -> np.ndarray:
    """Whether each trial's wall generated net energy: its observer's maximum above
    ``threshold_j`` (see NON_PASSIVE_ENERGY_J), (n,) bool.

    Args:
      wall_energy_max_j: max(0, max_k E(k)) of :func:`wall_energy`, (n,) [J].
      threshold_j: the energy a stable wall's sampling may leave [J].
    """
    return np.asarray(wall_energy_max_j) > threshold_j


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


def summarize(trace: Trace) -> list[dict[str, float | bool | str | None]]:
    """The headline metrics of every trial, as JSON-ready dicts (NaN becomes None).

    The recorded trace is replayed, tick by tick, through :class:`StreamingMetrics`, the
    reducer the loop runs with ``metrics=True``: every metric has one implementation.
    Needs the trace's ``ee_estimate``, ``ee_true``, ``platform_true``, ``depth_*`` and
    ``force``. Without ``estimate`` the passivity observer's metrics are None (the
    device's command needs the heading it used); without ``phase`` no tick holds.
    """
    assert trace.force is not None and trace.ee_estimate is not None
    assert trace.ee_true is not None and trace.platform_true is not None
    assert trace.depth_estimate is not None
    nticks = trace.force.shape[1]
    reducer = StreamingMetrics(trace.scenarios, nticks, trace.wall_point, trace.wall_normal)
    magnitude = force_magnitude(trace.force)
    command = None if trace.estimate is None else device_force(trace.force, trace.estimate[..., 2])
    held = None if trace.phase is None else holding(trace.phase, trace.phase_names)
    # An environment's true penetration is the proxy's, recorded; the flat wall's comes
    # from the true end-effector, as the reducer computes it.
    depth_true = trace.depth_true if trace.environment is not None else None
    for k in range(nticks):
        reducer.update(
            k, trace.ee_estimate[:, k], trace.ee_true[:, k], trace.platform_true[:, k],
            trace.depth_estimate[:, k], magnitude[:, k],
            device_force=None if command is None else command[:, k],
            holding=None if held is None else held[:, k],
            depth_true=None if depth_true is None else depth_true[:, k],
            force=trace.force[:, k],
        )  # fmt: skip
    rows = reducer.finish()
    failed = {f.trial for f in trace.failures}  # their data from the failure on is NaN
    return [{k: None for k in row} if i in failed else row for i, row in enumerate(rows)]


class StreamingMetrics:
    """The metrics of :func:`summarize`, reduced tick by tick while a batch runs.

    Nothing per tick is kept but the force magnitude and the hand's true penetration
    (a float each per trial) and the script's hold (a bool), which the vibration,
    contact and stability measures need whole; memory is that of the per-trial results
    plus 2 (nsim, T) floats, instead of the full trace.

    Args:
      scenarios: the trials' scenarios.
      nticks: ticks the run will have.
      wall_point: a point of each wall, (n, 3) [m].
      normal: each wall's inward normal, (n, 3).
    """

    def __init__(self, scenarios, nticks: int, wall_point: np.ndarray, normal: np.ndarray):
        n = len(scenarios)
        self.scenarios = scenarios
        self.normal = normal
        self.wall_offset = np.einsum("ij,ij->i", wall_point, normal)
        self.force_n = np.zeros((nticks, n))  # time-major: one contiguous row per tick
        self.depth_true = np.zeros((nticks, n))  # the hand's true penetration [m]
        self.holding = np.zeros((nticks, n), dtype=bool)  # the script's hold
        self.error_sq_sum = np.zeros(n)
        self.error_sq_max = np.zeros(n)
        self.depth_true_max = np.full(n, -np.inf)
        self.depth_rendered_max = np.full(n, -np.inf)
        self.lever_sq_max = np.zeros(n)
        # The passivity observer E and its maximum (E(0) = 0), the force last applied to
        # the hand and where the hand was then; unknown (None) unless every tick
        # passes its device force.
        self.energy = np.zeros(n)
        self.energy_max = np.zeros(n)
        self._force_prev, self._ee_prev = np.zeros((n, 3)), np.zeros((n, 3))
        self._no_force = np.zeros((n, 3))  # stands for a device force not given
        self._observed = True
        self._ticks = 0
        self._depth_true = np.full(n, -np.inf)  # its maximum, when given
        # The largest step of the force vector, when it is given at every tick.
        self._jump_max, self._force_last = np.zeros(n), np.zeros((n, 3))
        self._vector_force = True

    def update(
        self,
        tick: int,
        ee_estimate: np.ndarray,
        ee_true: np.ndarray,
        platform_pose: np.ndarray,
        depth_rendered: np.ndarray,
        force_magnitude: np.ndarray,
        *,
        device_force: np.ndarray | None = None,
        holding: np.ndarray | None = None,
        depth_true: np.ndarray | None = None,
        force: np.ndarray | None = None,
    ) -> None:
        """Fold in one tick (all arrays are the trials' current values).

        What can wait for the whole force series (its maximum, steps, contact time,
        breaks and ripple) is computed in ``finish``; per tick only the rest is folded
        in, in place.

        Args:
          tick: this tick's index (ticks come in order, from 0).
          ee_estimate: x̂E, (n, 3) [m].
          ee_true: the true end-effector position, (n, 3) [m].
          platform_pose: the true platform pose (x, y, ψ), (n, 3).
          depth_rendered: the rendered penetration Δ, (n,) [m].
          force_magnitude: |F| after the safety, (n,) [N].
          device_force: the force commanded in the device frame at this tick, R(−ψ̂)F,
            (n, 3) [N], for the passivity observer (without it, at any tick, the
            observer's metrics are None).
          holding: whether the operator's script holds still at this tick, (n,) bool
            (None: it does not).
          depth_true: the true penetration, (n,) [m], where it is not the flat wall's
            (an environment's, from the proxy on the true xE); given at every tick or
            at none.
          force: the force on the hand, (n, 3) [N] (after the safety), for the largest
            step of the force vector (without it, at any tick, the step is that of |F|,
            the same for a flat wall, whose force keeps its direction).
        """
        if device_force is None:
            self._observed = False
        if force is None:
            self._vector_force = False
        else:
            jump_rows(force, self._force_last, self._jump_max, self._ticks > 0)
        fold_tick(
            ee_estimate, ee_true, platform_pose, depth_rendered, self.normal, self.wall_offset,
            self.error_sq_sum, self.error_sq_max, self.depth_true_max, self.depth_rendered_max,
            self.lever_sq_max, self.depth_true[tick], force_magnitude, self.force_n[tick],
            self._ticks > 0, device_force is not None,
            self._no_force if device_force is None else device_force,
            self._ee_prev, self._force_prev, self.energy, self.energy_max,
        )  # fmt: skip
        if holding is not None:
            self.holding[tick] = holding
        if depth_true is not None:  # the environment's, not the wall's plane
            self.depth_true[tick] = depth_true
            np.maximum(self._depth_true, depth_true, out=self._depth_true)
        self._ticks += 1

    def finish(self) -> list[dict[str, float | bool | str | None]]:
        """The per-trial metrics, as :func:`summarize` gives them."""
        force_n = self.force_n[: self._ticks].T
        jump = (
            self._jump_max
            if self._vector_force
            # Without the vectors: the flat wall's force keeps its direction (−n), so its
            # change between ticks is that of |F|.
            else np.abs(np.diff(force_n, axis=1)).max(axis=1, initial=0.0)
        )
        return _metric_rows(
            self.scenarios,
            error_max=np.sqrt(self.error_sq_max),
            error_rms=np.sqrt(self.error_sq_sum / self._ticks),
            quantization=quantization_terms(self.scenarios, np.sqrt(self.lever_sq_max)),
            depth_true_max=(
                self.depth_true_max - self.wall_offset
                if np.isneginf(self._depth_true).all()
                else self._depth_true
            ),
            depth_rendered_max=self.depth_rendered_max,
            force_n=force_n,
            jump=jump,
            energy_max=self.energy_max if self._observed else np.full(len(self.scenarios), np.nan),
            depth_true=self.depth_true[: self._ticks].T,
            holding=self.holding[: self._ticks].T,
        )


def hold_phases(phase_names: Sequence[str]) -> np.ndarray:
    """Which of the script's phases hold still (its ``hold`` phases), by phase index, bool.

    The last phase is the script's ``done``, which holds nothing: index −1 (a failed
    trial's phase) reads it."""
    return np.array([name == "hold" for name in phase_names], dtype=bool)


def holding(phase: np.ndarray, phase_names: Sequence[str]) -> np.ndarray:
    """Ticks where the operator's script holds still (any of its ``hold`` phases), (n, T)
    bool; a failed trial's phase -1 holds nothing."""
    return hold_phases(phase_names)[phase]


def _metric_rows(
    scenarios,
    *,
    error_max,
    error_rms,
    quantization,
    depth_true_max,
    depth_rendered_max,
    force_n,
    jump,
    energy_max,
    depth_true,
    holding,
) -> list[dict[str, float | bool | str | None]]:
    """The metrics dicts from the per-trial reductions both paths compute, (n,) each
    (``force_n``: the whole force magnitude series, (n, T); ``energy_max``: the
    passivity observer's maximum, NaN where unknown; ``depth_true``: the hand's true
    penetration, (n, T) [m]; ``holding``: ticks of the script's hold, (n, T) bool)."""
    period = scenarios[0].timing.haptic_period_s
    vibration, vibration_high = vibration_rms_bands(
        force_n, period, (VIBRATION_BAND_HZ, HIGH_BAND_HZ)
    )
    contact = force_n > 0.0
    breaks = contact_breaks(contact).astype(float)
    energy_max = np.maximum(energy_max, 0.0)  # E(0) = 0; NaN stays NaN
    columns = {
        "estimate_error_max_m": error_max,
        "estimate_error_rms_m": error_rms,
        "estimate_error_bound_m": vm_tm(scenarios),
        "estimate_error_quantization_m": quantization,
        "penetration_max_m": np.maximum(depth_true_max, 0.0),
        "rendered_penetration_max_m": np.maximum(depth_rendered_max, 0.0),
        "force_max_n": force_n.max(axis=1),
        "force_jump_max_n": jump,
        "vibration_rms_n": vibration,
        "vibration_above_100hz_rms_n": vibration_high,
        "contact_time_s": contact.sum(axis=1) * period,
        "contact_breaks": breaks,
        "contact_breaks_per_s": breaks / (force_n.shape[1] * period),
        "vibration_contact_rms_n": vibration_contact_rms(force_n, period),
        "wall_energy_max_j": energy_max,
        "non_passive": np.where(np.isnan(energy_max), np.nan, non_passive(energy_max)),
        **stability(force_n, depth_true, holding, period),
    }
    return _rows(columns, len(scenarios))


def _rows(columns: dict[str, np.ndarray], n: int) -> list[dict[str, float | bool | str | None]]:
    """Per trial, every metric in the documented order: a float, a bool for the flags, a
    str for the text, None for NaN (and for text not given)."""

    def cell(name: str, value: Any) -> float | bool | str | None:
        if name in TEXT_METRICS:
            return None if value is None else str(value)
        if np.isnan(value):
            return None
        return bool(value) if name in FLAG_METRICS else float(value)

    return [{k: cell(k, columns[k][i]) for k in METRIC_NAMES} for i in range(n)]
