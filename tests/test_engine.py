import dataclasses
import re

import mujoco
import numpy as np
import pytest

from mhi_mujoco.core.errors import ModelError, ScenarioError, SimulationError
from mhi_mujoco.core.resources import find
from mhi_mujoco.loop.engine import ClosedLoop, simulate
from mhi_mujoco.loop.metrics import summarize
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.physics.failures import divergence_causes
from mhi_mujoco.physics.model import MhiLayout, load_model

# Headline metrics that converge with the physics timestep. force_jump_max_n does not:
# it is a maximum over discrete events (odometry quantum crossings on x and y that fall
# into the same sample or not), so a tiny change of trajectory moves it between a few
# discrete levels; it is checked against the size of one such level instead.
CONVERGING = (
    "estimate_error_max_m",
    "estimate_error_rms_m",
    "penetration_max_m",
    "force_max_n",
    "vibration_rms_n",
    "vibration_above_100hz_rms_n",
)


def shortened(name: str, duration_s: float, *overrides: str):
    return load_scenario(name, [f"duration_s={duration_s}", *overrides])


def test_exact_sensing_makes_the_estimate_the_truth():
    # Odometry at every haptic tick with negligible quanta: x̂E = pose ∘ xH must equal
    # MuJoCo's end-effector position, which checks the planar composition and the model's
    # frames (arm base offset, platform height) together.
    scenario = shortened(
        "wall_slide",
        2.5,
        "estimator.name=raw",
        "timing.platform_period_s=0.001",
        "sensing.odometry_quantum_m=1e-9",
        "sensing.odometry_yaw_quantum_rad=1e-9",
        "sensing.encoder_quantum_m=1e-9",
        "platform.start_pose=[0.3, -0.2, 0.7]",
    )
    trace = simulate([scenario])
    error = np.linalg.norm(trace.ee_estimate - trace.ee_true, axis=2)
    assert error.max() < 1e-8  # a few quanta of 1e-9 m
    assert np.ptp(trace.platform_true[0, :, 0]) > 0.01  # the platform did move


def test_smoother_lowers_force_jumps_and_vibration_in_wall_slide(wall_slide_pair):
    trace, smoother, raw = wall_slide_pair
    assert trace.scenarios[0].wall == trace.scenarios[1].wall  # same stiffness
    assert smoother["force_jump_max_n"] < raw["force_jump_max_n"]
    assert smoother["vibration_rms_n"] < raw["vibration_rms_n"]


def test_wall_slide_puts_odometry_steps_along_the_wall_normal_in_contact(wall_slide_pair):
    # The effect under study: while the hand presses, the platform moves and its x and y
    # odometry steps each have a component along the oblique wall's normal.
    trace, _, _ = wall_slide_pair
    contact = np.linalg.norm(trace.force[1], axis=1) > 0
    steps = np.diff(trace.odometry[1, :, :2], axis=0)[contact[1:]]  # (ticks, 2)
    along_normal = np.abs(steps @ trace.wall_normal[1, :2])
    delta_m = trace.scenarios[1].sensing.odometry_quantum_m
    assert np.count_nonzero(along_normal > 0.25 * delta_m) > 100


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ["raw", "smoother"])
@pytest.mark.parametrize("name", ["wall_slide", "free_walk"])
def test_estimate_error_stays_within_the_papers_bound(name, estimator):
    # The paper bounds the error by VM·TM; rounding adds the quantization terms.
    trace = simulate([load_scenario(name, [f"estimator.name={estimator}"])])
    metrics = summarize(trace)[0]
    bound = metrics["estimate_error_bound_m"] + metrics["estimate_error_quantization_m"]
    assert metrics["estimate_error_max_m"] <= bound
    assert metrics["estimate_error_max_m"] > 0.1 * metrics["estimate_error_bound_m"]


def test_estimate_error_bound_holds_near_the_speed_limit():
    trace = simulate([shortened("free_walk", 2.0, "operator.walk_speed_m_per_s=0.38")])
    metrics = summarize(trace)[0]
    assert np.abs(np.diff(trace.platform_true[0, :, :2], axis=0)).max() / 1e-3 > 0.3  # fast
    assert metrics["estimate_error_max_m"] <= (
        metrics["estimate_error_bound_m"] + metrics["estimate_error_quantization_m"]
    )


