"""The contact filter, chatter and the passivity observer of ``metrics``."""

import itertools

import numpy as np
import pytest

from mhi_mujoco.loop.metrics import METRIC_NAMES, StreamingMetrics
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.signals.contact import contact_breaks, contact_episodes, steady_contact
from mhi_mujoco.signals.energy import applied_force, device_force, non_passive, wall_energy
from mhi_mujoco.signals.vibration import (
    HIGH_BAND_HZ,
    VIBRATION_BAND_HZ,
    band_weight,
    contact_ripple,
    vibration_contact_rms,
    vibration_measures,
    vibration_rms_bands,
)

PERIOD = 0.001  # 1 kHz haptic loop
T = np.arange(3000) * PERIOD  # a 3 s trace
RISE_S, TOP_N = 0.3, 4.0
SLOPE = TOP_N / RISE_S  # the linear ramp's slope, 13.3 N/s
BANDS = (VIBRATION_BAND_HZ, HIGH_BAND_HZ)


def contact_force(rise: str) -> np.ndarray:
    """No force for 0.5 s, a 0.3 s rise to 4 N, then 4 N: a ripple-free contact, (1, T)."""
    u = np.clip((T - 0.5) / RISE_S, 0.0, 1.0)
    shape = u if rise == "linear" else (1.0 - np.cos(np.pi * u)) / 2.0  # raised cosine
    return (TOP_N * shape)[None]


def ripple_scores(force: np.ndarray) -> list[float]:
    """20–500 Hz, 100–500 Hz and felt vibration of one trial [N]."""
    flat, high = vibration_rms_bands(force, PERIOD, BANDS)
    felt = felt_vibration(force, PERIOD, AnnoyanceCfg())
    return [float(flat[0]), float(high[0]), float(felt[0])]


def test_a_smoothly_rising_contact_force_has_no_vibration():
    # The make of contact is a deliberate force change: filtered over the whole trace
    # this force scored 21.8 mN in 20–500 Hz and 4.4 mN above 100 Hz. Filtered per
    # contact (measured: 0.27, 0.004 and 0.003 mN) nothing of it is near 1 mN.
    for score in ripple_scores(contact_force("smooth")):
        assert score < 1e-3


def test_a_linear_ramp_scores_what_its_top_corner_holds():
    # The ramp's top corner is a slope change s, whose spectrum is s/(2πf)²: the band
    # above f_low holds ∫_{|f|>f_low} s²/(2πf)⁴ df = s²/(24 π⁴ f_low³) [N²·s] (both
    # sides of the spectrum), spread here over the steady contact. That is ~2 mN in
    # 20–500 Hz: no linear band filter can score a linear ramp's corner under 1 mN,
    # the measure must give this much and no more (the old whole-trace filter: 21.8).
    force = contact_force("linear")
    steady_s = steady_contact(force > 0, 50).sum() * PERIOD

    def corner_rms(f_low: float) -> float:
        return np.sqrt(SLOPE**2 / (24 * np.pi**4 * f_low**3) / steady_s)

    flat, high, felt = ripple_scores(force)
    assert corner_rms(20.0) == pytest.approx(1.99e-3, rel=0.01)
    # 15 %: the corner's reflection 0.3 s before the contact adds its tail.
    assert flat == pytest.approx(corner_rms(20.0), rel=0.15)  # measured: 1.98 mN
    assert high == pytest.approx(corner_rms(100.0), rel=0.15)  # 0.19 against 0.18 mN
    assert high < 1e-3 and felt < 1e-3


@pytest.mark.parametrize("rise", ["linear", "smooth"])
def test_a_sine_on_the_contact_force_scores_its_rms(rise):
    # 50 mN at 250 Hz during contact (from where the force exceeds its amplitude, so
    # that contact does not break): RMS 35.36 mN in both bands, and felt at its full
    # weight (250 Hz is the detector's best frequency). Measured: 35.42 and 35.36 mN.
    force = contact_force(rise)
    force = force + np.where(force > 0.05, 0.05 * np.sin(2 * np.pi * 250.0 * T), 0.0)
    for score in ripple_scores(force):
        assert score == pytest.approx(0.05 / np.sqrt(2), rel=0.02)


