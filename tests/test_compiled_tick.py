"""The compiled tick (``mhi_mujoco.loop.compiled``) against the Python tick, the reference:
the same traces, bit for bit, wherever every component offers a compiled law; the Python
tick, with the reason, wherever one does not."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.kernels.fuse import CompiledLaw
from mhi_mujoco.loop.engine import build_loop
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.loop.trace import TRACE_FIELDS
from mhi_mujoco.plugins import EstimatorBase, register, unregister
from mhi_mujoco.testing.ticks import trace_differences

ESTIMATORS = ("raw", "smoother", "raw", "smoother")  # two groups, neither consecutive


def trials(name: str, *sets: str, estimators=ESTIMATORS):
    base = load_scenario(name, ["duration_s=0.6", *sets])
    return [base.with_estimator(e).with_seed(7 + i) for i, e in enumerate(estimators)]


def both(scenarios, **run):
    """The traces of the Python tick and of the automatic choice, and the tick it took."""
    options = {"keep": None, "metrics": True, "display_rate_hz": 60.0} | run
    python = build_loop(scenarios, nthread=1, tick="python").run(**options)
    loop = build_loop(scenarios, nthread=1, tick="auto")
    return python, loop.run(**options), loop.tick_used


def assert_same(a, b) -> None:
    assert not trace_differences(a, b)


@pytest.mark.parametrize(
    "name, sets",
    [
        ("wall_slide", ()),
        ("wall_tap", ("platform.control=position_on_odometry",)),
        ("wall_press", ()),
        ("free_walk", ()),
        (
            "wall_slide",
            (
                "sensing.odometry_noise_m=0.0005",
                "sensing.odometry_yaw_noise_rad=0.002",
                "sensing.wheel_velocity_noise_m_per_s=0.001",
                "sensing.odometry_drift_m_per_s=0.002",
                "sensing.odometry_yaw_wrap=true",
            ),
        ),
    ],
)
def test_the_compiled_tick_gives_the_python_ticks_trace_bit_for_bit(name, sets):
    python, compiled, used = both(trials(name, *sets))
    assert used == "compiled"
    assert_same(python, compiled)


def test_the_metrics_alone_are_the_same_bit_for_bit():
    python, compiled, used = both(trials("wall_slide"), keep=(), display_rate_hz=None)
    assert used == "compiled"
    assert python.metrics == compiled.metrics


@pytest.mark.parametrize(
    "name, sets, estimators, reason",
    [
        ("faults", (), ESTIMATORS, "faults are injected"),
        ("wall_slide", ("sensing.odometry_scale_error=0.01",), ESTIMATORS, "sensor 'odometry'"),
        ("wall_slide", (), ("raw", "kalman"), "estimator 'kalman' has no compiled law"),
    ],
)
def test_a_run_a_component_cannot_compile_keeps_the_python_tick(name, sets, estimators, reason):
    scenarios = trials(name, *sets, estimators=estimators)
    loop = build_loop(scenarios, nthread=1, tick="auto")
    loop.run(keep=(), metrics=True)
    assert loop.tick_used.startswith("python (") and reason in loop.tick_used
    with pytest.raises(ScenarioError, match=r"tick = 'compiled': this run cannot take it \("):
        build_loop(scenarios, nthread=1, tick="compiled").run(keep=(), metrics=True)


def test_an_unknown_tick_is_refused(monkeypatch):
    with pytest.raises(ScenarioError, match=r"tick = 'fast': must be one of"):
        build_loop(trials("wall_slide")[:1], tick="fast")
    monkeypatch.setenv("MHI_MUJOCO_TICK", "quick")
    with pytest.raises(ScenarioError, match=r"MHI_MUJOCO_TICK = 'quick': must be one of"):
        build_loop(trials("wall_slide")[:1])


def test_the_environment_sets_the_tick_of_the_runs_that_choose_none(monkeypatch):
    monkeypatch.setenv("MHI_MUJOCO_TICK", "auto")
    loop = build_loop(trials("wall_slide")[:2])
    loop.run(keep=(), metrics=True)
    assert loop.tick_used == "compiled"
    monkeypatch.setenv("MHI_MUJOCO_TICK", "python")
    loop = build_loop(trials("wall_slide")[:2])
    loop.run(keep=(), metrics=True)
    assert loop.tick_used == "python (tick = 'python')"


@numba.njit(cache=False)
def _breaking_law(tick, time_s, odometry, pose, at):
    for i in range(pose.shape[0]):
        for j in range(3):
            pose[i, j] = odometry[i, j]
    if tick >= at:
        pose[0, 0] = np.nan


class _BreaksAtTick(EstimatorBase):
    """The odometry until tick 250, then NaN for its first trial (a plug-in's bug)."""

    def __init__(self, context):
        self.pose = np.zeros((context.nsim, 3))

    def reset(self, inputs):
        self.pose[:] = inputs.odometry

    def update(self, inputs):
        self.pose[:] = inputs.odometry
        if round(inputs.time_s / inputs.dt) >= 250:
            self.pose[0, 0] = np.nan
        return self.pose

    def compiled_law(self, inputs):
        return CompiledLaw(_breaking_law, (inputs.odometry, self.pose, 250), output=self.pose)


@pytest.fixture
def breaking_estimator():
    register("estimator", "breaks_at_250", _BreaksAtTick)
    yield "breaks_at_250"
    unregister("estimator", "breaks_at_250")


def test_a_non_finite_estimate_fails_its_trials_alike_on_both_ticks(breaking_estimator):
    scenarios = trials("wall_slide", estimators=("smoother", breaking_estimator, "raw"))
    python, compiled, used = both(scenarios)
    assert used == "compiled"  # until the estimate broke; then the Python tick
    assert [(f.trial, f.tick, f.source) for f in python.failures] == [(1, 250, "estimator")]
    assert_same(python, compiled)


def test_a_diverging_trial_fails_alike_on_both_ticks(monkeypatch):
    from mhi_mujoco.loop import engine

    original = engine.ClosedLoop.__init__

    def init(self, scenarios, **options):  # trial 1's hand servo gets an absurd gear
        original(self, scenarios, **options)
        self.batch.expand("actuator_gear")[1, self.layout.hand_actuators[0], 0] = 1e30

    monkeypatch.setattr(engine.ClosedLoop, "__init__", init)
    python, compiled, used = both(trials("wall_slide"))
    assert used == "compiled"
    assert [f.trial for f in python.failures] == [1]
    assert_same(python, compiled)


def test_a_chunked_run_gives_the_same_chunks_on_both_ticks():
    """``run``'s streaming path (chunks of the trace handed on while the batch runs) on
    the compiled tick, against the Python tick's."""
    scenarios = trials("wall_slide")

    def chunks(tick: str):
        got = []

        def keep(start, chunk):
            series = {f: getattr(chunk, f) for f in TRACE_FIELDS if getattr(chunk, f) is not None}
            got.append((start, {f: np.array(a) for f, a in series.items()}))

        loop = build_loop(scenarios, nthread=1, tick=tick)
        trace = loop.run(keep=None, metrics=True, chunk_ticks=137, on_chunk=keep)
        return loop.tick_used, got, trace.metrics

    (_, python, metrics), (used, compiled, compiled_metrics) = chunks("python"), chunks("auto")
    assert used == "compiled" and len(python) == len(compiled) > 1
    for (start, a), (other, b) in zip(python, compiled, strict=True):
        assert start == other and a.keys() == b.keys()
        for field in a:
            assert np.array_equal(a[field], b[field], equal_nan=True), (start, field)
    assert metrics == compiled_metrics
