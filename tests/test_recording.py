import numpy as np
import pytest
from rrd import read_series, read_static_text

from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.metrics import estimate_error
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.outputs.recording import write_recording


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    trace = simulate([load_scenario("wall_slide", ["duration_s=1.5"])])
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    write_recording(trace, path)
    return trace, read_series(path), read_static_text(path)


@pytest.mark.parametrize(
    ("entity", "field", "column"),
    [
        ("platform/odometry/x", "odometry", 0),
        ("platform/estimate/y", "estimate", 1),
        ("platform/true/yaw", "platform_true", 2),
        ("end_effector/estimate/x", "ee_estimate", 0),
        ("end_effector/true/z", "ee_true", 2),
        ("wall/force/y", "force", 1),
    ],
)
def test_logged_series_equal_the_trace(recorded, entity, field, column):
    trace, series, _ = recorded
    time, values = series[f"/smoother/{entity}"]
    np.testing.assert_allclose(time, trace.time_s, atol=1e-9)
    np.testing.assert_array_equal(values, getattr(trace, field)[0, :, column])


def test_penetration_and_error_are_logged(recorded):
    trace, series, _ = recorded
    contact = np.linalg.norm(trace.force[0], axis=1) > 0
    np.testing.assert_array_equal(
        series["/smoother/wall/penetration/rendered"][1],
        np.where(contact, trace.depth_estimate[0], 0.0),
    )
    np.testing.assert_array_equal(
        series["/smoother/along_normal/end_effector/estimate"][1], trace.depth_estimate[0]
    )
    np.testing.assert_allclose(series["/smoother/estimate_error"][1], estimate_error(trace)[0])


def test_the_passivity_observer_is_logged(recorded):
    from mhi_mujoco.loop.metrics import summarize

    trace, series, _ = recorded
    time, energy = series["/smoother/wall/energy"]
    np.testing.assert_allclose(time, trace.time_s, atol=1e-9)
    assert energy[0] == 0.0
    (metrics,) = summarize(trace)
    assert max(energy.max(), 0.0) == pytest.approx(metrics["wall_energy_max_j"], rel=1e-12)
    assert energy.min() < -1e-3  # pressing stores energy in the wall: E falls first


def test_recording_holds_the_resolved_scenario(recorded):
    trace, _, texts = recorded
    assert trace.scenarios[0].to_toml() in texts["/scenario"]
