"""Injected sensor faults and the safety behaviour they must set off."""

import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.sensing.faults import FaultsCfg, SafetyCfg, stale_gain

EXACT = [
    "sensing.odometry_quantum_m=1e-9",
    "sensing.odometry_yaw_quantum_rad=1e-9",
    "sensing.encoder_quantum_m=1e-9",
]


@pytest.fixture(scope="module")
def faulty():
    return simulate([load_scenario("faults")])


def test_stale_gain_is_one_then_ramps_to_zero():
    cfg = SafetyCfg(stale_odometry_s=0.05, stale_ramp_s=0.05)
    np.testing.assert_allclose(
        stale_gain(np.array([0.0, 0.05, 0.075, 0.1, 1.0]), cfg), [1.0, 1.0, 0.5, 0.0, 0.0]
    )


def test_dropped_samples_leave_the_held_odometry_unchanged():
    trace = simulate(
        [load_scenario("wall_slide", ["duration_s=2.0", "faults.odometry_dropout_probability=0.5"])]
    )
    dropped = trace.fault_plan.dropped[0]
    samples = trace.odometry[0, ::10]  # held value right after each sample
    assert dropped.sum() > 50
    for j in np.flatnonzero(dropped):
        np.testing.assert_array_equal(samples[j], samples[j - 1])


@pytest.mark.slow
def test_stale_odometry_fades_the_force_to_zero_during_an_outage(faulty):
    scenario = faulty.scenarios[0]
    start, end = scenario.faults.odometry_outage_s
    t = faulty.time_s
    force = np.linalg.norm(faulty.force[0], axis=1)
    safety = scenario.safety
    faded = (t > start + safety.stale_odometry_s + safety.stale_ramp_s + 0.02) & (t < end)
    assert faded.any() and np.all(force[faded] == 0.0)
    assert np.all(faulty.safety_gain[0, faded] == 0.0)
    # Before the outage the odometry was fresh and the force was there.
    before = (t > start - 0.2) & (t < start)
    assert np.all(faulty.safety_gain[0, before] == 1.0) and force[before].min() > 1.0
    # The fade is gradual: the gain never drops by more than one tick's worth of ramp.
    step = scenario.timing.haptic_period_s / safety.stale_ramp_s
    assert np.diff(faulty.safety_gain[0]).min() >= -step - 1e-9


def test_the_force_never_exceeds_the_device_limit(faulty):
    limit = faulty.scenarios[0].wall.force_limit_n
    assert np.linalg.norm(faulty.force[0], axis=1).max() <= limit + 1e-12


def test_a_spike_cannot_step_the_force_beyond_the_slew_limit(faulty):
    scenario = faulty.scenarios[0]
    max_step = scenario.safety.force_slew_n_per_s * scenario.timing.haptic_period_s
    force = np.linalg.norm(faulty.force[0], axis=1)
    in_contact = [tick for tick, _, _ in faulty.fault_plan.spikes if force[tick - 1] > 0.5]
    assert in_contact, "the scenario must put a spike into contact"
    # Unlimited, a 4 mm spike at 0.8 N/mm would step the force by about 3.2 N.
    assert scenario.wall.stiffness_n_per_m * scenario.faults.encoder_spike_m > 2 * max_step
    assert np.abs(np.diff(force)).max() <= max_step + 1e-12
    for tick in in_contact:
        jump = np.linalg.norm(faulty.arm_measured[0, tick] - faulty.arm_measured[0, tick - 1])
        assert jump > 0.5 * scenario.faults.encoder_spike_m  # the spike did reach the reading


def test_delayed_odometry_reports_the_pose_of_the_delay_ago():
    trace = simulate(
        [load_scenario("wall_slide", ["duration_s=2.0", "faults.odometry_delay_s=0.02", *EXACT])]
    )
    # At sample j (tick 10 j) the odometry is the true pose of tick 10 j − 20.
    for tick in range(100, 2000, 130):
        sample_tick = tick - tick % 10
        np.testing.assert_allclose(
            trace.odometry[0, tick, :2], trace.platform_true[0, sample_tick - 20, :2], atol=1e-8
        )
    assert trace.odometry_age[0].max() == pytest.approx(0.02 + 0.009, abs=1e-9)