def test_one_contact_feels_nothing_of_another():
    # A first contact buzzing at 250 Hz, a gap, a second one with a 120 Hz ripple: the
    # second's filtered ripple is the same with or without the first, and no tick
    # outside contact gets any.
    first = (T > 0.2) & (T < 1.2)
    second = (T > 1.5) & (T < 2.8)
    buzz = np.where(first, 2.0 + 0.3 * np.sin(2 * np.pi * 250.0 * T), 0.0)
    ripple = np.where(second, 3.0 + 0.05 * np.sin(2 * np.pi * 120.0 * T), 0.0)
    both, alone = contact_ripple(
        np.stack([buzz + ripple, ripple]), PERIOD, [band_weight(VIBRATION_BAND_HZ)]
    )[0]
    np.testing.assert_allclose(both[second], alone[second], rtol=0, atol=1e-12)
    assert not both[~(first | second)].any()
    assert np.abs(both[first]).max() > 0.2  # the first contact's buzz is there


def test_a_weighting_that_passes_0_hz_is_refused():
    with pytest.raises(ValueError, match="0 Hz"):
        contact_ripple(np.ones((1, 10)), PERIOD, [lambda f: np.ones_like(f)])
    with pytest.raises(ValueError, match=r"band = \(0\.0, 500\.0\)"):
        band_weight((0.0, 500.0))


@pytest.mark.parametrize(
    ("contact", "breaks"),
    [
        ([0, 1, 1, 0, 1, 0], 2),
        ([1, 1, 1], 0),  # still in contact at the end: no break
        ([0, 0, 0], 0),
        ([1, 0, 1, 1], 1),
    ],
)
def test_breaks_count_contacts_that_end(contact, breaks):
    assert contact_breaks(np.array([contact], dtype=bool))[0] == breaks


def test_episodes_merge_gaps_shorter_than_the_chatter_gap():
    contact = np.array([[0, 1, 0, 0, 1, 0, 0, 0, 1, 0]], dtype=bool)
    # gap_ticks = 3: the 2-tick gap is chatter, the 3-tick gap a release; the ticks
    # before the first and after the last contact stay outside.
    np.testing.assert_array_equal(contact_episodes(contact, 3)[0], [0, 1, 1, 1, 1, 0, 0, 0, 1, 0])


def test_contact_vibration_counts_a_bounce_that_steady_contact_leaves_out():
    # 4 N from 0.5 s to 2.5 s with one 10 ms bounce to 0 at 1.5 s. Steady contact
    # drops the bounce's edges; the episode keeps it. Its band energy is that of a
    # 10-sample dip of 4 N, |X(f)| = A·TH·|sin(10 π f TH) / sin(π f TH)| (the sampled
    # rectangle's spectrum), over 20–500 Hz on both sides, spread over the 2 s episode.
    force = np.where((T >= 0.5) & (T < 2.5), TOP_N, 0.0)
    force[1500:1510] = 0.0
    f = np.linspace(20.0, 500.0, 200_001)
    spectrum = TOP_N * PERIOD * np.sin(10 * np.pi * f * PERIOD) / np.sin(np.pi * f * PERIOD)
    energy = 2 * np.trapezoid(spectrum**2, f)  # [N²·s]
    episode = vibration_contact_rms(force[None], PERIOD)[0]
    assert episode == pytest.approx(np.sqrt(energy / 2.0), rel=0.02)
    steady = vibration_rms_bands(force[None], PERIOD, (VIBRATION_BAND_HZ,))[0][0]
    assert steady < 1e-3  # constant force between the edges
    # a gap as long as the chatter gap (0.1 s) separates two episodes: each constant
    force[1500:1600] = 0.0
    assert vibration_contact_rms(force[None], PERIOD)[0] == pytest.approx(0.0, abs=1e-9)


def _episodes_by_scan(contact: np.ndarray, gap_ticks: int) -> np.ndarray:
    """Episodes by their definition, tick by tick: a gap tick belongs to one when the
    gap it lies in (between two contact ticks) has fewer than ``gap_ticks`` ticks."""
    out = contact.copy()
    for row, ticks in zip(out, contact, strict=True):
        hits = np.flatnonzero(ticks)
        for before, after in itertools.pairwise(hits):
            if 0 < after - before - 1 < gap_ticks:
                row[before + 1 : after] = True
    return out


@pytest.mark.parametrize("gap_ticks", [0, 1, 3, 20])
def test_episodes_are_their_definition_on_random_contact(gap_ticks):
    rng = np.random.default_rng(gap_ticks)
    for _ in range(50):
        shape = (int(rng.integers(1, 5)), int(rng.integers(1, 80)))
        contact = rng.random(shape) < rng.random()
        expected = _episodes_by_scan(contact, gap_ticks)
        np.testing.assert_array_equal(contact_episodes(contact, gap_ticks), expected)


