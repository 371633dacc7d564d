"""The stability measure of ``metrics`` and the verdict derived from it, on cases built to
fool a stability test, and on MuJoCo runs on either side of the exact boundary."""

import numpy as np
import pytest
from old_stability_rule import (
    AIRTIME_SHARE_MIN,
    GROWTH_RATE_MIN_PER_S,
    old_unstable,
    threshold_unstable,
)

from mhi_mujoco.signals.stability import (
    CYCLE_JND_MIN,
    FORCE_JND_SHARE,
    STABILITY_MEASURES,
    SUSTAINED_RESOLUTIONS,
    VERDICT_UNSTABLE,
    stability,
    stretch_stability,
    stretch_stability_rows,
    verdicts_from,
)

PERIOD = 0.001  # a 1 kHz haptic loop
K = 1000.0  # a 1 N/mm wall [N/m]
PRESS_M = 0.003  # the held penetration: 3 N on the wall


def _trace(depth: np.ndarray, hold: tuple[float, float]):
    """(force, depth, holding) of one trial, (1, T) each, from its true penetration [m]:
    the wall's spring on the penetration, and the script's hold between the two times."""
    t = np.arange(len(depth)) * PERIOD
    holding = (t >= hold[0]) & (t < hold[1])
    return (K * np.maximum(depth, 0.0))[None], depth[None], holding[None]


def _ring(t, start, amplitude_m, decay_per_s, hz=12.0, floor_m=0.0):
    """A ring about the held penetration from ``start``: (floor + A e^(−σt)) sin(2πft)."""
    tau = np.maximum(t - start, 0.0)
    return (floor_m + amplitude_m * np.exp(-decay_per_s * tau)) * np.sin(2 * np.pi * hz * tau)


def _verdicts(force, depth, holding):
    """(new verdict, old verdict, the measure) of one trial; the rule before the
    threshold rule (``old_unstable``), for the cases built to fool it."""
    new = stability(force, depth, holding, PERIOD)
    old = old_unstable(depth > 0.0, force, holding, PERIOD)
    return new["unstable"][0] == 1.0, bool(old[0]), new  # NaN: no verdict, not unstable


def test_a_release_bounce_is_not_instability():
    # Settled by 0.5 s, a single bounce while letting go (3.70–3.75 s): the old rule read
    # it as late chatter; the release is not part of the hold the measure reads.
    t = np.arange(4500) * PERIOD
    depth = np.where(t < 0.4, -0.001, PRESS_M + _ring(t, 0.4, 0.001, 8.0))
    release = t >= 3.5
    depth[release] = PRESS_M - (t[release] - 3.5) * (PRESS_M / 0.38)
    depth[(t >= 3.70) & (t < 3.75)] -= 0.0025
    new, old, measure = _verdicts(*_trace(depth, (0.5, 3.5)))
    assert old and not new
    # The ring is gone from the settled part: its growth is how fast it died out over
    # the hold (8 /s, read through the high-pass's own tail: measured 6 /s).
    assert measure["growth_rate_per_s"][0] < -3.0
    assert measure["cycle_amplitude_n"][0] < 1e-3


def test_bouncing_with_long_airtime_is_instability():
    # Bouncing through the whole hold, 20 ms on the wall and 101 ms off it: the gaps are
    # longer than the old rule's chatter gap (0.1 s) and no contact stretch reaches its
    # shortest hold, so it called this stable.
    t = np.arange(4000) * PERIOD
    phase = np.mod(t - 0.4, 0.121)
    bounce = np.where(
        phase < 0.02,
        0.002 * np.sin(np.pi * phase / 0.02),
        -0.003 * np.sin(np.pi * (phase - 0.02) / 0.101),
    )
    depth = np.where(t < 0.4, -0.001, bounce)
    new, old, measure = _verdicts(*_trace(depth, (0.5, 3.5)))
    assert new and not old
    assert measure["airtime_share"][0] == pytest.approx(101 / 121, abs=0.02)
    assert abs(measure["growth_rate_per_s"][0]) < 0.1  # periodic: neither grows nor decays


