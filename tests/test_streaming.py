"""A run streamed chunk by chunk: the loop's chunks, the reductions and the recording
written as it goes, against the whole trace."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from rrd import read_series

from mhi_mujoco.analysis.leaderboard import estimate_lag, headline_measures
from mhi_mujoco.analysis.streaming import StreamingLag
from mhi_mujoco.loop.engine import ClosedLoop, simulate
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.loop.trace import DISPLAY_RATE_HZ, TRACE_FIELDS
from mhi_mujoco.studies.run import run_scenarios


def pair(duration_s: float):
    scenario = load_scenario("wall_slide", [f"duration_s={duration_s}"])
    return [scenario.with_estimator("raw"), scenario.with_estimator("smoother")]


def chunked(loop: ClosedLoop, size: int, **options):
    """The run's trace and its chunks' series and frames, copied as they came."""
    pieces = []

    def keep(start, chunk):
        series = {
            n: getattr(chunk, n).copy() for n in TRACE_FIELDS if getattr(chunk, n) is not None
        }
        frames = chunk.frames and {
            f.name: np.copy(getattr(chunk.frames, f.name)) for f in dataclasses.fields(chunk.frames)
        }
        pieces.append((start, chunk.time_s.copy(), series, frames))

    trace = loop.run(chunk_ticks=size, on_chunk=keep, **options)
    return trace, pieces


@pytest.mark.parametrize("size", [1, 37, 400, 5000])
def test_the_chunks_are_the_whole_trace_cut(size):
    scenarios = pair(0.6)
    whole = simulate(scenarios, display_rate_hz=DISPLAY_RATE_HZ, metrics=True)
    trace, pieces = chunked(
        ClosedLoop(scenarios), size, display_rate_hz=DISPLAY_RATE_HZ, metrics=True
    )
    assert [p[0] for p in pieces] == list(range(0, len(whole.time_s), size))
    np.testing.assert_array_equal(np.concatenate([p[1] for p in pieces]), whole.time_s)
    for name in TRACE_FIELDS:
        if getattr(whole, name) is None:
            assert name not in pieces[0][2]
            continue
        joined = np.concatenate([p[2][name] for p in pieces], axis=1)
        np.testing.assert_array_equal(joined, getattr(whole, name), err_msg=name)
        assert getattr(trace, name) is None  # the returned trace keeps no series
    for field in ("xpos", "xquat", "qpos", "mocap_pos", "mocap_quat", "time_s"):
        joined = np.concatenate([p[3][field] for p in pieces], axis=-1 if field == "time_s" else 1)
        np.testing.assert_array_equal(joined, getattr(whole.frames, field), err_msg=field)
    ticks = np.concatenate([p[3]["tick"] + p[0] for p in pieces])  # counted from the chunk
    np.testing.assert_array_equal(ticks, whole.frames.tick)
    assert trace.frames is None and trace.metrics == whole.metrics


def test_a_failed_trials_chunks_are_blanked_from_its_failure_on():
    scenarios = pair(0.5)
    loop = ClosedLoop([scenarios[0], scenarios[1]])
    loop.batch.expand("actuator_gear")[1, loop.layout.hand_actuators[0], 0] = 1e30
    trace, pieces = chunked(loop, 3)
    (failure,) = trace.failures
    force = np.concatenate([p[2]["force"] for p in pieces], axis=1)
    phase = np.concatenate([p[2]["phase"] for p in pieces], axis=1)
    assert np.isnan(force[1, failure.tick :]).all() and not np.isnan(force[1, : failure.tick]).any()
    assert (phase[1, failure.tick :] == -1).all() and not np.isnan(force[0]).any()


def test_chunking_needs_both_options():
    loop = ClosedLoop(pair(0.1)[:1])
    with pytest.raises(ValueError, match="come together"):
        loop.run(chunk_ticks=10)
    with pytest.raises(ValueError, match="at least 1"):
        loop.run(chunk_ticks=0, on_chunk=lambda start, chunk: None)


@pytest.mark.parametrize("size", [1, 7, 49, 50, 51, 333, 2000])
def test_the_streaming_lag_is_the_lag(size):
    rng = np.random.default_rng(3)
    nticks, period = 2000, 1e-3
    t = np.arange(nticks) * period
    truth = np.stack([np.sin(3 * t), np.cos(2 * t), 0 * t], axis=1)[None].repeat(4, axis=0)
    estimate = np.roll(truth, 7, axis=1) + 1e-4 * rng.standard_normal(truth.shape)
    truth[2] = 0.3  # never moves: no lag
    estimate[3, 1500] = np.nan  # a failed trial
    lag = StreamingLag(4, nticks, period)
    for start in range(0, nticks, size):
        lag.update(estimate[:, start : start + size], truth[:, start : start + size])
    expected = estimate_lag(estimate, truth, period)
    assert np.isnan(expected[2:]).all()
    np.testing.assert_allclose(lag.finish(), expected, rtol=1e-12, atol=0)


@pytest.fixture(scope="module")
def streamed_and_whole(tmp_path_factory):
    """The same short comparison run streamed (in small chunks) and from the whole trace."""
    import mhi_mujoco.studies.run as run

    scenarios = pair(2.0)
    out = tmp_path_factory.mktemp("streamed")
    size = run.CHUNK_TICKS
    run.CHUNK_TICKS = 450  # chunks end inside contacts
    try:
        streamed = run_scenarios(scenarios, out, force=True)
    finally:
        run.CHUNK_TICKS = size
    whole_out = tmp_path_factory.mktemp("whole")
    summary, writers = run._whole_run(scenarios, whole_out, 0, run.SceneCfg(), ())
    from mhi_mujoco.outputs.files import write_all

    write_all(writers, folder=whole_out)
    return out, streamed, whole_out, summary


def test_a_streamed_summary_is_the_whole_traces(streamed_and_whole):
    out, _, whole_out, _ = streamed_and_whole

    def rows(folder):
        summary = json.loads((folder / "summary.json").read_text())
        board = json.loads((folder / "leaderboard.json").read_text())
        return [t["metrics"] for t in summary["trials"]] + board["estimators"]

    for got, expected in zip(rows(out), rows(whole_out), strict=True):
        assert got.keys() == expected.keys()
        for key, value in expected.items():
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-9, abs=0), key
            else:
                assert got[key] == value, key
    assert not list(out.glob(".*.tmp"))  # the streamed recording was renamed in place


def test_a_streamed_recording_draws_what_the_whole_one_does(streamed_and_whole):
    out, _, whole_out, _ = streamed_and_whole
    streamed, whole = read_series(out / "run.rrd"), read_series(whole_out / "run.rrd")
    assert streamed.keys() == whole.keys()
    for entity, (time, values) in whole.items():
        got_time, got = streamed[entity]
        if "odometry_updates" in entity or entity.startswith("/bound"):
            np.testing.assert_array_equal(got_time, time, err_msg=entity)
            np.testing.assert_allclose(got, values, rtol=1e-12, atol=1e-15, err_msg=entity)
            continue
        # Every sample the whole recording keeps is drawn by the streamed one, which
        # keeps a few more (the chunks' edges).
        assert set(np.round(time, 9)) <= set(np.round(got_time, 9)), entity
        span = np.ptp(values[np.isfinite(values)]) if np.isfinite(values).any() else 0.0
        drawn = np.interp(time, got_time, got)
        np.testing.assert_allclose(drawn, values, rtol=0, atol=1e-6 * span + 1e-12, err_msg=entity)


@pytest.mark.parametrize("name", ["wall_slide", "faults"])
def test_the_streamed_headline_and_events_are_the_whole_traces(name):
    from mhi_mujoco.analysis.events import trial_events
    from mhi_mujoco.analysis.streaming import RunReduction

    scenario = load_scenario(name, ["duration_s=3"])
    scenarios = [scenario.with_estimator("raw"), scenario.with_estimator("smoother")]
    whole = simulate(scenarios)
    reduction = RunReduction(2, len(whole.time_s), 1e-3)
    trace = ClosedLoop(scenarios).run(chunk_ticks=256, on_chunk=reduction.update)
    got, expected = reduction.headline(trace), headline_measures(whole)
    for row, want in zip(got, expected, strict=True):
        assert row == pytest.approx(want, rel=1e-12)
    events = [trial_events(whole, k) for k in range(2)]
    assert [reduction.events(trace, k) for k in range(2)] == events
    assert len({e.text.split(" (")[0] for trial in events for e in trial}) > 4


def peak_rss_mb(duration_s: float, out) -> float:
    """The peak resident memory [MB] of ``mhi-mujoco run`` in a child process."""
    command = [
        sys.executable, "-c",
        "import resource, sys; from mhi_mujoco.cli import main; code = main(sys.argv[1:]); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(code)",
        "run", "wall_slide", "--estimator", "raw,smoother", "--set", f"duration_s={duration_s}",
        "--out", str(out), "--force",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, check=True)
    return int(result.stdout.strip().splitlines()[-1]) / 1024  # Linux: kB


@pytest.mark.slow
def test_memory_does_not_grow_with_the_simulated_time(tmp_path):
    # Kept whole, the trace made the longer run peak 26 MB above the shorter one (and a
    # 320 s run 225 MB above a 20 s one); streamed, only the per-tick scalars the
    # summary needs whole grow (a few MB here, within the runs' own spread).
    short = peak_rss_mb(10, tmp_path / "short")
    long = peak_rss_mb(80, tmp_path / "long")
    assert long - short < 15.0, (short, long)