def _chattering_batch() -> np.ndarray:
    """Five trials: steady contact with ripple, one with bounces shorter than the
    chatter gap, one with a long release, one without contact, one in contact at the
    ends, (5, T) [N]."""
    rng = np.random.default_rng(7)
    base = np.where((T >= 0.5) & (T < 2.5), TOP_N, 0.0)
    force = np.tile(base, (5, 1)) * (1.0 + 0.01 * rng.standard_normal((5, T.size)))
    force[1, 1500:1510] = force[1, 1700:1705] = 0.0  # chatter
    force[2, 1500:1700] = 0.0  # a release: two episodes
    force[3] = 0.0
    force[4] = TOP_N + 0.02 * np.sin(2 * np.pi * 150 * T)
    return force


@pytest.mark.parametrize("workers", [1, 2])
def test_the_three_vibration_measures_at_once_are_each_one_to_the_bit(workers):
    force = _chattering_batch()
    flat, high = vibration_rms_bands(force, PERIOD, BANDS)
    contact = vibration_contact_rms(force, PERIOD)
    together = vibration_measures(force, PERIOD, workers=workers)
    for alone, shared in zip((flat, high, contact), together, strict=True):
        np.testing.assert_array_equal(shared, alone)  # NaN where alone is NaN
    assert np.isnan(together[2][3]) and together[2][1] > together[0][1]  # the bounces


def test_no_contact_means_no_contact_vibration_value():
    assert np.isnan(vibration_contact_rms(np.zeros((1, 1000)), PERIOD)[0])


# --- the passivity observer ---

STROKE_M, SPRING_N_PER_M = 0.005, 500.0  # 5 mm into a 0.5 N/mm wall and back, in 1 s
STROKE_T = np.arange(1001) * PERIOD


def stroke() -> tuple[np.ndarray, np.ndarray]:
    """The hand's position x = A sin²(π t), (1, T, 3), and velocity, along the normal."""
    x = np.zeros((1, STROKE_T.size, 3))
    v = np.zeros_like(x)
    x[0, :, 0] = STROKE_M * np.sin(np.pi * STROKE_T) ** 2
    v[0, :, 0] = STROKE_M * np.pi * np.sin(2 * np.pi * STROKE_T)
    return x, v


def test_energy_is_the_held_forces_work_from_zero():
    force = np.array([[[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [5.0, 0.0, 0.0]]])
    position = np.array([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.3, 7.0, 0.0]]])
    # F(0) over the first step, F(1) over the second; F(2) has no motion after it yet.
    np.testing.assert_allclose(wall_energy(force, position)[0], [0.0, 0.1, 0.5])