@pytest.mark.parametrize(
    "decay_per_s, expected, fooled",
    # The ring's tail at 3 /s is 2 % of the cycle where the settled part begins: the
    # envelope decays by about that over it (measured −0.012 /s, −0.032 to +0.008), at
    # the edge of what an interval can tell from a linear ring's slow decay (a light
    # grip 3 % under its boundary: −0.03 /s): sustained or undecided, not stable. At
    # 6 /s the ring is gone (0.01 %). The oldest rule was fooled by the 3 /s ring only.
    [(3.0, ("limit_cycle", "undecided"), True), (6.0, ("limit_cycle",), False)],
)
def test_a_sustained_cycle_after_a_larger_ring_is_not_stable(decay_per_s, expected, fooled):
    # A tap's 2.5 mm ring dies out onto a 1 mm limit cycle, 33 % of the force: the oldest
    # rule compared the hold's end with its start, not with zero, and called it stable.
    # (Changed with issue 29: the 3 /s case was asserted unstable; its settled part
    # supports no more than "not stable".)
    t = np.arange(4000) * PERIOD
    ring = _ring(t, 0.4, 0.0025, decay_per_s, floor_m=0.001)
    depth = np.where(t < 0.4, -0.001, PRESS_M + ring)
    depth[t >= 3.5] = -0.001
    _, old, measure = _verdicts(*_trace(depth, (0.5, 3.5)))
    assert old is not fooled and measure["verdict"][0] in expected
    assert measure["unstable"][0] != 0.0  # not stable: True, or None (undecided)
    # The cycle is read where the ring has gone: 1 N (33 % of 3 N) at 12 Hz, no growth.
    assert measure["cycle_amplitude_n"][0] == pytest.approx(1.0, rel=0.1)
    assert measure["cycle_amplitude_m"][0] == pytest.approx(0.001, rel=0.1)
    assert measure["cycle_frequency_hz"][0] == pytest.approx(12.0, abs=1.0)
    assert abs(measure["growth_rate_per_s"][0]) < 0.1
    # Its RMS: a sine's, 1/√2 of the 1 N amplitude, 0.71 N, 3.4 JNDs of 3 N (within 2 %).
    assert measure["cycle_rms_n"][0] == pytest.approx(1.0 / np.sqrt(2), rel=0.02)
    assert measure["cycle_rms_over_jnd"][0] == pytest.approx(
        1.0 / np.sqrt(2) / (FORCE_JND_SHARE * 3.0), rel=0.02
    )


def test_a_slow_stable_decay_that_still_bounces_is_not_instability():
    # A light grip's contact: damping ratio about 0.03, its ring decaying at b/2m = 0.9 /s.
    # From three times the held penetration it still bounces (gaps of 50–80 ms) when a
    # 1 s hold ends: the old rule called that late chatter; the measure reads no hold
    # that short (under 2 s a steady cycle and a slow decay cannot be told apart).
    t = np.arange(2500) * PERIOD
    depth = np.where(t < 0.4, -0.001, PRESS_M + _ring(t, 0.4, 3 * PRESS_M, 0.9, hz=5.0))
    depth[t >= 1.5] -= (t[t >= 1.5] - 1.5) * 0.03
    new, old, measure = _verdicts(*_trace(depth, (0.5, 1.5)))
    assert old and not new and np.isnan(measure["unstable"][0])
    # Held for 3 s from seven times the penetration, it still bounces in the hold's settled
    # part (the old rule: late chatter again), and its envelope decays there at the
    # ring's rate: not unstable.
    t = np.arange(4000) * PERIOD
    depth = np.where(t < 0.4, -0.001, PRESS_M + _ring(t, 0.4, 7 * PRESS_M, 0.9, hz=5.0))
    depth[t >= 3.5] -= (t[t >= 3.5] - 3.5) * 0.03
    new, old, measure = _verdicts(*_trace(depth, (0.5, 3.5)))
    assert old and not new and measure["unstable"][0] == 0.0
    assert measure["airtime_share"][0] > AIRTIME_SHARE_MIN  # it does bounce ...
    # ... and decays: 0.9 /s (measured 0.900)
    assert measure["growth_rate_per_s"][0] == pytest.approx(-0.9, abs=0.2)