def test_halving_the_timestep_changes_wall_slide_metrics_by_less_than_5_percent(wall_slide_pair):
    _, smoother, raw = wall_slide_pair
    base = load_scenario("wall_slide")
    dt = base.timing.physics_timestep_s
    fine = dataclasses.replace(
        base, timing=dataclasses.replace(base.timing, physics_timestep_s=dt / 2)
    )
    fine_smoother, fine_raw = summarize(
        simulate([fine.with_estimator("smoother"), fine.with_estimator("raw")])
    )
    quantum_force = base.wall.stiffness_n_per_m * base.sensing.odometry_quantum_m
    for coarse, halved in ((smoother, fine_smoother), (raw, fine_raw)):
        for key in CONVERGING:
            assert halved[key] == pytest.approx(coarse[key], rel=0.05), key
        assert abs(halved["force_jump_max_n"] - coarse["force_jump_max_n"]) < quantum_force


def test_same_seed_gives_the_same_numbers_and_another_seed_does_not():
    scenario = shortened("wall_slide", 2.0, "sensing.odometry_noise_m=0.0005")
    a, b = simulate([scenario]), simulate([scenario])
    np.testing.assert_array_equal(a.force, b.force)
    np.testing.assert_array_equal(a.ee_true, b.ee_true)
    assert summarize(a) == summarize(b)
    c = simulate([dataclasses.replace(scenario, seed=1)])
    assert not np.array_equal(a.reference, c.reference)


def test_a_trial_does_not_depend_on_its_batch_neighbours():
    scenario = shortened("wall_slide", 1.5)
    other = shortened(
        "wall_slide", 1.5, "wall.stiffness_n_per_mm=1.2", "seed=5", "estimator.name=raw"
    )
    alone = simulate([scenario])
    together = simulate([other, scenario, other])
    np.testing.assert_array_equal(together.force[1], alone.force[0])
    np.testing.assert_array_equal(together.ee_true[1], alone.ee_true[0])


def test_trials_of_a_batch_must_share_the_clock():
    a = shortened("wall_slide", 1.0)
    b = shortened("wall_slide", 2.0)
    with pytest.raises(ScenarioError, match=r"duration_s = 2\.0 differs"):
        simulate([a, b])


def test_missing_model_file_is_named():
    with pytest.raises(ModelError, match=r"model = 'no_such_model\.xml': no such file"):
        simulate([shortened("wall_slide", 0.1, "model=no_such_model.xml")])


def test_model_without_a_required_name_is_an_error(tmp_path):
    text = find("model", "mhi.xml").read_text().replace('name="ee_world"', 'name="ee_global"')
    path = tmp_path / "broken.xml"
    path.write_text(text)
    with pytest.raises(ModelError, match="no sensor named 'ee_world'"):
        MhiLayout.of(load_model(path))


def test_a_diverging_simulation_is_an_error(tmp_path):
    # An absurd actuator gear makes the hand's accelerations blow up.
    text = (
        find("model", "mhi.xml")
        .read_text()
        .replace(
            'name="hand_x" site="hand" refsite="world_origin" gear="1 0 0 0 0 0"',
            'name="hand_x" site="hand" refsite="world_origin" gear="1e30 0 0 0 0 0"',
        )
    )
    (tmp_path / "diverging.xml").write_text(text)
    scenario_file = tmp_path / "diverge.toml"
    scenario_file.write_text('model = "diverging.xml"\nduration_s = 0.5\n')
    with pytest.raises(SimulationError, match=r"trial 0 \(diverge\) diverged by t = .*s: "):
        simulate([load_scenario(str(scenario_file))])


def test_divergence_causes_name_each_failing_trial():
    qpos, qvel = np.zeros((4, 4)), np.zeros((4, 4))
    warning = np.zeros((4, 7, 2), dtype=np.int32)
    assert divergence_causes(qpos, qvel, warning) == {}
    warning[2, mujoco.mjtWarning.mjWARN_BADQACC, 1] = 1  # (lastinfo, number)
    qpos[1, 0] = np.nan
    qvel[3, 2] = 1e4
    causes = divergence_causes(qpos, qvel, warning)
    assert causes[1] == "NaN or Inf in the state"
    assert causes[2] == "MuJoCo warning BADQACC"
    assert causes[3].startswith("speed blow-up")
    assert 0 not in causes