def test_a_sampled_spring_gives_back_only_its_hold_leak():
    # F = −K x held over each tick: ΣF(j)Δx(j) = −K/2 [x²] + K/2 ΣΔx² (Colgate and
    # Schenkel 1997), so from x = 0 back to x = 0 the observer ends at the zero-order
    # hold's leak, its maximum, tens of micro-joules: not unstable.
    x, _ = stroke()
    energy = wall_energy(-SPRING_N_PER_M * x, x)[0]
    leak = SPRING_N_PER_M / 2 * (np.diff(x[0, :, 0]) ** 2).sum()
    assert energy[-1] == pytest.approx(leak, rel=1e-9)
    assert energy.max() == pytest.approx(leak, rel=1e-9) and leak < 5e-5
    assert energy[len(energy) // 2] < -0.9 * SPRING_N_PER_M / 2 * STROKE_M**2  # stored
    assert not non_passive(np.array([energy.max()]))[0]


def test_a_force_that_pushes_along_the_motion_is_flagged():
    # F = +c v: negative damping, an active wall by construction; it gives the hand
    # c ∫v² dt = c (π A)²/2 over the stroke.
    x, v = stroke()
    c = 20.0  # [N·s/m]
    energy = wall_energy(c * v, x)[0]
    assert energy[-1] == pytest.approx(c * (np.pi * STROKE_M) ** 2 / 2, rel=1e-3)
    assert (np.diff(energy) >= 0).all()
    assert non_passive(np.array([energy.max()]))[0]
    assert not non_passive(np.array([energy.max()]), threshold_j=1.0)[0]


def test_the_applied_force_is_the_command_turned_by_the_true_heading():
    force = np.array([[[1.0, 0.0, 0.5]]])
    command = device_force(force, np.array([[np.pi / 2]]))  # the controller's ψ̂
    np.testing.assert_allclose(command, [[[0.0, -1.0, 0.5]]], atol=1e-15)
    turned = applied_force(command, np.array([[np.pi / 2 + 0.1]]))  # ψ = ψ̂ + 0.1 rad
    np.testing.assert_allclose(turned, [[[np.cos(0.1), np.sin(0.1), 0.5]]], atol=1e-15)


# --- the streaming reduction, fed synthetic ticks ---


@pytest.mark.slow
def test_streaming_metrics_reduce_chatter_and_energy_as_the_pure_functions():
    scenario = load_scenario("wall_slide")
    nticks, yaw = 2000, 0.3
    t = np.arange(nticks) * PERIOD
    normal = np.array([[1.0, 0.0, 0.0]] * 2)
    # Trial 0 presses a 0.5 N/mm wall from 0.5 s on, bouncing 0.5 mm out of it three
    # times (the held force pushes it out at full depth, it comes back unopposed: an
    # active wall) and still in contact at the end; trial 1 never touches it.
    depth = np.zeros((2, nticks))
    depth[0] = np.clip(0.004 * np.sin(np.pi * (t - 0.5) / 3.0), 0.0, None) * (t > 0.5)
    ee = np.zeros((2, nticks, 3))
    ee[:, :, 0] = np.where(t < 0.5, -0.01 * (0.5 - t), depth)  # along the normal
    for start in (800, 1100, 1400):
        depth[0, start : start + 20] = 0.0
        ee[0, start : start + 20, 0] = -0.0005
    ee[..., 1] = 0.1 * t  # sliding along the wall
    push = SPRING_N_PER_M * depth  # |F| [N]
    world = -push[..., None] * normal[:, None]  # F = −|F| n, (2, T, 3)
    heading = np.full((2, nticks), yaw)  # ψ̂ = ψ: the command turns back exactly
    command = device_force(world, heading)
    pose = np.zeros((2, nticks, 3))
    pose[..., 2] = yaw

    reducer = StreamingMetrics([scenario, scenario], nticks, np.zeros((2, 3)), normal)
    for k in range(nticks):
        reducer.update(
            k, ee[:, k], ee[:, k], pose[:, k], depth[:, k], push[:, k], device_force=command[:, k]
        )
    rows = reducer.finish()
    assert list(rows[0]) == list(METRIC_NAMES)
    assert rows[0]["contact_breaks"] == 3.0
    assert rows[0]["contact_breaks_per_s"] == pytest.approx(3.0 / 2.0)
    expected = wall_energy(world, ee).max(axis=1)  # the world force over the hand's motion
    assert rows[0]["wall_energy_max_j"] == pytest.approx(expected[0], rel=1e-9)
    assert rows[0]["non_passive"] is True and expected[0] > 1e-3
    assert rows[0]["vibration_contact_rms_n"] == pytest.approx(
        vibration_contact_rms(push, PERIOD)[0], rel=1e-12
    )
    assert rows[1]["contact_breaks"] == 0.0 and rows[1]["vibration_contact_rms_n"] is None
    assert rows[1]["wall_energy_max_j"] == 0.0 and rows[1]["non_passive"] is False


def test_without_the_device_force_the_observer_has_no_value():
    scenario = load_scenario("wall_slide")
    reducer = StreamingMetrics([scenario], 10, np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]))
    zeros = np.zeros((1, 3))
    for k in range(10):
        reducer.update(k, zeros, zeros, zeros, np.zeros(1), np.ones(1))
    (row,) = reducer.finish()
    assert row["wall_energy_max_j"] is None and row["non_passive"] is None
    assert row["contact_breaks"] == 0.0


# --- the unstable flag on MuJoCo runs (the measure itself: tests/test_stability.py) ---


@pytest.mark.slow
@pytest.mark.parametrize(
    "overrides, expected",
    [
        # 16 N/mm held by a light grip (1 N·s/m): 2b/TH = 2 N/mm, eight times over.
        (["wall.stiffness_n_per_mm=16", "operator.arm_damping_n_s_per_m=1"], True),
        # 0.5 N/mm held firmly (10 N·s/m): well inside the exact boundary (20 N/mm).
        (["wall.stiffness_n_per_mm=0.5"], False),
    ],
)
def test_the_tap_is_unstable_on_a_wall_too_stiff_for_the_grip(overrides, expected):
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize

    # The oracle: the platform's odometry and its quantization limit cycle left out.
    (row,) = summarize(simulate([load_scenario("wall_tap", ["estimator.name=oracle", *overrides])]))
    assert row["unstable"] is expected
    assert (row["growth_rate_per_s"] >= -0.1) is expected
    assert (row["contact_breaks"] > 3) is expected


def test_every_hold_of_the_script_holds():
    from mhi_mujoco.signals.stability import holding

    phase = np.array([[0, 1, 2, 3, 2, -1]])
    names = ("approach", "press", "hold", "release", "done")
    np.testing.assert_array_equal(holding(phase, names), [[0, 0, 1, 0, 1, 0]])
    assert not holding(np.array([[0, 0, 1, -1]]), ("walk", "done")).any()