@pytest.mark.parametrize("hz", [5.0, 12.0, 30.0])
@pytest.mark.parametrize("decay_per_s", [-0.5, -0.2, 0.0, 0.3, 1.0])
def test_the_growth_rate_of_a_clean_ring_is_its_exponent(decay_per_s, hz):
    # A ring A e^(−σt) sin(2πft) on a held force over a 3 s hold: the log envelope's
    # slope is −σ, its amplitude at the end (the middle of the last 20 % less the
    # envelope's unread edge) A e^(−2.6σ).
    # Tolerances: 0.03 /s and 8 % (measured: at most 0.005 /s and 6.6 %, at 5 Hz, where
    # the high-pass and the envelope's bins are coarsest against the period).
    t = np.arange(3000) * PERIOD
    depth = PRESS_M + _ring(t, 0.0, 0.0002, decay_per_s, hz=hz)
    measure = stretch_stability(K * depth, depth, PERIOD)
    assert measure["growth_rate_per_s"] == pytest.approx(-decay_per_s, abs=0.03)
    # The interval holds the exponent (a clean ring: its coverage is the point).
    assert measure["growth_rate_low_per_s"] <= -decay_per_s <= measure["growth_rate_high_per_s"]
    assert measure["airtime_share"] == 0.0
    amplitude = 0.0002 * np.exp(-decay_per_s * 2.6)  # 2.4–2.8 s: the last 0.2 s unread
    assert measure["cycle_amplitude_m"] == pytest.approx(amplitude, rel=0.08)
    assert measure["cycle_amplitude_n"] == pytest.approx(K * amplitude, rel=0.08)
    assert measure["cycle_frequency_hz"] == pytest.approx(hz, abs=0.7)  # 1/1.5 s bins


def test_an_isolated_force_step_is_no_oscillation():
    # An odometry update during a hold steps the force by K·δM = 0.5 N and stays: the
    # high-pass turns it into a burst of about 0.2 s, which the median over the end's
    # bins reads as 1 % of the step when it lies before them (measured 6 mN), and as a
    # few percent of it when it falls inside them (measured 0.06 N): far under the
    # verdict's threshold either way.
    t = np.arange(3000) * PERIOD
    for at_s, most_n in ((2.0, 0.01), (2.7, 0.1)):
        depth = np.where(t < at_s, PRESS_M, PRESS_M + 0.0005)
        rows = stretch_stability_rows((K * depth)[None], depth[None], PERIOD)
        assert rows["cycle_amplitude_n"][0] < most_n
        (verdict,), _ = verdicts_from(rows)
        assert VERDICT_UNSTABLE[verdict] != 1.0, verdict


def _measure(growth, low, high, jnd, regularity, line=0.5, bouncing=0.0, force=3.0, res=0.01):
    """A one-stretch measure, as ``stretch_stability_rows`` gives it, for the table."""
    values = {
        "growth_rate_per_s": growth,
        "growth_rate_low_per_s": low,
        "growth_rate_high_per_s": high,
        "cycle_rms_over_jnd": jnd,
        "envelope_regularity": regularity,
        "line_share": line,
        "bouncing": bouncing,
        "growth_resolution_per_s": res,
        "mean_force_n": force,
    }
    return {k: np.array([v], dtype=float) for k, v in values.items()}


S = SUSTAINED_RESOLUTIONS * 0.01  # the band at the table's resolution of 0.01 /s


