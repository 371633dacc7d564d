import mujoco
import numpy as np
import pytest

from mhi_mujoco.core.resources import bundled_dir
from mhi_mujoco.physics.model import MhiLayout

MODEL = bundled_dir("model") / "mhi.xml"


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(MODEL))


def test_model_loads_on_its_own_with_the_named_parts(model):
    for kind, name in [
        ("body", "platform"),
        ("body", "hand"),
        ("body", "wall"),
        ("site", "arm_base"),
        ("site", "ee"),
        ("joint", "platform_yaw"),
        ("actuator", "arm_fx"),
        ("sensor", "ee_in_arm_base"),
    ]:
        assert getattr(model, kind)(name).id >= 0


def test_platform_is_about_150_kg(model):
    assert 100.0 <= model.body("platform").mass[0] <= 200.0


def test_wall_is_visual_only_and_nothing_collides(model):
    wall = model.geom("wall_panel")
    assert wall.contype[0] == 0 and wall.conaffinity[0] == 0
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


def test_arm_force_goes_through_the_joints_as_jacobian_transpose(model):
    # Only the arm's force actuators act: the operator's servos are switched off.
    for name in ("hand_x", "hand_y", "hand_z"):
        model.actuator(name).gainprm[:] = 0.0
        model.actuator(name).biasprm[:] = 0.0
    data = mujoco.MjData(model)
    data.qpos[model.joint("arm_shoulder").qposadr[0]] = 0.3
    data.qpos[model.joint("arm_elbow").qposadr[0]] = -0.4
    force = np.array([2.0, -1.0, 3.0])  # in the arm_base frame, which is the platform's
    data.ctrl[[model.actuator(n).id for n in ("arm_fx", "arm_fy", "arm_fz")]] = force
    mujoco.mj_forward(model, data)
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, model.site("ee").id)
    arm = [model.joint(n).dofadr[0] for n in ("arm_yaw", "arm_shoulder", "arm_elbow")]
    np.testing.assert_allclose(data.qfrc_actuator[arm], (jacp.T @ force)[arm], atol=1e-9)
    # Between device base and end-effector the force is internal: the platform's joints
    # get none of it, as with a real device bolted to the robot.
    platform = [model.joint(n).dofadr[0] for n in ("platform_x", "platform_y", "platform_yaw")]
    np.testing.assert_allclose(data.qfrc_actuator[platform], 0.0, atol=1e-9)


def test_workspace_is_about_16_cm_across(model):
    # Sweep the arm's joint ranges: the end-effector reaches at least ±8 cm in x, y and z
    # around the workspace centre.
    data = mujoco.MjData(model)
    centre = MhiLayout.of(model).workspace_centre
    joints = [model.joint(n) for n in ("arm_yaw", "arm_shoulder", "arm_elbow")]
    rng = np.random.default_rng(0)
    reach = []
    for _ in range(3000):
        for joint in joints:
            data.qpos[joint.qposadr[0]] = rng.uniform(*joint.range)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_sensorPos(model, data)
        reach.append(data.sensor("ee_in_arm_base").data - centre)
    reach = np.array(reach)
    assert np.all(reach.max(axis=0) >= 0.08) and np.all(reach.min(axis=0) <= -0.08)
