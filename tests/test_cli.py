import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rrd import read_series, read_static_text

from mhi_mujoco.cli import main

SHORT = ["--set", "duration_s=2.0"]


def run_cli(*args: str) -> int:
    return main(list(args))


@pytest.mark.parametrize("scenario", ["wall_press", "wall_slide", "free_walk"])
def test_every_scenario_runs_and_its_recording_reads_back(tmp_path, capsys, scenario):
    out = tmp_path / "out"
    assert run_cli("run", scenario, "--out", str(out), *SHORT) == 0
    printed = capsys.readouterr().out
    assert scenario in printed and "real time" in printed
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "estimator", "gain_K", "seed", "duration_s", "realtime_factor"):
        assert key in summary
    assert summary["duration_s"] == pytest.approx(2.0)
    assert summary["realtime_factor"] > 0
    metrics = summary["metrics"]
    for key in (
        "estimate_error_max_m",
        "estimate_error_rms_m",
        "estimate_error_bound_m",
        "penetration_max_m",
        "force_max_n",
        "force_jump_max_n",
        "vibration_rms_n",
    ):
        assert key in metrics

    series = read_series(out / "run.rrd")
    label = summary["estimator"]
    for entity in (
        "platform/odometry/x",
        "platform/estimate/x",
        "platform/true/x",
        "end_effector/estimate/x",
        "end_effector/true/x",
        "wall/penetration/true",
        "wall/force/x",
        "wall/force/magnitude",
    ):
        time, values = series[f"/{label}/{entity}"]
        assert len(time) == 2000  # every haptic tick of 2 s at 1 kHz
        np.testing.assert_allclose(np.diff(time), 0.001, atol=1e-9)
        assert np.all(np.isfinite(values))
    _, force = series[f"/{label}/wall/force/magnitude"]
    assert force.max() == pytest.approx(metrics["force_max_n"], rel=1e-12)
    _, odometry = series[f"/{label}/platform/odometry/x"]
    # Held between odometry samples: constant within each 10-tick period.
    assert np.all(odometry.reshape(-1, 10) == odometry.reshape(-1, 10)[:, :1])
    assert "[wall]" in read_static_text(out / "run.rrd")["/scenario"]


def test_rerun_verifies_the_recording(tmp_path):
    out = tmp_path / "out"
    assert run_cli("run", "wall_slide", "--out", str(out), "--set", "duration_s=0.5") == 0
    result = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "verify", str(out / "run.rrd")],
        capture_output=True,
        text=True,
        env={**os.environ, "RERUN_ANALYTICS": "false"},
    )
    assert result.returncode == 0, result.stderr


def test_gain_prints_table_1_value(capsys):
    assert run_cli("gain", "--th", "0.001", "--tm", "0.01", "--vm", "0.4", "--dh", "0.00001") == 0
    assert capsys.readouterr().out.strip() == "0.4507"


def test_impossible_gain_is_a_one_line_error(capsys):
    assert run_cli("gain", "--th", "0.01", "--tm", "0.001") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "TM = 0.001 s is shorter than TH" in err


def test_list_shows_every_scenario_with_one_line(capsys):
    assert run_cli("list") == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert sorted(line.split()[0] for line in lines) == ["free_walk", "wall_press", "wall_slide"]


def test_seed_and_estimator_options_reach_the_summary(tmp_path):
    out = tmp_path / "out"
    assert (
        run_cli(
            "run",
            "wall_slide",
            "--out",
            str(out),
            "--estimator",
            "raw",
            "--seed",
            "4",
            "--set",
            "duration_s=0.3",
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["estimator"], summary["seed"], summary["gain_K"]) == ("raw", 4, None)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "wall.stifness_n_per_mm=1"], "unknown key 'wall.stifness_n_per_mm'"),
        (["--set", "wall.stiffness_n_per_mm=-1"], "wall.stiffness_n_per_mm = -1.0"),
        (["--set", "timing.haptic_period_s=0"], "timing.haptic_period_s = 0.0: must be > 0"),
        (["--set", "timing.physics_timestep_s=0.0003"], "is not an integer multiple"),
        (["--set", "estimator.gain=1.5"], "K must be in (0, 1]"),
        (["--set", "sensing.encoder_quantum_m=0.01"], "not below VM·TM"),
        (["--set", "model=missing.xml"], "model = 'missing.xml': no such file"),
        (["--estimator", "kalman"], "'kalman' is not an estimator; choose from raw, smoother"),
        (["--estimator", "raw,kalman"], "'kalman' is not an estimator"),
        (["--estimator", "raw,raw"], "each estimator may appear once"),
        (["--display-rate", "0"], "display rate = 0.0 Hz: must be in (0, 10000]"),
        (["--set", "seed=x"], "seed = 'x': must be an integer"),
    ],
)
def test_bad_input_is_one_line_nonzero_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert run_cli("run", "wall_slide", "--out", str(out), *args) == 1
    err = capsys.readouterr().err
    assert err.startswith("mhi-mujoco: error: ") and err.count("\n") == 1
    assert message in err
    assert not out.exists()


def test_a_diverging_run_leaves_no_output(tmp_path, capsys):
    model = (
        (Path(__file__).parents[1] / "models" / "mhi.xml")
        .read_text()
        .replace('gear="1 0 0 0 0 0" kp="300"', 'gear="1e30 0 0 0 0 0" kp="300"', 1)
    )
    (tmp_path / "diverging.xml").write_text(model)
    (tmp_path / "diverge.toml").write_text('model = "diverging.xml"\nduration_s = 0.5\n')
    out = tmp_path / "out"
    assert run_cli("run", str(tmp_path / "diverge.toml"), "--out", str(out)) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "diverged" in err and "BADQACC" in err
    assert not out.exists()


def test_existing_results_are_kept_unless_forced(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("precious")
    (out / "notes.txt").write_text("mine")
    assert run_cli("run", "wall_slide", "--out", str(out), "--set", "duration_s=0.2") == 1
    assert "pass --force" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == "precious"
    assert (
        run_cli("run", "wall_slide", "--out", str(out), "--set", "duration_s=0.2", "--force") == 0
    )
    assert json.loads((out / "summary.json").read_text())["scenario"] == "wall_slide"
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "run.rrd", "summary.json"]


def test_console_script_reports_errors_without_traceback(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mhi_mujoco",
            "run",
            "wall_slide",
            "--out",
            str(tmp_path / "o"),
            "--set",
            "wall.bogus=1",
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 1
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1