@pytest.mark.parametrize(
    "measure, expected",
    [
        (_measure(-0.30, -0.38, -0.22, 3.0, 0.95), "stable"),  # dies out, however large
        (_measure(-0.03, -0.05, -0.001, 3.0, 0.95), "stable"),  # slowly, but shown to
        (_measure(np.nan, np.nan, np.nan, 0.0, np.nan), "stable"),  # nothing oscillates
        (_measure(0.05, 0.001, 0.1, 0.1, 0.6), "unstable"),  # grows, however small
        (_measure(0.05, 0.001, 0.1, 3.0, 0.4), "undecided"),  # grows? a random envelope
        (_measure(0.0, -S, S, CYCLE_JND_MIN, 0.7), "limit_cycle"),  # at every threshold
        (_measure(0.0, -S - 0.01, S, 3.0, 0.95), "undecided"),  # not shown steady
        (_measure(0.0, -S - 0.01, S, 3.0, 0.95, res=0.02), "limit_cycle"),  # a coarser window
        (_measure(0.0, -S, S, CYCLE_JND_MIN - 0.01, 0.95), "undecided"),  # too small
        (_measure(0.0, -0.6, 0.6, 0.1, 0.2, bouncing=1.0), "limit_cycle"),  # bouncing
        (_measure(0.0, -0.6, 0.6, 3.0, 0.5), "forced"),  # a random envelope
        (_measure(0.0, -0.6, 0.6, 3.0, 0.5, line=0.95), "undecided"),  # a beat's lines
        (_measure(0.0, -0.6, 0.6, 3.0, 0.6), "undecided"),  # neither regular nor random
        (_measure(np.nan, np.nan, np.nan, np.nan, np.nan, force=np.nan), None),  # none
    ],
)
def test_the_verdict_follows_its_stated_thresholds(measure, expected):
    (verdict,), (reason,) = verdicts_from(measure)
    assert verdict == expected
    assert (reason is None) is (expected is None)


def test_a_trial_without_a_hold_is_assessed_over_its_settled_contact():
    # No hold in the script: the contact from 0.5 s after its make to 0.5 s before its
    # break. A sustained cycle there is seen; a trace without contact has no verdict.
    t = np.arange(4000) * PERIOD
    depth = np.where((t >= 0.4) & (t < 3.6), PRESS_M + _ring(t, 0.4, 0.0, 0.0, 20.0, 0.001), -1e-3)
    force, depth, _ = _trace(depth, (0.0, 0.0))
    none = np.zeros_like(force, dtype=bool)
    measure = stability(force, depth, none, PERIOD)
    assert measure["unstable"][0] == 1.0
    assert measure["cycle_frequency_hz"][0] == pytest.approx(20.0, abs=1.0)
    free = stability(np.zeros_like(force), np.full_like(depth, -0.01), none, PERIOD)
    assert all(np.isnan(free[name][0]) for name in (*STABILITY_MEASURES, "unstable"))


@pytest.mark.slow
@pytest.mark.parametrize("share, expected", [(0.8, False), (1.25, True)])
def test_mujoco_runs_either_side_of_the_exact_boundary_get_their_verdict(share, expected):
    # wall_press with the oracle and 1 µm odometry (no quantization), a medium grip
    # (4 N·s/m), 20 % under and 25 % over the exact boundary of its 1-DoF model (8.13
    # N/mm): the ring dies out at the rate the linear theory gives, or does not.
    from mhi_mujoco.analysis.sampled_data import growth_rate_per_s
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize
    from mhi_mujoco.loop.scenario import load_scenario
    from mhi_mujoco.studies.zwidth.sweep import exact_boundary_for, theory_for

    overrides = [
        "estimator.name=oracle",
        "sensing.odometry_quantum_m=1e-6",
        "operator.arm_damping_n_s_per_m=4",
        "operator.hold_s=3",
        "duration_s=6",
    ]
    base = load_scenario("wall_press", overrides)
    exact = exact_boundary_for(base)
    k = share * exact
    (row,) = summarize(
        simulate([load_scenario("wall_press", [*overrides, f"wall.stiffness_n_per_mm={k / 1e3}"])])
    )
    assert row["unstable"] is expected
    theory = theory_for(base)
    rate = growth_rate_per_s(
        float(theory.mass_kg), theory.coupled_damping_n_s_per_m, theory.haptic_period_s, k,
        hand_stiffness_n_per_m=theory.hand_stiffness_n_per_m,
    )  # fmt: skip
    if expected:  # the linear loop grows; the full model saturates into a bouncing cycle
        assert rate > 0 and row["growth_rate_per_s"] > GROWTH_RATE_MIN_PER_S
        assert row["airtime_share"] > AIRTIME_SHARE_MIN
    else:  # dies out at the linear rate, −0.66 /s: within 0.2 /s (measured −0.66)
        assert row["growth_rate_per_s"] == pytest.approx(float(rate), abs=0.2)


