"""A tour's recording, read back with Rerun's reader: its scene, events, camera and size."""

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader
from rrd import entity_paths, read_columns

from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.outputs.recording import write_recording
from mhi_mujoco.rendering.environment import load_environment

ESTIMATORS = ("raw", "smoother", "fusion")
# The first seconds of room_tour: the walk to the south wall, the touch and the start
# of the slide along it; in contact for more of the time than the whole tour is, so a
# larger share of it is at the haptic rate.
SHORT_S = 8.0
# Rerun's vertical field of view of a 3D view (re_view_spatial's Eye::DEFAULT_FOV_Y)
# [deg], and the narrowest the tour's 3D view gets: 1.6/4 of the width of a 1024 × 768
# viewer window (about 410 px) by nearly its height (about 700 px).
FOV_Y_DEG = 55.0
MIN_ASPECT = 0.58


def _record(tmp_path_factory, scenario: str, duration_s: float):
    base = load_scenario(scenario, [f"duration_s={duration_s}"])
    trace = simulate([base.with_estimator(name) for name in ESTIMATORS], display_rate_hz=60.0)
    path = tmp_path_factory.mktemp(scenario) / "run.rrd"
    write_recording(trace, path)
    return trace, path


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    return _record(tmp_path_factory, "room_tour", SHORT_S)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    return _record(tmp_path_factory, "corridor_tour", 2.0)


@pytest.mark.slow
def test_a_room_tour_recording_of_three_estimators_stays_under_25_mb(room):
    trace, path = room
    full_s = load_scenario("room_tour").duration_s
    megabytes = path.stat().st_size / 1e6 * full_s / trace.time_s[-1]
    assert megabytes < 25.0, f"{megabytes:.1f} MB for the {full_s:g} s tour"


@pytest.mark.slow
def test_a_tour_draws_its_environment_alone(room):
    # The device model's flat wall and floor are not the room's: no wall panel, and the
    # room's floor the only one (a second one would z-fight with it).
    _, path = room
    entities = entity_paths(path)
    assert "/raw/scene/environment/floor" in entities
    assert not [e for e in entities if "/bodies/wall" in e], "the flat wall is drawn"
    floors = [e for e in entities if e.rsplit("/", 1)[-1] == "floor"]
    assert floors == ["/raw/scene/environment/floor"]
    for label in ESTIMATORS:  # the platform and the arm are still there, per estimator
        assert f"/{label}/scene/bodies/platform/platform_chassis" in entities
        assert f"/{label}/scene/bodies/hand/hand_geom" in entities


def test_a_long_episode_is_one_start_and_one_end():
    from mhi_mujoco.analysis.events import episodes

    # A bound crossed and recrossed at every odometry update (10 ticks) for 3 s.
    flag = np.zeros(5000, dtype=bool)
    flag[1000:4000] = (np.arange(3000) % 10) < 7
    start, end = episodes(flag, gap_ticks=250)
    np.testing.assert_array_equal(start, [1000])
    np.testing.assert_array_equal(end, [3997])
    # Apart by more than the gap: two episodes.
    flag[2000:2500] = False
    start, end = episodes(flag, gap_ticks=250)
    np.testing.assert_array_equal(start, [1000, 2500])


@pytest.mark.slow
def test_the_events_of_a_tour_are_a_few_lines_per_episode(room):
    trace, path = room
    error = np.linalg.norm(trace.ee_estimate[0] - trace.ee_true[0], axis=-1)
    texts = read_columns(path, "/raw/events")["TextLog:text"]
    lines = [t[0] if isinstance(t, list) else t for t in texts]
    above = [line for line in lines if "estimate error" in line]
    # raw's error is above the bound for seconds, dipping under it at odometry updates:
    # crossings by the hundred, a start (and an end, with its peak) per episode.
    bound_mm = float(above[0].rsplit("(", 1)[1].split()[0])
    crossings = np.count_nonzero(np.diff((error > bound_mm * 1e-3).astype(int)) == 1)
    assert crossings > 20
    assert 1 <= len(above) <= 4, above


def _eye(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, look target and up of the recording's 3D eye, from its blueprint."""
    reader = RrdReader(path)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "EyeControls3D:position" in batch.schema.names:
            row = {n: batch.column(n).to_pylist()[0][0] for n in batch.schema.names if ":" in n}
            return (
                np.array(row["EyeControls3D:position"]),
                np.array(row["EyeControls3D:look_target"]),
                np.array(row["EyeControls3D:eye_up"]),
            )
    raise AssertionError("no 3D eye in the blueprint")


def _environment_corners(name: str) -> np.ndarray:
    """The corners (8, 3) of the world box around the environment's geoms [m]."""
    model = load_environment(name).model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    points = []
    for g in range(model.ngeom):
        half = model.geom_aabb[g, 3:]
        centre = model.geom_aabb[g, :3]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:  # drawn as its size
            half, centre = np.array([*model.geom_size[g, :2], 0.0]), np.zeros(3)
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        local = centre + signs * half
        points.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
    points = np.concatenate(points)
    lower, upper = points.min(axis=0), points.max(axis=0)
    return np.array(np.meshgrid(*zip(lower, upper, strict=True))).reshape(3, -1).T


@pytest.mark.parametrize(
    ("fixture", "environment"),
    [pytest.param("room", "room", marks=pytest.mark.slow), ("corridor", "corridor")],
)
def test_the_tour_camera_sees_the_whole_environment(request, fixture, environment):
    _, path = request.getfixturevalue(fixture)
    position, target, up = _eye(path)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    view_up = np.cross(right, forward)
    relative = _environment_corners(environment) - position
    depth = relative @ forward
    assert (depth > 0).all()  # in front of the eye
    tan_y = np.tan(np.radians(FOV_Y_DEG) / 2)
    # Each corner's tangent across and up the view, against the half field of view.
    assert (np.abs(relative @ right) / depth <= MIN_ASPECT * tan_y).all()
    assert (np.abs(relative @ view_up) / depth <= tan_y).all()
