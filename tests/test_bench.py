import json

import numpy as np
import pytest

from mhi_mujoco.cli import main
from mhi_mujoco.studies import bench


@pytest.mark.slow
def test_bench_runs_with_tiny_sizes_and_writes_its_json(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert (
        main(
            ["bench", "--sizes", "1,2", "--threads", "1", "--duration", "0.05", "--json", str(path)]
        )
        == 0
    )
    assert "real-time factor" in capsys.readouterr().out
    report = json.loads(path.read_text())
    assert [c["nsim"] for c in report["cases"]] == [1, 2]
    for case in report["cases"]:
        assert {"nsim", "nthread", "floor_s", "closed_loop_s", "ratio"} <= set(case)
        assert case["ratio"] == case["closed_loop_s"] / case["floor_s"]
        assert case["frozen_ratio"] == case["closed_loop_s"] / case["frozen_floor_s"]
        assert case["tick"] == "compiled"  # every built-in of wall_slide offers its law
        assert case["python_ratio"] > 0 and case["python_closed_loop_s"] > 0
        assert case["turn_ticks"] == bench.TURN_TICKS
    assert {"without_recording", "with_recording"} <= set(report["realtime_factor"])
    assert report["peak_rss_mb"] > 0 and report["machine"]["cores"] >= 1


def test_bench_rejects_bad_sizes(capsys):
    assert main(["bench", "--sizes", "0"]) == 1
    assert "--sizes '0': every value must be >= 1" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_repeat_reports_the_median_and_spread(tmp_path, capsys):
    import statistics

    path = tmp_path / "bench.json"
    args = ["bench", "--sizes", "1", "--threads", "1", "--duration", "0.05", "--repeat", "3"]
    assert main([*args, "--json", str(path)]) == 0
    assert "(medians)" in capsys.readouterr().out
    (case,) = json.loads(path.read_text())["cases"]
    assert case["repeat"] == 3 and len(case["ratios"]) == 3
    assert case["ratio"] == statistics.median(case["ratios"])
    assert case["ratio_min"] == min(case["ratios"]) <= case["ratio"] <= case["ratio_max"]
    assert case["frozen_ratio_min"] <= case["frozen_ratio"] <= case["frozen_ratio_max"]
    assert case["warmup_s"] > 0  # the kernels' first call, timed apart


def test_a_loaded_machine_is_warned_about(monkeypatch):
    monkeypatch.setattr(bench.os, "getloadavg", lambda: (64.0, 1.0, 1.0))
    monkeypatch.setattr(bench.os, "cpu_count", lambda: 2)
    assert "exceeds the 2 cores" in bench.load_warning()
    monkeypatch.setattr(bench.os, "getloadavg", lambda: (1.0, 1.0, 1.0))
    assert bench.load_warning() is None


def test_bench_rejects_a_zero_repeat(capsys):
    assert main(["bench", "--repeat", "0"]) == 1
    assert "--repeat 0: must be in [1, 100]" in capsys.readouterr().err
    assert main(["bench", "--repeat", "101"]) == 1


def test_the_closed_loop_and_its_floor_are_timed_in_turns():
    # Each of the loop's chunks is followed by the same ticks of the floor: every tick
    # of both, in order, and the floor's time kept out of the loop's.
    from mhi_mujoco.loop.engine import build_loop
    from mhi_mujoco.loop.scenario import load_scenario

    scenarios = [load_scenario("wall_slide", ["duration_s=0.12"])]
    loop, twin = (build_loop(scenarios, nthread=1) for _ in range(2))
    controls = loop.run_controls()
    calls = []
    steps = twin.floor_steps

    def counted(controls):
        floor = steps(controls)

        def timed(start, stop):
            calls.append((start, stop))
            return floor(start, stop)

        return timed

    twin.floor_steps = counted
    closed_s, floor_s = bench._in_turns(loop, twin, controls)
    edges = list(range(0, loop.nticks, bench.TURN_TICKS))
    assert calls == [(a, min(a + bench.TURN_TICKS, loop.nticks)) for a in edges]
    assert closed_s > 0.0 and floor_s > 0.0
    np.testing.assert_array_equal(twin.qpos, loop.qpos)  # the same motion, replayed
