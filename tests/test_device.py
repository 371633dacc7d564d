"""The device's imperfections (friction, damping, a compliant mount) and the platform
controlled in position on its odometry."""

import dataclasses

import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.resources import bundled_dir
from mhi_mujoco.loop.engine import ClosedLoop, simulate
from mhi_mujoco.loop.metrics import summarize
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.physics.device import DeviceCfg


@pytest.mark.parametrize(
    "field, value, allowed",
    [
        ("friction_n", -0.1, r"\[0, 5\]"),
        ("friction_n", 20.0, r"\[0, 5\]"),
        ("damping_n_s_per_m", -1.0, r"\[0, 100\]"),
        ("mount_stiffness_n_per_m", 10.0, r"0 \(a rigid mount\) or in \[1000, 1e\+08\]"),
        ("mount_stiffness_n_per_m", 1e9, r"\[0, 1e\+08\]"),
        ("mount_damping_n_s_per_m", float("nan"), "finite"),
        ("mount_mass_kg", 0.0, r"\[0.1, 50\]"),
    ],
)
def test_out_of_range_imperfections_are_refused_by_name(field, value, allowed):
    with pytest.raises(ScenarioError, match=rf"device\.{field} = .*{allowed}"):
        DeviceCfg(**{field: value})


def test_a_mount_too_stiff_for_the_timestep_names_the_fix():
    with pytest.raises(ScenarioError, match=r"device.mount_stiffness_n_per_m = 1e\+08: too stiff"):
        load_scenario("wall_tap", ["device.mount_stiffness_n_per_m=1e8"])
    with pytest.raises(ScenarioError, match=r"device\.frictionn"):
        load_scenario("wall_tap", ["device.frictionn=0.1"])  # a typo: the valid keys listed


def test_the_ideal_device_leaves_the_model_as_written():
    loop = ClosedLoop([load_scenario("wall_tap")], nthread=1)
    model = loop.batch.get_model(0)
    assert not model.dof_frictionloss.any()
    np.testing.assert_array_equal(model.dof_damping, loop.batch.model.dof_damping)
    assert loop.layout.mount_joints is None


def test_end_effector_friction_and_damping_become_joint_values_through_the_lever_arms():
    base = load_scenario("wall_tap")
    scenarios = [
        base,
        dataclasses.replace(base, device=DeviceCfg(friction_n=0.04, damping_n_s_per_m=0.5)),
    ]
    loop = ClosedLoop(scenarios, nthread=1)
    dofs, lever = loop.layout.arm_dofs, loop.layout.arm_lever
    np.testing.assert_allclose(lever, [0.13, np.hypot(0.13, 0.13), 0.13])  # links of 0.13 m
    ideal, imperfect = loop.batch.get_model(0), loop.batch.get_model(1)
    assert not ideal.dof_frictionloss.any()
    np.testing.assert_allclose(imperfect.dof_frictionloss[dofs], 0.04 * lever)
    np.testing.assert_allclose(
        imperfect.dof_damping[dofs] - ideal.dof_damping[dofs], 0.5 * lever**2
    )


def test_the_compliant_mount_deflects_by_the_force_over_its_stiffness():
    # Press to 3 N and hold, on a soft mount: the device's base gives F / k, which the
    # encoders (measuring from the base) and so x̂E do not see.
    k = 2e4
    scenario = load_scenario(
        "wall_tap",
        [
            f"device.mount_stiffness_n_per_m={k}",
            "device.mount_damping_n_s_per_m=200",
            'operator.phases=["approach", "press", "hold"]',
            "operator.hold_s=2.0",
            "operator.variability=0",
            "duration_s=2.0",
            "estimator.name=oracle",
        ],
    )
    loop = ClosedLoop([scenario], nthread=1)
    trace = loop.run()
    model = loop.batch.model
    qpos = model.jnt_qposadr[loop.layout.mount_joints]
    deflection = loop.qpos[0, qpos]
    force = trace.force[0, -1]  # the wall pushes the hand back along −n = −x
    assert np.linalg.norm(force) == pytest.approx(3.0, rel=0.05)
    # The arm's motors push the hand back (−x) and, in reaction, their base forward.
    np.testing.assert_allclose(deflection, -force / k, atol=2e-6)
    assert deflection[0] > 1e-4