@pytest.mark.parametrize(
    "hold_s, growth_tolerance, amplitude_tolerance",
    # Measured over these sines: 0.045 /s and 6.4 % over 2 s, 0.007 /s and 1.5 % over 3 s.
    [(2.0, 0.05, 0.07), (3.0, 0.01, 0.02)],
)
def test_a_steady_cycle_reads_as_steady_over_the_shortest_hold(
    hold_s, growth_tolerance, amplitude_tolerance
):
    # The verdict's margin (−0.1 /s) must hold whatever the cycle's frequency and its
    # phase at the hold's edges: the reason a stretch under MIN_HOLD_S has no verdict.
    t = np.arange(round(hold_s / PERIOD)) * PERIOD
    for hz in (5.0, 7.0, 9.0, 12.0, 18.0, 30.0):
        for phase in np.linspace(0.0, np.pi, 5):
            depth = PRESS_M + 0.0002 * np.sin(2 * np.pi * hz * t + phase)
            measure = stretch_stability(K * depth, depth, PERIOD)
            assert abs(measure["growth_rate_per_s"]) < growth_tolerance, (hz, phase)
            assert measure["cycle_amplitude_m"] == pytest.approx(0.0002, rel=amplitude_tolerance), (
                hz,
                phase,
            )


# --- cases built to fool the threshold rule (growth ≥ −0.1 /s and an end amplitude of
# 10 % of the force, or 2 % airtime; tests/old_stability_rule.py): synthetic 3 s holds
# at 4 N, through the measure's own functions ---

HOLD_FORCE_N = 4.0


def _hold(oscillation_m, stiffness_n_per_m=K):
    """(force, depth, holding) of one trial that presses to HOLD_FORCE_N on a wall of
    ``stiffness_n_per_m``, holds from 0.5 to 3.5 s with the penetration oscillating by
    ``oscillation_m(t)`` [m] about its level, and lets go at 3.6 s; and the threshold
    rule's verdict on it."""
    t = np.arange(4000) * PERIOD
    depth = np.where(t < 0.4, -0.001, HOLD_FORCE_N / stiffness_n_per_m + oscillation_m(t))
    depth[t >= 3.6] = -0.001
    holding = (t >= 0.5) & (t < 3.5)
    force = stiffness_n_per_m * np.maximum(depth, 0.0)
    measure = stability(force[None], depth[None], holding[None], PERIOD)
    mean_force = force[2000:3500].mean()  # the settled part's, which the rule compared with
    old = threshold_unstable(
        measure["growth_rate_per_s"], measure["cycle_amplitude_n"], measure["airtime_share"],
        mean_force,
    )  # fmt: skip
    return measure, bool(old[0])


def _sine(peak_share, hz=18.0, growth_per_s=0.0, phase=0.0):
    """A sine of ``peak_share`` of the held force at the hold's end (3.5 s), growing at
    ``growth_per_s``, as a penetration on the K wall [m]."""
    amplitude = peak_share * HOLD_FORCE_N / K
    return lambda t: (
        amplitude * np.exp(growth_per_s * (t - 3.5)) * np.sin(2 * np.pi * hz * t + phase)
    )