@pytest.mark.slow
def test_wheel_slip_shifts_the_odometry_by_the_slip():
    trace = simulate(
        [
            load_scenario(
                "wall_slide",
                [
                    "duration_s=4.0",
                    "faults.wheel_slip_rate_per_s=2",
                    "faults.wheel_slip_m=0.005",
                    *EXACT,
                ],
            )
        ]
    )
    offset = np.linalg.norm(trace.odometry[0, ::10, :2] - trace.platform_true[0, ::10, :2], axis=1)
    jumps = np.abs(np.diff(offset))
    assert np.count_nonzero(jumps > 0.004) >= 2  # jumps of about one slip
    np.testing.assert_allclose(
        trace.fault_plan.slip[0, -1, :2],
        (trace.odometry[0, -10] - trace.platform_true[0, -10])[:2],
        atol=1e-8,
    )


def test_healthy_runs_never_trigger_the_safety(wall_slide_pair):
    trace, _, _ = wall_slide_pair
    assert np.all(trace.safety_gain == 1.0)
    assert trace.fault_plan is None


def test_faults_are_seeded():
    a = simulate([load_scenario("faults", ["duration_s=1.0"])]).fault_plan
    b = simulate([load_scenario("faults", ["duration_s=1.0"])]).fault_plan
    c = simulate([load_scenario("faults", ["duration_s=1.0", "seed=1"])]).fault_plan
    np.testing.assert_array_equal(a.dropped, b.dropped)
    assert not np.array_equal(a.dropped, c.dropped)


@pytest.mark.parametrize(
    ("cfg", "match"),
    [
        (dict(odometry_dropout_probability=1.5), r"faults\.odometry_dropout_probability = 1\.5"),
        (dict(odometry_outage_s=(2.0, 1.0)), r"the end must not come before the start"),
        (dict(encoder_spike_m=-1.0), r"faults\.encoder_spike_m = -1\.0"),
    ],
)
def test_bad_fault_values_are_errors(cfg, match):
    with pytest.raises(ScenarioError, match=match):
        FaultsCfg(**cfg)


def test_the_slew_limit_bounds_the_change_of_the_force_vector():
    from mhi_mujoco.sensing.faults import Safety

    safety = Safety(SafetyCfg(force_slew_n_per_s=1000.0), 2, 0.001, can_go_stale=False)
    # At most 1000 N/s × 1 ms = 1 N per tick. Trial 0 asks for a 3-4-0 N step (5 N):
    # it gets 1 N along that direction, (0.6, 0.8, 0); trial 1's 0.5 N passes untouched.
    force = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.5]])
    np.testing.assert_allclose(safety.protect(force, np.zeros(2)), [[0.6, 0.8, 0], [0, 0, 0.5]])
    force = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.5]])
    np.testing.assert_allclose(safety.protect(force, np.zeros(2)), [[1.2, 1.6, 0], [0, 0, 0.5]])


def test_the_stale_fade_scales_the_force():
    from mhi_mujoco.sensing.faults import Safety

    cfg = SafetyCfg(stale_odometry_s=0.05, stale_ramp_s=0.05, force_slew_n_per_s=1e7)
    safety = Safety(cfg, 1, 0.001, can_go_stale=True)
    # 75 ms old: halfway down the 50 ms ramp that starts at 50 ms.
    out = safety.protect(np.array([[0.0, 2.0, 0.0]]), np.array([0.075]))
    np.testing.assert_allclose(out, [[0.0, 1.0, 0.0]], rtol=1e-12)
    assert safety.gain[0] == pytest.approx(0.5)
