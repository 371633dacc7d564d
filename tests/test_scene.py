"""The 3D scene of a recording, read back with Rerun's reader and checked against MuJoCo."""

import mujoco
import numpy as np
import pytest
from rrd import entity_paths, read_columns

from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.loop.trace import display_ticks
from mhi_mujoco.outputs.recording import write_recording
from mhi_mujoco.outputs.recording.scene import body_name, geom_entity, visual_geoms, wxyz_to_xyzw
from mhi_mujoco.physics.model import load_model

SHAPES = (
    "Boxes3D:half_sizes",
    "Ellipsoids3D:half_sizes",
    "Capsules3D:lengths",
    "Cylinders3D:lengths",
    "Mesh3D:vertex_positions",
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    trace = simulate([load_scenario("wall_slide", ["duration_s=2.0"])], display_rate_hz=60.0)
    path = tmp_path_factory.mktemp("scene") / "run.rrd"
    write_recording(trace, path)
    return trace, load_model(trace.model_path), path


def test_display_ticks_follow_the_display_clock():
    ticks = display_ticks(1000, 0.001, 60.0)
    assert len(ticks) == 60 and ticks[0] == 0
    np.testing.assert_allclose(np.diff(ticks), 1000 / 60, atol=1)


def test_every_visual_geom_has_an_entity_with_its_shape(recorded):
    _, model, path = recorded
    geoms = visual_geoms(model)
    assert len(geoms) == model.ngeom  # every geom of this model is drawable
    paths = entity_paths(path)
    for geom in geoms:
        entity = "/" + geom_entity(model, "smoother/scene", geom)
        assert entity in paths, entity
        columns = read_columns(path, entity)
        assert any(shape in columns for shape in SHAPES), (entity, list(columns))
        np.testing.assert_allclose(
            columns["Transform3D:translation"][0][0], model.geom_pos[geom], rtol=1e-6, atol=1e-7
        )


@pytest.mark.parametrize("body", ["platform", "arm_upper", "arm_fore", "hand", "wall"])
def test_body_poses_agree_with_mujoco_at_sampled_instants(recorded, body):
    trace, model, path = recorded
    frames = trace.frames
    columns = read_columns(path, f"/smoother/scene/bodies/{body}")
    translation = np.array([row[0] for row in columns["Transform3D:translation"]])
    quaternion = np.array([row[0] for row in columns["Transform3D:quaternion"]])  # xyzw
    assert len(translation) == len(frames.tick)
    data = mujoco.MjData(model)
    body_id = model.body(body).id
    for frame in (0, len(frames.tick) // 2, len(frames.tick) - 1):
        # Recompute the pose from the joint positions alone, independently of the engine.
        data.qpos[:] = frames.qpos[0, frame]
        data.mocap_pos[:] = frames.mocap_pos[0, frame]
        data.mocap_quat[:] = frames.mocap_quat[0, frame]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(translation[frame], data.xpos[body_id], atol=1e-6)
        expected = wxyz_to_xyzw(data.xquat[body_id])
        assert abs(np.dot(quaternion[frame], expected)) == pytest.approx(1.0, abs=1e-6)


def test_platform_and_hand_move_in_the_scene(recorded):
    _, _, path = recorded
    for body in ("platform", "hand"):
        columns = read_columns(path, f"/smoother/scene/bodies/{body}")
        xyz = np.array([row[0] for row in columns["Transform3D:translation"]])
        assert np.ptp(xyz[:, :2], axis=0).max() > 0.01  # moved by more than a centimetre


def test_markers_show_true_and_estimated_end_effector_and_force(recorded):
    trace, _, path = recorded
    ticks = trace.frames.tick
    true = np.array(
        [r[0] for r in read_columns(path, "/smoother/scene/markers/ee_true")["Points3D:positions"]]
    )
    estimate = np.array(
        [
            r[0]
            for r in read_columns(path, "/smoother/scene/markers/ee_estimate")["Points3D:positions"]
        ]
    )
    np.testing.assert_allclose(true, trace.ee_true[0, ticks], atol=1e-6)
    np.testing.assert_allclose(estimate, trace.ee_estimate[0, ticks], atol=1e-6)
    arrows = read_columns(path, "/smoother/scene/markers/force")
    vectors = np.array([r[0] for r in arrows["Arrows3D:vectors"]])
    contact = np.linalg.norm(trace.force[0, ticks], axis=1) > 0
    assert contact.any() and not contact.all()
    assert np.all(np.linalg.norm(vectors[contact], axis=1) > 0)
    colors = np.array([r[0] for r in arrows["Arrows3D:colors"]])
    assert len(set(colors[contact])) >= 1 and set(colors[contact]).isdisjoint(colors[~contact])


def test_body_names_fall_back_to_ids():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><geom size='0.1'/></body></worldbody></mujoco>"
    )
    assert body_name(model, 1) == "body1"
