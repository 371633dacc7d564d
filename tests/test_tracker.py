"""The absolute tracker ([sensing.tracker]) and the fusion estimator's latency handling."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.estimators.base import EstimatorContext, EstimatorInput
from mhi_mujoco.estimators.fusion import TrackerFusion
from mhi_mujoco.estimators.smoother import OdometrySmoother
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.sensing.sensors import SensingCfg
from mhi_mujoco.sensing.timing import TimingCfg
from mhi_mujoco.sensing.tracker import Tracker, TrackerCfg

TH, TM = 1e-3, 1e-2


def test_a_measurement_is_the_pose_when_taken_and_arrives_a_latency_later():
    cfg = TrackerCfg(rate_hz=50.0, latency_s=0.05)
    tracker = Tracker(cfg, TH, 400, np.array([1]), np.zeros((1, 3)))
    tracker.reset()
    arrivals = []
    for tick in range(400):
        pose = np.array([[tick * 1e-3, 0.0, 0.0]])  # x = tick in mm
        tracker.update(tick, pose)
        if tracker.new[0]:
            arrivals.append((tick, tracker.held[0, 0], tracker.time_s[0]))
    assert [a[0] for a in arrivals[:3]] == [50, 70, 90]  # taken every 20 ticks, 50 late
    for tick, x, stamp in arrivals:
        assert stamp == pytest.approx((tick - 50) * TH)  # the stamp: when it was true
        assert x == pytest.approx((tick - 50) * 1e-3)  # the pose then, not now


def test_jitter_keeps_the_order_and_dropouts_lose_about_their_share():
    cfg = TrackerCfg(rate_hz=100.0, latency_s=0.02, latency_jitter_s=0.03, dropout_probability=0.2)
    tracker = Tracker(cfg, TH, 20_000, np.arange(4), np.zeros((4, 3)))
    tracker.reset()
    stamps = [[] for _ in range(4)]
    for tick in range(20_000):
        tracker.update(tick, np.zeros((4, 3)))
        for i in np.flatnonzero(tracker.new):
            stamps[i].append(tracker.time_s[i])
    for s in stamps:
        assert np.all(np.diff(s) > 0)  # in the order taken
        assert len(s) / 2000 == pytest.approx(0.8, abs=0.03)  # 20 % lost


def test_bad_tracker_settings_are_one_line_errors():
    with pytest.raises(ScenarioError, match=r"sensing.tracker.rate_hz"):
        TrackerCfg(rate_hz=-30.0)
    with pytest.raises(ScenarioError, match=r"sensing.tracker.latency_s"):
        TrackerCfg(rate_hz=30.0, latency_s=-0.01)
    with pytest.raises(ScenarioError, match=r"sensing.tracker.rate_hz = 2000"):
        load_scenario(
            "wall_slide", ["sensing.tracker.rate_hz=2000.0", "timing.haptic_period_s=0.002"]
        )


def _context(params=None) -> EstimatorContext:
    return EstimatorContext(
        name="fusion",
        nsim=1,
        timing=TimingCfg(),
        sensing=SensingCfg(),
        max_speed_m_per_s=np.array([0.4]),
        max_yaw_rate_rad_per_s=np.array([1.0]),
        params=params or {},
        seeds=np.array([0]),
        trials=np.array([0]),
    )


def _drive(estimator, latency_s, jitter_s=0.0, offset=(0.05, -0.02), speed=0.4, seconds=4.0):
    """The platform at constant speed along x; odometry offset by a constant drift (every
    TM); a noise-free tracker at 60 Hz, ``latency_s`` (+ uniform jitter) late. Returns
    the estimate's error against the true pose at the end, (3,)."""
    rng = np.random.default_rng(0)
    odometry, new = np.zeros((1, 3)), np.ones(1, dtype=bool)
    odometry_time = np.zeros(1)
    tracker, tracker_new, tracker_time = np.zeros((1, 3)), np.zeros(1, dtype=bool), np.zeros(1)
    inputs = EstimatorInput(
        odometry=odometry, odometry_new=new, odometry_time_s=odometry_time,
        command=np.zeros((1, 3)), wheel_velocity=np.zeros((1, 3)),
        wheel_velocity_new=np.zeros(1, dtype=bool), arm=np.zeros((1, 3)), time_s=0.0, dt=TH,
        tracker=tracker, tracker_new=tracker_new, tracker_time_s=tracker_time,
    )  # fmt: skip

    def true(t):
        return np.array([speed * t, 0.0, 0.0])

    odometry[0] = [*(true(0.0)[:2] + offset), 0.0]
    estimator.reset(inputs)
    pending = []  # (arrival, taken)
    nticks = int(seconds / TH)
    for tick in range(nticks):
        t = tick * TH
        inputs.time_s = t
        new[0] = tick % 10 == 0
        if new[0]:
            odometry[0] = [*(true(t)[:2] + offset), 0.0]
            odometry_time[0] = t
        if tick % 17 == 0:  # about 60 Hz
            pending.append((t + latency_s + rng.uniform(0, jitter_s), t))
        tracker_new[0] = False
        while pending and pending[0][0] <= t + 1e-12:
            _, taken = pending.pop(0)
            tracker[0], tracker_time[0], tracker_new[0] = true(taken), taken, True
        estimate = estimator.update(inputs)
    return estimate[0] - true((nticks - 1) * TH)