@pytest.mark.parametrize(
    "peak_share, expected",
    # 3.5 % of the force (a peak-to-peak swing of one 7 % JND) is the threshold.
    [(0.03, "undecided"), (0.04, "limit_cycle"), (0.06, "limit_cycle"), (0.095, "limit_cycle")],
)
def test_a_sustained_cycle_under_a_tenth_of_the_force_is_not_stable(peak_share, expected):
    # The threshold rule called every sustained cycle under 10 % of the force stable,
    # although 10 % is above the force JND (7 %) and its amplitude a peak.
    measure, old = _hold(_sine(peak_share))
    assert not old
    assert measure["verdict"][0] == expected
    assert measure["unstable"][0] != 0.0
    # The RMS of a sine, peak/√2, against 7 % of 4 N (within 1 %: the settled part's
    # whole periods and its high-pass).
    jnd = peak_share / np.sqrt(2) / FORCE_JND_SHARE
    assert measure["cycle_rms_over_jnd"][0] == pytest.approx(jnd, rel=0.01)
    assert measure["cycle_rms_share"][0] == pytest.approx(peak_share / np.sqrt(2), rel=0.01)
    assert bool(jnd >= CYCLE_JND_MIN) is (expected == "limit_cycle")
    # Steady, and read as steady: within the interval's resolution of 0.
    band = SUSTAINED_RESOLUTIONS * 0.01  # the resolution over a 1.5 s settled part
    assert -band <= measure["growth_rate_low_per_s"][0] <= 0.0
    assert 0.0 <= measure["growth_rate_high_per_s"][0] <= band
    assert measure["envelope_regularity"][0] > 0.95  # a constant envelope: 1


@pytest.mark.parametrize("growth_per_s", [0.05, 0.1, 0.2])
def test_a_growing_oscillation_under_a_tenth_of_the_force_is_unstable(growth_per_s):
    # Growing, but still at 8 % of the force when the hold ends: the threshold rule
    # ignored the growth rate below CYCLE_FRACTION and called it stable.
    measure, old = _hold(_sine(0.08, growth_per_s=growth_per_s))
    assert not old
    assert measure["verdict"][0] == "unstable" and measure["unstable"][0] == 1.0
    # The interval holds the exponent and lies above 0 (measured: within 0.001 /s of
    # the exponent, ±0.011 /s wide).
    low, high = measure["growth_rate_low_per_s"][0], measure["growth_rate_high_per_s"][0]
    assert 0.0 < low <= growth_per_s <= high


def test_a_beat_gets_one_verdict_at_every_phase():
    # Two sines of 8 % of the force each, 18 and 18.5 Hz: their envelope beats every 2 s,
    # longer than the settled part (1.5 s). The threshold rule read its growth as
    # anything from −1.5 to +1.6 /s and called it unstable at some phases, stable at
    # others. The interval says what 1.5 s of a beat can support: nothing, at any phase.
    olds, verdicts = [], []
    for phase in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        beat = _sine(0.08, hz=18.0)
        other = _sine(0.08, hz=18.5, phase=phase)
        measure, old = _hold(lambda t, beat=beat, other=other: beat(t) + other(t))
        olds.append(old)
        verdicts.append(measure["verdict"][0])
        assert measure["growth_rate_low_per_s"][0] < 0.0 < measure["growth_rate_high_per_s"][0]
    assert 0 < sum(olds) < 8  # the old verdict hung on the phase
    assert set(verdicts) == {"undecided"}


@pytest.mark.parametrize("seed", range(4))
def test_white_noise_is_a_forced_response_not_instability(seed):
    # 40 µm of white noise on a 10 N/mm wall (0.4 N RMS, 10 % of the force): the
    # threshold rule saw an envelope that does not decay and is 10 % of the force, and
    # called it unstable. Its envelope is Rayleigh's: regularity about 0 (measured
    # −0.01 to 0.02), its growth rate about 0 with an interval of about ±0.13 /s.
    noise = np.random.default_rng(seed).normal(0.0, 40e-6, 4000)
    measure, old = _hold(lambda t: noise[: len(t)], stiffness_n_per_m=10_000.0)
    assert old
    assert measure["verdict"][0] == "forced" and measure["unstable"][0] == 0.0
    assert abs(measure["envelope_regularity"][0]) < 0.2  # Rayleigh: 0
    assert measure["growth_rate_low_per_s"][0] < 0.0 < measure["growth_rate_high_per_s"][0]