def test_a_diverging_trial_fails_alone_and_the_others_finish():
    scenario = shortened("wall_slide", 1.5)
    loop = ClosedLoop([scenario, scenario.with_estimator("raw"), scenario])
    hand_x = loop.layout.hand_actuators[0]
    loop.batch.expand("actuator_gear")[1, hand_x, 0] = 1e30  # trial 1 blows up
    trace = loop.run(metrics=True)
    assert [f.trial for f in trace.failures] == [1]
    failure = trace.failures[0]
    # The warning MuJoCo raises first: BADQPOS with RK4, BADQACC with implicitfast.
    assert re.search("BADQ(ACC|POS|VEL)", failure.cause) and failure.time_s < 0.01
    assert np.isnan(trace.force[1, failure.tick :]).all()  # its later data is not used
    assert all(v is None for v in trace.metrics[1].values())
    assert all(v is None for v in summarize(trace)[1].values())
    # The other trials ran to the end, exactly as they would have alone.
    alone = simulate([scenario])
    np.testing.assert_array_equal(trace.force[0], alone.force[0])
    np.testing.assert_array_equal(trace.force[2], alone.force[0])
    # (metrics to rounding: a batched FFT's last bits depend on the batch's size)
    batched, single = summarize(trace)[0], summarize(alone)[0]
    assert [k for k, v in batched.items() if v is None] == [
        k for k, v in single.items() if v is None
    ]
    assert {k: v for k, v in batched.items() if v is not None} == pytest.approx(
        {k: v for k, v in single.items() if v is not None}, rel=1e-12
    )


def test_the_trace_is_what_the_pure_functions_say_of_its_own_series(wall_slide_pair):
    # The engine's components call pose.compose and the wall law in place, on buffers;
    # the same functions applied afresh to the recorded series must give the recorded
    # x̂E, penetration and force.
    from mhi_mujoco.core.pose import compose
    from mhi_mujoco.physics.model import MhiLayout
    from mhi_mujoco.rendering.wall import penetration, wall_force

    trace, _, _ = wall_slide_pair
    layout = MhiLayout.of(load_model(trace.model_path))
    for k in range(trace.nsim):
        s = trace.scenarios[k]
        estimate, arm = trace.estimate[k], trace.arm_measured[k]
        ee = compose(estimate, layout.platform_height_m, layout.arm_base_in_platform + arm)
        np.testing.assert_allclose(trace.ee_estimate[k], ee, atol=1e-12)
        nticks = len(trace.time_s)
        normal = np.tile(trace.wall_normal[k], (nticks, 1))
        depth = penetration(ee, np.tile(trace.wall_point[k], (nticks, 1)), normal)
        np.testing.assert_allclose(trace.depth_estimate[k], depth, atol=1e-12)
        force = wall_force(
            depth,
            np.zeros(nticks),
            normal,
            np.full(nticks, s.wall.stiffness_n_per_m),
            np.zeros(nticks),
            np.full(nticks, s.wall.force_limit_n),
        )
        np.testing.assert_allclose(trace.force[k], force, atol=1e-12)


def test_wall_damping_is_rendered_and_never_pulls():
    damped = simulate([shortened("wall_slide", 2.0, "wall.damping_n_s_per_mm=0.002")])
    plain = simulate([shortened("wall_slide", 2.0)])
    assert not np.array_equal(damped.force, plain.force)
    # The force always pushes out of the wall (−n), never in.
    assert np.all(np.einsum("ntj,nj->nt", damped.force, damped.wall_normal) <= 1e-12)


def test_the_replayed_floor_is_the_closed_loops_own_physics():
    # The bench's floor replays the controls a run applied: the same batch stepped
    # through them must end in the run's own state, bit for bit, whether stepped whole
    # or in parts; the floor at rest is another motion.
    from mhi_mujoco.loop.engine import build_loop

    scenarios = [shortened("wall_slide", 0.3, f"seed={seed}") for seed in (0, 1)]
    loop = build_loop(scenarios, nthread=1, tick="auto")
    controls = loop.run_controls()
    assert controls.shape == (loop.nticks, 2, loop.ctrl.shape[1])
    assert np.abs(controls).max() > 0.0  # the run commanded something
    loop.run(keep=())
    final = loop.qpos.copy()
    loop.run_floor(controls)
    np.testing.assert_array_equal(loop.qpos, final)
    steps = loop.floor_steps(controls)
    spent = [steps(start, min(start + 70, loop.nticks)) for start in range(0, loop.nticks, 70)]
    assert all(s > 0.0 for s in spent)
    np.testing.assert_array_equal(loop.qpos, final)
    loop.run_floor()
    assert not np.array_equal(loop.qpos, final)
    with pytest.raises(ValueError, match=r"controls of shape \(3, 2, \d+\): expected"):
        loop.run_floor(controls[:3])