def test_trials_with_a_compliant_and_a_rigid_mount_cannot_share_a_batch():
    base = load_scenario("wall_tap")
    soft = dataclasses.replace(base, device=DeviceCfg(mount_stiffness_n_per_m=2e5))
    with pytest.raises(ScenarioError, match="device mount"):
        ClosedLoop([base, soft], nthread=1)


def test_a_position_controlled_platform_follows_the_hand_beside_a_velocity_one():
    base = load_scenario("free_walk", ["operator.variability=0"])
    position = load_scenario(
        "free_walk", ["operator.variability=0", "platform.control=position_on_odometry"]
    )
    trace = simulate([base, position], keep=("platform_true", "ee_true", "reference"))
    walked = trace.reference[:, -1, :2] - trace.reference[:, 0, :2]
    travel = trace.platform_true[:, -1, :2] - trace.platform_true[:, 0, :2]
    for k in range(2):  # both end within 1.5 cm of where the hand took them
        assert np.linalg.norm(travel[k] - walked[k]) < 0.015, k
    # Closed on 1 mm, 10 ms odometry, the servo hunts: the position-controlled platform
    # jitters where the velocity servo glides.
    jerk = np.abs(np.diff(trace.platform_true[:, :, :2], n=3, axis=1)).sum(axis=(1, 2))
    assert jerk[1] > 3 * jerk[0]


def test_position_control_is_stable_on_a_soft_wall_and_not_on_a_stiff_one():
    rows = summarize(
        simulate(
            [
                load_scenario(
                    "wall_tap",
                    ["platform.control=position_on_odometry", f"wall.stiffness_n_per_mm={k}"],
                )
                for k in (0.35, 8.0)
            ]
        )
    )
    assert [r["unstable"] for r in rows] == [False, True]


def test_a_handed_over_model_must_match_the_scenarios_mount():
    from mhi_mujoco.physics.model import scenario_model

    rigid = load_scenario("wall_tap")
    soft = load_scenario("wall_tap", ["device.mount_stiffness_n_per_m=2e5"])
    with pytest.raises(ScenarioError, match="has the compliant mount's slides"):
        ClosedLoop([rigid], nthread=1, model=scenario_model(soft))
    with pytest.raises(ScenarioError, match="lacks the compliant mount's slides"):
        ClosedLoop([soft], nthread=1, model=scenario_model(rigid))


def test_a_model_without_a_mount_body_keeps_the_device_base_on_the_platform(tmp_path):
    # The layout before arm_mount existed: arm_base and the arm directly on the platform.
    import re

    from mhi_mujoco.physics.model import MhiLayout, load_model

    text = (bundled_dir("model") / "mhi.xml").read_text()
    text = text.replace('<body name="arm_mount" pos="0.2 0 0.85">', "")
    text = re.sub(r"(</body>\s*){6}(</worldbody>)", "</body></body></body></body></body>\\2", text)
    text = text.replace(
        '<site name="arm_base" pos="0 0 0"', '<site name="arm_base" pos="0.2 0 0.85"'
    )
    text = text.replace(
        '<body name="arm_turret" pos="0 0 0"', '<body name="arm_turret" pos="0.2 0 0.85"'
    )
    path = tmp_path / "old.xml"
    path.write_text(text)
    old, new = (
        MhiLayout.of(load_model(path)),
        MhiLayout.of(load_model(bundled_dir("model") / "mhi.xml")),
    )
    np.testing.assert_allclose(old.arm_base_in_platform, new.arm_base_in_platform)
    np.testing.assert_allclose(old.workspace_centre, new.workspace_centre, atol=1e-12)
    assert old.mount_joints is None