def _contact_loss(at_s, decay_per_s):
    """A 3 % ring at 18 Hz decaying at ``decay_per_s`` from the press, and at ``at_s`` a
    lift off the wall for 30 ms (a raised cosine of 214 ms, 4.2 mm deep against the
    4 mm held): 2 % of the settled part off the wall, the threshold rule's airtime."""
    width = 0.214

    def depth(t):
        ring = 0.03 * HOLD_FORCE_N / K * np.exp(-decay_per_s * np.maximum(t - 0.4, 0.0))
        lift = (t >= at_s) & (t < at_s + width)
        dip = 0.0042 * 0.5 * (1.0 - np.cos(2 * np.pi * (t - at_s) / width))
        return ring * np.sin(2 * np.pi * 18.0 * t) - np.where(lift, dip, 0.0)

    return depth


@pytest.mark.parametrize(
    "at_s, decay_per_s, expected",
    [
        (2.6, 0.3, "forced"),  # mid-way: an event, not a cycle
        # Late (0.3 s before the read part ends) the lift reads as growth, +4.5 /s
        # (+3.2 to +5.8): with an envelope as far from its trend as noise's, undecided.
        (3.0, 1.0, "undecided"),
    ],
)
def test_a_single_loss_of_contact_is_not_instability(at_s, decay_per_s, expected):
    # One 30 ms loss of contact in the settled part is exactly the threshold rule's 2 %
    # airtime, and the small ring around it does not decay fast (growth ≥ −0.5 /s):
    # it called that a bounce, unstable.
    measure, old = _hold(_contact_loss(at_s, decay_per_s))
    assert measure["airtime_share"][0] == pytest.approx(AIRTIME_SHARE_MIN, abs=0.001)
    assert old
    assert measure["verdict"][0] == expected and measure["unstable"][0] != 1.0
    assert measure["envelope_regularity"][0] < 0.5  # an event: far from any trend


def test_a_single_kick_mid_window_is_not_instability():
    # A 5 % ring from the press decaying at 3 /s, and at 2.75 s a kick (an odometry step,
    # a twitch) that rings at 30 % of the force and decays at 3 /s: the log envelope's
    # slope over the settled part reads +5.5 /s, and the threshold rule, which read
    # neither how far the envelope strays from its line nor its shape, called it unstable.
    def kicked(t):
        press = 0.05 * np.exp(-3.0 * np.maximum(t - 0.4, 0.0)) * np.sin(2 * np.pi * 18.0 * t)
        tau = np.maximum(t - 2.75, 0.0)
        kick = 0.3 * np.exp(-3.0 * tau) * np.sin(2 * np.pi * 18.0 * tau) * (t >= 2.75)
        return (press + kick) * HOLD_FORCE_N / K

    measure, old = _hold(kicked)
    assert old
    assert measure["verdict"][0] == "forced" and measure["unstable"][0] == 0.0
    assert measure["growth_rate_low_per_s"][0] < 0.0 < measure["growth_rate_high_per_s"][0]


# --- MuJoCo runs: wall_press either side of the full model's boundary, and a stable
# loop driven by odometry noise ---

EXACT = (
    "estimator.name=oracle",
    "sensing.odometry_quantum_m=1e-6",
    "operator.hold_s=3",
    "duration_s=6",
)


def _wall_press_rows(overrides, seeds=8):
    """summary.json's rows of wall_press with ``overrides``, seeds 0 to ``seeds`` − 1."""
    import dataclasses

    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize
    from mhi_mujoco.loop.scenario import load_scenario

    base = load_scenario("wall_press", list(overrides))
    return summarize(simulate([dataclasses.replace(base, seed=s) for s in range(seeds)]))


