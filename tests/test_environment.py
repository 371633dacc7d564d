"""Environments from MJCF, the tour operator, the tour's metrics and the room tour run end
to end (its files, and its recording read back with Rerun's reader)."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from rrd import entity_paths, read_columns, read_series

from mhi_mujoco.analysis.tour_metrics import distance_walked, error_by_distance, leg_of_phase
from mhi_mujoco.core.errors import ModelError, ScenarioError
from mhi_mujoco.core.resources import bundled_names
from mhi_mujoco.kernels import BOX, CAPSULE, CYLINDER, PLANE
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.operators.tour import inward_normals
from mhi_mujoco.rendering.environment import (
    EnvironmentCfg,
    load_environment,
    signed_distance,
)


def test_the_bundled_environments_load_with_every_kind_of_primitive():
    kinds = set()
    bundled = bundled_names("environment")
    assert bundled == ["corridor", "room", "table"]
    for name in bundled:
        kinds |= set(load_environment(name).primitives.kinds.tolist())
    assert kinds == {PLANE, BOX, CYLINDER, CAPSULE}
    room = load_environment("room").primitives
    # Inside the south wall, in the doorway (free), inside the pillar, on the table.
    distance, which = signed_distance(
        room, np.array([[2.0, -0.05, 1.0], [4.05, 1.95, 1.0], [2.8, 2.0, 1.0], [1.0, 2.3, 0.76]])
    )
    assert distance[0] == pytest.approx(-0.05)
    assert distance[1] > 0.4
    assert room.names[which[2]] == "pillar" and distance[2] == pytest.approx(-0.12)
    assert room.names[which[3]] == "table_top" and distance[3] == pytest.approx(0.01)


def test_the_press_direction_of_a_corner_is_both_walls():
    room = load_environment("room").primitives
    push = inward_normals(room, np.array([4.0, 0.0, 0.77]), 0.01)
    assert sorted(map(tuple, np.round(push, 9))) == [(0.0, -1.0, 0.0), (1.0, 0.0, 0.0)]


def _write(tmp_path, name, body):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body), encoding="utf-8")
    return path


def test_bad_environments_are_one_line_errors(tmp_path):
    with pytest.raises(
        ModelError,
        match=r"environment.file = 'lobby': no such file.*bundled: corridor, room, table",
    ):
        load_environment("lobby")
    no_body = _write(
        tmp_path, "a.xml", '<mujoco><worldbody><geom type="box" size="1 1 1"/></worldbody></mujoco>'
    )
    with pytest.raises(ModelError, match=r"no body named 'haptic'"):
        load_environment(str(no_body))
    mesh = _write(
        tmp_path, "b.xml",
        """<mujoco><worldbody><body name="haptic">
        <geom name="blob" type="ellipsoid" size="1 2 3"/></body></worldbody></mujoco>""",
    )  # fmt: skip
    with pytest.raises(ModelError, match=r"haptic geom 'blob' is a ellipsoid; haptic geoms are"):
        load_environment(str(mesh))
    moving = _write(
        tmp_path, "c.xml",
        """<mujoco><worldbody><body name="haptic"><joint type="slide"/>
        <geom type="box" size="1 1 1"/></body></worldbody></mujoco>""",
    )  # fmt: skip
    with pytest.raises(ModelError, match=r"moves"):
        load_environment(str(moving))
    broken = _write(tmp_path, "d.xml", "<mujoco><worldbody><geom type=")
    with pytest.raises(ModelError, match=r"environment"):
        load_environment(str(broken))


def test_bad_environment_and_tour_settings_are_one_line_errors():
    with pytest.raises(ScenarioError, match=r"renderer = 'wall' with environment\.file"):
        EnvironmentCfg(file="room", renderer="wall")
    with pytest.raises(ScenarioError, match=r"environment.friction_kinetic"):
        EnvironmentCfg(friction_static=0.2, friction_kinetic=0.5)
    with pytest.raises(ScenarioError, match=r"unknown key 'environment.fil'"):
        load_scenario("wall_slide", ["environment.fil=room"])
    with pytest.raises(ScenarioError, match=r"a tour needs an environment"):
        load_scenario("room_tour", ["environment.file=''"])
    with pytest.raises(ScenarioError, match=r"tour.leg\[0\].action = 'jump': must be one of walk"):
        load_scenario("wall_slide", ['tour.leg=[{action = "jump"}]'])
    far = load_scenario(
        "room_tour", ['tour.leg=[{action = "touch", to = [2.0, 1.0, 0.77]}]', "duration_s=1.0"]
    )
    with pytest.raises(ScenarioError, match=r"tour.leg\[0\] \(touch\): no haptic surface within"):
        simulate([far])


@pytest.mark.slow
def test_a_tour_walks_touches_and_measures_what_the_tracker_buys():
    # The first three legs of the room tour: walk to the south wall, approach, touch.
    scenario = load_scenario("room_tour", ["duration_s=6.0"])
    trace = simulate([scenario.with_estimator("raw"), scenario])
    names = trace.phase_names
    assert names[:4] == ("walk", "approach", "touch", "hold")
    assert leg_of_phase(names)[:5].tolist() == [0, 1, 2, 2, 3]  # a hold is its leg's
    # The platform turned to face the wall (the first leg's heading) within its rate limit.
    yaw = trace.platform_true[0, :, 2]
    assert yaw[-1] == pytest.approx(-np.pi / 2, abs=0.05)
    assert np.abs(np.diff(yaw)).max() / 1e-3 <= 1.0 + 0.05
    # The hand walked to the wall and pressed it: the true proxy sits on its surface.
    walked = distance_walked(trace.platform_true)
    assert walked[0, -1] > 0.8
    touching = trace.contacts[1] > 0
    assert touching.sum() > 500
    assert np.abs(trace.proxy[1, touching, 1]).max() < 1e-9  # on the wall's face y = 0
    starts, means = error_by_distance(walked[0], np.ones(walked.shape[1]), 0.5)
    assert starts[0] == 0.0 and np.all(means == 1.0)


@pytest.fixture(scope="module")
def room_tour(room_tour_run):
    return room_tour_run


@pytest.mark.slow
def test_the_room_tour_writes_its_summary_figure_and_recording(room_tour):
    assert {p.name for p in room_tour.iterdir()} >= {
        "summary.json", "run.rrd", "tour.png", "tour.csv", "leaderboard.json",
    }  # fmt: skip
    summary = json.loads((room_tour / "summary.json").read_text())
    tours = {t["estimator"]: t["tour"] for t in summary["trials"]}
    raw, fusion = tours["raw"], tours["fusion"]
    assert raw["distance_walked_m"] > 10.0
    # Odometry drifts over metres (the scenario's scale and heading errors, and slips) ...
    assert raw["odometry_drift_end_m"] > 0.03
    assert raw["estimate_error_end_m"] > 0.03
    # ... and the fused tracker keeps the estimate within millimetres.
    assert fusion["estimate_error_mean_m"] < raw["estimate_error_mean_m"] / 5
    assert fusion["force_error_rms_n"] < raw["force_error_rms_n"] / 5
    surfaces = {s for t in fusion["touches"] for s in t["surfaces"]}
    assert {"south_wall", "east_wall_south", "pillar", "table_top"} <= surfaces
    corner = [t for t in fusion["touches"] if t["leg"] == "corner"]
    assert corner and set(corner[0]["surfaces"]) == {"south_wall", "east_wall_south"}
    assert fusion["constraints_max"] >= 2
    for tour in tours.values():
        assert tour["pop_through_count"] == 0
        assert tour["proxy_surface_distance_max_m"] < 1e-6
    rows = (room_tour / "tour.csv").read_text().splitlines()
    assert rows[0] == "estimator,distance_walked_m,estimate_error_mean_mm"
    assert {r.split(",")[0] for r in rows[1:]} == {"raw", "smoother", "fusion"}


@pytest.mark.slow
def test_the_room_tour_recording_shows_the_room_the_path_and_the_proxy(room_tour):
    path = room_tour / "run.rrd"
    entities = entity_paths(path)
    assert {"/raw/scene/environment/south_wall", "/raw/scene/environment/pillar",
            "/raw/scene/environment/table_top"} <= entities  # fmt: skip
    for label in ("raw", "smoother", "fusion"):
        assert f"/{label}/scene/markers/proxy" in entities
        assert f"/{label}/scene/markers/path" in entities
    proxy = read_columns(path, "/fusion/scene/markers/proxy")["Points3D:positions"]
    assert len(proxy) > 2000  # every display frame of the 42 s tour
    series = read_series(path)
    time, error = series["/fusion/tour/estimate_error"]
    assert time[-1] == pytest.approx(42.0, abs=0.01)
    assert error.max() < 0.05


@pytest.mark.slow
def test_streamed_metrics_of_a_tour_are_those_of_its_trace():
    # The metrics reduced while running (sweeps) take the environment's true
    # penetration, not the flat wall's plane, as the trace's summary does.
    scenario = load_scenario("room_tour", ["duration_s=6.0"])
    trace = simulate([scenario.with_estimator("raw"), scenario], metrics=True)
    from mhi_mujoco.loop.metrics import summarize

    for streamed, whole in zip(trace.metrics, summarize(trace), strict=True):
        assert streamed["penetration_max_m"] > 0.002  # the south wall was pressed
        for key, value in whole.items():
            if isinstance(value, float):
                assert streamed[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            else:
                assert streamed[key] == value, key


def test_a_failed_trial_has_no_tour_and_the_others_keep_theirs():
    import dataclasses

    from mhi_mujoco.analysis.tour_metrics import tour_metrics
    from mhi_mujoco.physics.failures import Failure
    from mhi_mujoco.studies.run import format_summary, run_summary

    scenario = load_scenario("room_tour", ["duration_s=3.0"])
    trace = simulate([scenario.with_estimator("raw"), scenario])
    tick = 1500
    blanked = {}
    for name in ("platform_true", "odometry", "estimate", "ee_estimate", "ee_true", "force",
                 "proxy", "proxy_true", "force_true", "depth_true", "depth_estimate",
                 "contacts"):  # fmt: skip
        array = getattr(trace, name).copy()
        array[1, tick:] = np.nan  # what the engine does to a trial that diverged
        blanked[name] = array
    phase = trace.phase.copy()
    phase[1, tick:] = -1
    failed = dataclasses.replace(
        trace, failures=(Failure(1, tick, 1.5, "a test"),), phase=phase, **blanked
    )
    tours = tour_metrics(failed)
    assert tours[1] is None
    assert tours[0] == tour_metrics(trace)[0]
    summary = run_summary(failed)
    assert summary.trials[1].tour is None
    assert "n/a" in format_summary(summary)