def test_replaying_the_odometry_removes_the_latency_error():
    # The smoother's own lag behind a moving platform (exact odometry, no tracker) is the
    # floor; the fusion's error above it is what the latency leaves.
    lag = _drive(OdometrySmoother(_context()), latency_s=10.0, offset=(0.0, 0.0))
    replay = _drive(TrackerFusion(_context()), latency_s=0.08)
    jittered = _drive(TrackerFusion(_context()), latency_s=0.05, jitter_s=0.06)
    ignored = _drive(TrackerFusion(_context({"latency": "ignore"})), latency_s=0.08)
    assert abs(lag[0]) > 1e-3  # the smoother does lag by millimetres at 0.4 m/s
    np.testing.assert_allclose(replay[:2], lag[:2], atol=2e-4)  # 5 cm of drift removed
    np.testing.assert_allclose(jittered[:2], lag[:2], atol=2e-4)
    # Taking the measurement as current leaves the distance walked during the latency.
    assert ignored[0] - lag[0] == pytest.approx(-0.4 * 0.08, abs=2e-3)


def test_without_a_tracker_fusion_is_the_smoother():
    scenario = load_scenario("wall_slide", ["duration_s=2.0"])
    trace = simulate([scenario, scenario.with_estimator("fusion")])
    np.testing.assert_array_equal(trace.force[0], trace.force[1])
    np.testing.assert_array_equal(trace.estimate[0], trace.estimate[1])


def test_the_tracker_reaches_the_estimators_in_a_run():
    scenario = load_scenario(
        "wall_slide",
        ["duration_s=2.0", "sensing.tracker.rate_hz=60.0", "sensing.tracker.latency_s=0.03",
         "sensing.odometry_drift_m_per_s=0.02"],
    )  # fmt: skip
    trace = simulate([scenario.with_estimator("smoother"), scenario.with_estimator("fusion")])
    error = np.linalg.norm(trace.estimate[:, -500:, :2] - trace.platform_true[:, -500:, :2], axis=2)
    # 20 mm/s of drift: 40 mm after 2 s for the smoother, a few mm once fused.
    assert error[0].mean() > 0.03
    assert error[1].mean() < 0.005
    assert dataclasses.replace(scenario.sensing.tracker, rate_hz=0.0).enabled is False


def test_a_lost_measurement_holds_no_later_one_back():
    def mean_latency(dropouts: float) -> float:
        cfg = TrackerCfg(
            rate_hz=100.0, latency_s=0.02, latency_jitter_s=0.2, dropout_probability=dropouts
        )
        tracker = Tracker(cfg, TH, 20_000, np.array([4]), np.zeros((1, 3)))
        tracker.reset()
        late = []
        for tick in range(20_000):
            tracker.update(tick, np.zeros((1, 3)))
            if tracker.new[0]:
                late.append(tick * TH - tracker.time_s[0])
        return float(np.mean(late))

    # Kept in order, a measurement waits for every one taken before it and kept; with
    # nine in ten lost it waits for far fewer (were the lost ones still waited for, the
    # latency would not change: 0.175 s).
    assert mean_latency(0.0) == pytest.approx(0.175, abs=0.01)
    assert mean_latency(0.9) < mean_latency(0.0) - 0.03


def test_a_tracker_faster_than_the_odometry_is_not_compared_with_stale_odometry():
    # No latency: each measurement is newer than the newest odometry sample (up to TM).
    lag = _drive(OdometrySmoother(_context()), latency_s=10.0, offset=(0.0, 0.0))
    fused = _drive(TrackerFusion(_context()), latency_s=0.0)
    np.testing.assert_allclose(fused[:2], lag[:2], atol=3e-4)


def test_the_fusion_buffer_must_reach_back_past_the_tracker_delay():
    context = dataclasses.replace(
        _context({"history_s": 0.05}),
        sensing=SensingCfg(tracker=TrackerCfg(rate_hz=60.0, latency_s=0.05)),
    )
    with pytest.raises(ScenarioError, match=r"estimator\.fusion\.history_s = 0\.05"):
        TrackerFusion(context)
