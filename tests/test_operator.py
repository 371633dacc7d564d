import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.operators.hand import OperatorCfg, ScriptedOperator

NORMAL = np.array([[1.0, 0.0, 0.0]])
START = np.zeros((1, 3))
DISTANCE = np.array([0.03])  # wall 3 cm ahead
WALL_K = np.array([500.0])  # 0.5 N/mm


def make(cfg: OperatorCfg, seed: int = 0) -> ScriptedOperator:
    return ScriptedOperator([cfg], NORMAL, START, DISTANCE, WALL_K, np.array([seed]))


def phase(op: ScriptedOperator) -> str:
    return op.phases[op.phase[0]]


def test_approach_moves_along_the_normal_until_the_wall():
    op = make(OperatorCfg(variability=0.0, approach_speed_m_per_s=0.1))
    reference, velocity = op.update(0.2)
    np.testing.assert_allclose(reference, [[0.02, 0.0, 0.0]])
    np.testing.assert_allclose(velocity, [[0.1, 0.0, 0.0]])
    assert phase(op) == "approach"
    reference, _ = op.update(0.31)  # 3 cm at 0.1 m/s: the wall is reached at 0.3 s
    assert phase(op) == "press"
    assert reference[0, 0] == pytest.approx(0.03 + 0.01 * 0.02)


def test_press_goes_to_the_static_depth_of_the_target_force():
    cfg = OperatorCfg(
        variability=0.0,
        approach_speed_m_per_s=0.1,
        press_speed_m_per_s=0.02,
        press_force_n=4.0,
        arm_stiffness_n_per_m=400.0,
    )
    op = make(cfg)
    # Wall and arm springs in series: 4 N × (1/500 + 1/400) m/N = 18 mm beyond the wall.
    depth = 4.0 * (1 / 500 + 1 / 400)
    t_hold = 0.3 + depth / 0.02
    op.update(t_hold - 1e-6)
    assert phase(op) == "press"
    reference, _ = op.update(t_hold + 1e-6)
    assert phase(op) == "hold"
    assert reference[0, 0] == pytest.approx(0.03 + depth, abs=1e-9)


def test_phases_run_in_order_and_end_in_done():
    cfg = OperatorCfg(variability=0.0, hold_s=0.2, slide_s=0.3, release_s=0.1)
    op = make(cfg)
    seen = []
    for t in np.arange(0.0, 5.0, 0.001):
        _, velocity = op.update(float(t))
        if not seen or seen[-1] != phase(op):
            seen.append(phase(op))
        if phase(op) == "slide":
            # The slide runs along the tangent, perpendicular to the normal.
            assert velocity[0] @ NORMAL[0] == pytest.approx(0.0)
            assert np.linalg.norm(velocity[0]) == pytest.approx(cfg.slide_speed_m_per_s)
    assert seen == ["approach", "press", "hold", "slide", "release", "done"]


def test_reference_is_continuous_across_phase_changes():
    op = make(OperatorCfg(variability=0.0))
    times = np.arange(0.0, 4.0, 0.001)
    reference = np.array([op.update(float(t))[0][0] for t in times])
    steps = np.linalg.norm(np.diff(reference, axis=0), axis=1)
    assert steps.max() <= 0.15 * 0.001 + 1e-12  # never faster than the fastest phase


def test_script_is_open_loop_and_seeded():
    cfg = OperatorCfg(variability=0.2)
    a, b, c = make(cfg, 1), make(cfg, 1), make(cfg, 2)
    np.testing.assert_array_equal(a.velocity, b.velocity)
    np.testing.assert_array_equal(a.duration, b.duration)
    assert not np.array_equal(a.velocity, c.velocity)
    speeds = np.linalg.norm(a.velocity[0, :-1], axis=1)
    nominal = np.array(
        [
            cfg.approach_speed_m_per_s,
            cfg.press_speed_m_per_s,
            0.0,
            cfg.slide_speed_m_per_s,
            cfg.approach_speed_m_per_s,
        ]
    )
    assert np.all(np.abs(speeds - nominal) <= 0.2 * nominal + 1e-12)


def test_taps_go_in_dwell_out_past_the_gap_and_back():
    cfg = OperatorCfg(
        phases=("approach", "tap"),
        variability=0.0,
        approach_speed_m_per_s=0.1,
        press_force_n=4.0,
        arm_stiffness_n_per_m=400.0,
        tap_count=2,
        tap_dwell_s=0.1,
        tap_gap_m=0.01,
    )
    op = make(cfg)
    assert op.phases == ("approach", *("tap_in", "tap_dwell", "tap_out", "tap_back") * 2, "done")
    depth = 4.0 * (1 / 500 + 1 / 400)  # 18 mm, as for press
    t_in = 0.3 + depth / 0.1  # the surface at 0.3 s, then in at the approach speed
    reference, _ = op.update(t_in + 0.05)
    assert phase(op) == "tap_dwell"
    assert reference[0, 0] == pytest.approx(0.03 + depth, abs=1e-9)
    t_out = t_in + 0.1 + (depth + 0.01) / 0.1
    reference, velocity = op.update(t_out - 1e-6)
    assert phase(op) == "tap_out" and velocity[0, 0] == pytest.approx(-0.1)
    assert reference[0, 0] == pytest.approx(0.03 - 0.01, abs=1e-6)  # the gap off the wall
    reference, _ = op.update(t_out + 0.01 / 0.1 + 1e-6)
    assert phase(op) == "tap_in"  # the second tap starts at the surface
    assert reference[0, 0] == pytest.approx(0.03, abs=1e-6)
    end = 0.3 + 2 * (2 * depth / 0.1 + 0.1 + 2 * 0.01 / 0.1)
    reference, velocity = op.update(end + 0.5)
    assert phase(op) == "done" and reference[0, 0] == pytest.approx(0.03, abs=1e-6)


def test_tap_jitter_leaves_the_other_phases_draws_alone():
    # Adding ``tap`` to the phases drew its jitter after the others, so the first six
    # phases' speeds and the force are what they were before taps existed.
    cfg = OperatorCfg(variability=0.3)
    op = make(cfg, 5)
    rng = np.random.default_rng([5, 0])
    jitter = 1.0 + 0.3 * rng.uniform(-1, 1, 6)
    assert np.linalg.norm(op.velocity[0, 0]) == pytest.approx(0.05 * jitter[0])


def test_trials_of_one_batch_share_the_tap_count():
    cfgs = [OperatorCfg(phases=("tap",), tap_count=2), OperatorCfg(phases=("tap",), tap_count=3)]
    with pytest.raises(ScenarioError, match="tap_count"):
        ScriptedOperator(
            cfgs, np.repeat(NORMAL, 2, 0), np.zeros((2, 3)), np.repeat(DISTANCE, 2),
            np.repeat(WALL_K, 2), np.array([0, 1]),
        )  # fmt: skip
