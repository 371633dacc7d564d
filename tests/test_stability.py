"""The stability measure of ``metrics`` and the verdict derived from it, on cases built to
fool a stability test, and on MuJoCo runs on either side of the exact boundary."""

import numpy as np
import pytest
from old_stability_rule import old_unstable

from mhi_mujoco.loop.metrics import (
    AIRTIME_SHARE_MIN,
    BOUNCE_GROWTH_MIN_PER_S,
    CYCLE_FRACTION,
    GROWTH_RATE_MIN_PER_S,
    STABILITY_MEASURES,
    stability,
    stretch_stability,
    unstable_from,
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
    """(new verdict, old verdict) of one trial."""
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


def test_a_sustained_cycle_after_a_larger_ring_is_instability():
    # A tap's 2.5 mm ring dies out (3 /s) onto a 1 mm limit cycle, 33 % of the force: the
    # old rule compared the hold's end with its start, not with zero, and called it stable.
    t = np.arange(4000) * PERIOD
    ring = _ring(t, 0.4, 0.0025, 3.0, floor_m=0.001)
    depth = np.where(t < 0.4, -0.001, PRESS_M + ring)
    depth[t >= 3.5] = -0.001
    new, old, measure = _verdicts(*_trace(depth, (0.5, 3.5)))
    assert new and not old
    # The cycle is read where the ring has gone: 1 N (33 % of 3 N) at 12 Hz, no growth.
    assert measure["cycle_amplitude_n"][0] == pytest.approx(1.0, rel=0.1)
    assert measure["cycle_amplitude_m"][0] == pytest.approx(0.001, rel=0.1)
    assert measure["cycle_frequency_hz"][0] == pytest.approx(12.0, abs=1.0)
    assert abs(measure["growth_rate_per_s"][0]) < 0.1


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
        measure = stretch_stability(K * depth, depth, PERIOD)
        assert measure["cycle_amplitude_n"] < most_n
        assert not unstable_from(**{k: measure[k] for k in _INPUTS})


_INPUTS = ("growth_rate_per_s", "cycle_amplitude_n", "airtime_share", "mean_force_n")


@pytest.mark.parametrize(
    "growth, amplitude, airtime, expected",
    [
        (0.0, 0.31, 0.0, True),  # a sustained cycle just over CYCLE_FRACTION of 3 N
        (0.0, 0.29, 0.0, False),  # ... just under it
        (GROWTH_RATE_MIN_PER_S + 0.01, 1.0, 0.0, True),  # barely dying out: sustained
        (GROWTH_RATE_MIN_PER_S - 0.01, 1.0, 0.0, False),  # dying out
        (0.0, 0.01, AIRTIME_SHARE_MIN, True),  # small in force but bouncing
        (BOUNCE_GROWTH_MIN_PER_S + 0.01, 1.0, 0.5, True),  # a saturated bounce wanders
        (BOUNCE_GROWTH_MIN_PER_S - 0.01, 1.0, 0.5, False),  # bouncing, but dying out
        (np.nan, np.nan, np.nan, False),  # nothing assessed
    ],
)
def test_the_verdict_follows_its_stated_thresholds(growth, amplitude, airtime, expected):
    assert CYCLE_FRACTION == 0.1  # the table above is written for it
    assert bool(unstable_from(growth, amplitude, airtime, 3.0)) is expected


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
