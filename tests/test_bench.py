import json

from mhi_mujoco.cli import main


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
    assert {"without_recording", "with_recording"} <= set(report["realtime_factor"])
    assert report["peak_rss_mb"] > 0 and report["machine"]["cores"] >= 1


def test_bench_rejects_bad_sizes(capsys):
    assert main(["bench", "--sizes", "0"]) == 1
    assert "--sizes '0': every value must be >= 1" in capsys.readouterr().err