def _threshold_rule(row):
    """The threshold rule's verdict from a summary row (its mean force: the cycle's RMS
    over its share of the force)."""
    return bool(
        threshold_unstable(
            row["growth_rate_per_s"], row["cycle_amplitude_n"], row["airtime_share"],
            row["cycle_rms_n"] / row["cycle_rms_share"],
        )
    )  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize(
    "damping, boundary_n_per_mm",
    # The full model's boundary (wall_press, the oracle, 1 µm odometry, 3 s holds): a
    # logistic fit over seeds of scenarios/sweeps/zwidth_exact.toml's set-up.
    [(1.0, 2.219), (4.0, 8.246), (10.0, 20.33)],
)
@pytest.mark.parametrize("share", [0.97, 1.03])
def test_the_verdict_is_never_wrong_three_percent_from_the_boundary(
    damping, boundary_n_per_mm, share
):
    # The true growth there is only about ±0.42 /s per N/mm · 3 % of K: ±0.03 /s at
    # b = 1, ±0.1 at 4, ±0.26 at 10. Below: no trial unstable; above: none stable;
    # undecided is allowed. Measured (8 seeds): b = 1: 7 stable, 1 undecided below,
    # 8 unstable above; b = 4: 5 stable, 3 undecided / 4 unstable, 1 limit cycle, 3
    # undecided; b = 10: 7 stable, 1 undecided / 3 unstable, 5 limit cycles (bouncing).
    k = share * boundary_n_per_mm
    rows = _wall_press_rows(
        [*EXACT, f"operator.arm_damping_n_s_per_m={damping}", f"wall.stiffness_n_per_mm={k}"]
    )
    verdicts = [r["verdict"] for r in rows]
    if share < 1.0:
        assert not any(r["unstable"] is True for r in rows), verdicts
        assert verdicts.count("stable") >= 4, verdicts  # mostly decided (measured ≥ 5)
    else:
        assert not any(r["unstable"] is False for r in rows), verdicts
        assert verdicts.count("stable") == 0, verdicts
    if damping == 1.0 and share < 1.0:
        # The threshold rule called every one of these unstable (growth −0.02 to
        # −0.04 /s is above its −0.1 /s).
        assert all(_threshold_rule(r) for r in rows)


@pytest.mark.slow
def test_a_stable_loop_driven_by_odometry_noise_is_not_unstable():
    # Raw odometry at 2 N/mm, its heading quantum removed, 0.4 mm of odometry noise: the
    # force is driven by noise (0.8 N RMS per update), the loop is stable. The
    # threshold rule called 7 of 8 seeds unstable (growth −0.39 to +0.70 /s). Measured:
    # 8 of 8 forced, their envelopes' regularity −0.15 to 0.25.
    rows = _wall_press_rows(
        [
            "estimator.name=raw",
            "wall.stiffness_n_per_mm=2",
            "sensing.odometry_yaw_quantum_rad=1e-9",
            "sensing.odometry_noise_m=0.0004",
            "operator.hold_s=3",
            "duration_s=6",
        ]
    )
    assert sum(r["unstable"] is True for r in rows) <= 1, [r["verdict"] for r in rows]
    assert sum(_threshold_rule(r) for r in rows) >= 4


@pytest.mark.slow
def test_the_verdict_near_the_boundary_does_not_hang_on_the_physics_step():
    # K = 8.0 N/mm at b = 4, 3 % under the boundary, at the physics step TH and TH/4:
    # the growth reads −0.05 to −0.07 /s at TH and −0.13 to −0.15 at TH/4 (measured),
    # on either side of the threshold rule's −0.1 /s, which flipped from unstable to
    # stable. The interval holds both readings on the side they support.
    base = [*EXACT, "operator.arm_damping_n_s_per_m=4", "wall.stiffness_n_per_mm=8.0"]
    coarse = _wall_press_rows(base, seeds=2)
    fine = _wall_press_rows([*base, "timing.physics_timestep_s=0.00025"], seeds=2)
    assert [_threshold_rule(r) for r in coarse] != [_threshold_rule(r) for r in fine]
    assert not any(r["unstable"] is True for r in (*coarse, *fine))
