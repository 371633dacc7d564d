import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader
from rrd import read_columns, read_series, read_static_text

from mhi_mujoco.cli import main

SHORT = ["--set", "duration_s=2.0"]


def run_cli(*args: str) -> int:
    return main(list(args))


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["wall_press", "wall_slide", "free_walk", "faults"])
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
        # On the haptic clock (1 kHz) from the first tick to the last of the 2 s, at
        # the rate the series needs (tests/test_recording.py checks what they draw).
        ticks = time / 0.001
        np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
        assert time[0] == 0.0 and time[-1] == pytest.approx(1.999, abs=1e-9)
        assert np.all(np.isfinite(values))
    _, force = series[f"/{label}/wall/force/magnitude"]
    assert force.max() == pytest.approx(metrics["force_max_n"], rel=1e-12)
    time, odometry = series[f"/{label}/platform/odometry/x"]
    # Held between odometry samples: it changes only at the start of a 10-tick period.
    changes = np.round(time[1:][np.diff(odometry) != 0] / 0.001).astype(int)
    assert len(changes) > 10 and np.all(changes % 10 == 0)
    assert "[wall]" in read_static_text(out / "run.rrd")["/scenario"]


@pytest.mark.slow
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


def test_list_shows_every_scenario_with_one_line_then_the_estimators_and_sweeps(capsys):
    assert run_cli("list") == 0
    scenarios, estimators, sweeps = capsys.readouterr().out.strip().split("\n\n")
    lines = scenarios.splitlines()
    names = sorted(line.split()[0] for line in lines)
    kinds = {line.split(":")[0] for line in estimators.splitlines() if not line.startswith(" ")}
    assert {"estimators", "renderers", "operators", "platform controllers", "measures"} <= kinds
    head = estimators.splitlines()[0]
    assert head.startswith("estimators:") and head.split(":", 1)[1].strip().startswith(
        "raw, smoother, interpolate,"
    )
    assert names == [
        "corridor_tour", "faults", "free_walk", "paper_table2", "paper_table2_matched",
        "paper_table2_taps", "room_tour", "wall_press", "wall_slide", "wall_tap",
    ]  # fmt: skip
    for experiment in ("paper_table2 ", "paper_table2_matched", "paper_table2_taps"):
        assert "(experiment)" in next(line for line in lines if line.startswith(experiment))
    title, *sweep_lines = sweeps.splitlines()
    assert title.startswith("sweeps")
    assert [line.split()[0] for line in sweep_lines] == [
        "gain", "population_coverage", "prior", "quantization", "rates", "replication",
        "sensitivity", "zwidth", "zwidth_exact", "zwidth_onset",
    ]  # fmt: skip
    assert all("invalid" not in line for line in sweep_lines)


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
        (["--estimator", "kalmn"], "'kalmn' is not an estimator; choose from raw, smoother"),
        (["--estimator", "raw,kalmn"], "'kalmn' is not an estimator"),
        (["--set", "estimator.name=kalmn"], "not a registered estimator; registered: raw"),
        (["--set", "estimator.smoother.gian=0.3"], "unknown key 'estimator.smoother.gian'"),
        (["--set", "estimator.smoother.gain=2"], "estimator.smoother.gain = 2.0"),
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
    assert err.count("\n") == 1 and "diverged" in err and re.search("BADQ(ACC|POS|VEL)", err)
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
    assert sorted(p.name for p in out.iterdir()) == [
        ".mhi-mujoco-files.json",
        "notes.txt",
        "run.rrd",
        "summary.json",
    ]


def test_force_removes_what_an_earlier_run_wrote_and_nothing_else(tmp_path):
    """A leaderboard's files do not stay beside a plain run's results that replace them
    (the folder's manifest lists what each run wrote); the user's own file does."""
    out = tmp_path / "out"
    short = ("--set", "duration_s=0.2", "--out", str(out))
    assert run_cli("run", "wall_slide", "--estimator", "raw,smoother", *short) == 0
    assert (out / "leaderboard.json").exists() and (out / "pareto.png").exists()
    (out / "notes.txt").write_text("mine")
    assert run_cli("run", "wall_slide", "--estimator", "raw", *short, "--force") == 0
    assert sorted(p.name for p in out.iterdir()) == [
        ".mhi-mujoco-files.json",
        "notes.txt",
        "run.rrd",
        "summary.json",
    ]
    manifest = json.loads((out / ".mhi-mujoco-files.json").read_text())
    assert manifest["files"] == ["run.rrd", "summary.json"]


@pytest.mark.slow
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


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "out"
    assert (
        main(["run", "scenarios/wall_slide.toml", "--estimator", "raw,smoother", "--out", str(out)])
        == 0
    )
    return out


@pytest.mark.slow
def test_comparison_writes_one_recording_with_a_subtree_per_estimator(comparison):
    series = read_series(comparison / "run.rrd")
    for label in ("raw", "smoother"):
        assert f"/{label}/wall/force/magnitude" in series
        assert f"/{label}/along_normal/platform/estimate" in series
    # Same operator and seed: the two trials follow the very same reference.
    for axis in "xyz":
        raw = series[f"/raw/operator/reference/{axis}"][1]
        smoother = series[f"/smoother/operator/reference/{axis}"][1]
        np.testing.assert_array_equal(raw, smoother)
    # ... and differ in what they render.
    assert not np.array_equal(
        series["/raw/wall/force/magnitude"][1], series["/smoother/wall/force/magnitude"][1]
    )


def test_comparison_summary_lists_both_trials(comparison):
    summary = json.loads((comparison / "summary.json").read_text())
    trials = {t["estimator"]: t for t in summary["trials"]}
    assert set(trials) == {"raw", "smoother"}
    assert trials["raw"]["gain_K"] is None
    assert trials["smoother"]["gain_K"] == pytest.approx(0.4507, abs=1e-4)
    assert summary["estimator"] == "raw" and summary["metrics"] == trials["raw"]["metrics"]
    # The paper's claim, in this run: smoothing lowers the force steps.
    smoother, raw = trials["smoother"]["metrics"], trials["raw"]["metrics"]
    assert smoother["force_jump_max_n"] < raw["force_jump_max_n"]


def test_comparison_recording_has_the_layout_and_says_how_it_was_made(comparison):
    reader = RrdReader(comparison / "run.rrd")
    assert len(reader.blueprints()) == 1
    names = set()
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names.update(v[0] for v in batch.column("ViewBlueprint:display_name").to_pylist())
    assert {"MHI", "events"} <= names
    assert sum(name.startswith(("(a)", "(b)", "(c)", "(d)")) for name in names) == 4

    properties = {}
    for chunk in reader.stream():
        if chunk.entity_path == "/__properties/mhi":
            batch = chunk.to_record_batch()
            properties = {n: batch.column(n).to_pylist()[0] for n in batch.schema.names[1:]}
    assert properties["estimators"] == ["raw", "smoother"]
    assert properties["seed"] == [0, 0]
    assert properties["gain_K"][1] == pytest.approx(0.4507, abs=1e-4)
    document = read_static_text(comparison / "run.rrd")["/scenario"]
    assert "| smoother | smoother | 0.4507 | 0 |" in document and "[operator]" in document


def test_events_are_text_logs_on_the_timeline(comparison):
    columns = read_columns(comparison / "run.rrd", "/smoother/events")
    texts = [row[0] for row in columns["TextLog:text"]]
    for expected in (
        "phase: approach",
        "phase: press",
        "contact start",
        "phase: slide",
        "contact end",
    ):
        assert any(expected in text for text in texts), expected
    assert {row[0] for row in columns["TextLog:level"]} <= {"INFO", "WARN"}


def test_spawn_without_a_display_is_an_error_before_anything_is_written(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    out = tmp_path / "out"
    assert main(["run", "wall_slide", "--out", str(out), "--spawn"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--spawn: no display" in err
    assert not out.exists()


@pytest.mark.parametrize("where", ["a_file", "under_a_file"])
def test_unwritable_output_folder_is_a_one_line_error(tmp_path, capsys, where):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    out = blocker if where == "a_file" else blocker / "out"
    assert main(["run", "wall_slide", "--out", str(out), "--set", "duration_s=0.1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out {out}" in err
    assert blocker.read_text() == "not a folder"
    assert not list(tmp_path.glob("**/*.rrd"))


def _one_trial_blows_up(monkeypatch, trial: int) -> None:
    """Make one trial of every batch diverge (its hand servo gets an absurd gear)."""
    from mhi_mujoco.loop import engine

    original = engine.ClosedLoop.__init__

    def init(self, scenarios, nthread=0, model=None, **options):
        original(self, scenarios, nthread=nthread, model=model, **options)
        if len(scenarios) > trial:
            self.batch.expand("actuator_gear")[trial, self.layout.hand_actuators[0], 0] = 1e30

    monkeypatch.setattr(engine.ClosedLoop, "__init__", init)


def test_a_comparison_with_a_failed_trial_says_so_and_keeps_the_other(
    tmp_path, capsys, monkeypatch
):
    _one_trial_blows_up(monkeypatch, trial=0)
    out = tmp_path / "out"
    code = main(
        [
            "run",
            "wall_slide",
            "--estimator",
            "raw,smoother",
            "--out",
            str(out),
            "--set",
            "duration_s=0.5",
        ]
    )
    assert code == 3  # completed, with failed trials
    err = capsys.readouterr().err
    assert "1 of 2 trials failed" in err
    summary = json.loads((out / "summary.json").read_text())
    assert [f["trial"] for f in summary["failed_trials"]] == [0]
    assert summary["failed_trials"][0]["estimator"] == "raw"
    trials = {t["estimator"]: t for t in summary["trials"]}
    assert all(v is None for v in trials["raw"]["metrics"].values())
    assert trials["smoother"]["metrics"]["force_max_n"] is not None
    texts = [row[0] for row in read_columns(out / "run.rrd", "/raw/events")["TextLog:text"]]
    assert any("trial failed" in t for t in texts)


def test_an_empty_scenario_file_runs_the_defaults_and_says_so(tmp_path, capsys):
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    out = tmp_path / "out"
    assert run_cli("run", str(empty), "--out", str(out), "--set", "duration_s=0.1") == 0
    err = capsys.readouterr().err
    assert f"{empty} is empty: running the default scenario" in err
    assert (out / "summary.json").is_file()


@pytest.mark.slow
def test_estimator_all_writes_the_leaderboard_with_every_estimator(tmp_path, capsys):
    from mhi_mujoco.estimators import registered_estimators

    out = tmp_path / "board"
    assert run_cli("run", "wall_slide", "--estimator", "all", "--out", str(out), *SHORT) == 0
    for name in ("summary.json", "run.rrd", "leaderboard.json", "leaderboard.csv", "pareto.png"):
        assert (out / name).stat().st_size > 0, name
    board = json.loads((out / "leaderboard.json").read_text())
    rows = {row["estimator"]: row for row in board["estimators"]}
    assert list(rows) == list(registered_estimators())
    assert [name for name, row in rows.items() if row["oracle"]] == ["oracle"]
    assert "oracle" not in board["pareto_front"]  # a bound is not a contender
    # The oracle's error is the encoders' quantization alone: at most δH·√3/2 = 8.7 µm.
    assert rows["oracle"]["estimate_error_max_m"] <= 1e-5 * np.sqrt(3) / 2 * (1 + 1e-6)
    assert rows["raw"]["estimate_error_max_m"] > 100 * rows["oracle"]["estimate_error_max_m"]
    header = (out / "leaderboard.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["estimator", "renderer", "oracle", "gain_K"] and header[-2:] == [
        "felt_vibration_n",
        "lag_s",
    ]
    assert "oracle (bound)" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["run", "experiment", "sweep"])
def test_a_negative_thread_count_is_refused_with_the_option_named(command, capsys):
    target = {"run": "wall_slide", "experiment": "paper_table2", "sweep": "gain"}[command]
    with pytest.raises(SystemExit) as exit_info:
        main([command, target, "--nthread", "-3"])
    assert exit_info.value.code == 2  # argparse's usage error
    assert "--nthread: -3: must be >= 0 (0 uses every core)" in capsys.readouterr().err


def test_a_closed_pipe_ends_quietly_with_everything_written():
    # `mhi-mujoco list | head -1`: the reader is gone before the command prints (its end of
    # the pipe closed at once, while the command is still importing), so every write fails.
    cli = subprocess.Popen(
        [sys.executable, "-m", "mhi_mujoco", "list"], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )  # fmt: skip
    cli.stdout.close()
    with cli.stderr:
        err = cli.stderr.read().decode()
    assert cli.wait(timeout=60) == 0, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_an_experiment_without_raw_to_calibrate_on_is_refused_before_it_runs(tmp_path):
    from mhi_mujoco.core.errors import ScenarioError
    from mhi_mujoco.studies.experiment.protocol import load_experiment

    with pytest.raises(ScenarioError, match=r"protocol.conditions = \['smoother', 'kalman'\]"):
        load_experiment("paper_table2", ['protocol.conditions=["smoother","kalman"]'])
    # With a level given there is nothing to calibrate, and the file is fine.
    load_experiment("paper_table2", ['protocol.conditions=["smoother"]', "annoyance.level_n=0.02"])


def test_a_condition_censored_above_for_every_subject_prints_as_a_lower_bound():
    from mhi_mujoco.studies.experiment.report import threshold_cell

    assert threshold_cell({"mean": 1.5, "sem": 0.0, "n": 20, "censored_above": 20}) == "≥ 1.500"
    assert threshold_cell({"mean": 0.9, "sem": 0.08, "n": 20, "censored_above": 2}) == (
        "0.900 ± 0.080"
    )


@pytest.mark.slow
def test_a_cold_kernel_cache_is_reported_and_a_warm_one_is_not(tmp_path):
    """numba's cache decides whether the first run compiles: an empty cache folder lists
    every kernel of the loop; this checkout's cache, after a run, none."""
    code = "from mhi_mujoco import kernels; print(' '.join(kernels.uncompiled()))"
    cold = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "empty")},
        capture_output=True,
        text=True,
        check=True,
    )
    from mhi_mujoco import kernels

    assert cold.stdout.split() == list(kernels.LOOP_KERNELS)
    assert (
        run_cli("run", "wall_press", "--set", "duration_s=0.1", "--out", str(tmp_path / "a")) == 0
    )
    assert kernels.uncompiled() == ()


def test_the_first_run_says_it_compiles_and_what_that_does_to_its_speed(
    tmp_path, capsys, monkeypatch
):
    from mhi_mujoco import kernels

    monkeypatch.setattr(kernels, "uncompiled", lambda names: names[:1])  # a cold cache
    assert run_cli("run", "wall_press", "--set", "duration_s=0.1", "--out", str(tmp_path)) == 0
    captured = capsys.readouterr()
    assert "mhi-mujoco: note: compiling the loop's kernels once" in captured.out
    assert "the real-time factor includes compiling the kernels" in captured.out
    monkeypatch.setattr(kernels, "uncompiled", lambda names: ())  # a warm one
    assert (
        run_cli("run", "wall_press", "--set", "duration_s=0.1", "--out", str(tmp_path), "--force")
        == 0
    )
    captured = capsys.readouterr()
    assert "compiling" not in captured.err + captured.out


@pytest.mark.parametrize(
    "command",
    [
        ["run", "room_tour", "--estimator", "raw,smoother,fusion"],
        ["experiment", "paper_table2", "--prior", "prior"],
        ["sweep", "zwidth"],
        ["sweep", "sensitivity"],
        ["sweep", "population_coverage"],
        ["convergence"],
    ],
    ids=lambda c: "-".join(c[:2]),
)
def test_a_dry_run_checks_everything_and_writes_nothing(command, tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli(*command, "--out", str(out), "--dry-run") == 0
    said = capsys.readouterr().out
    assert said.startswith("dry run: ") and "nothing was run or written" in said
    assert not out.exists()


def test_a_dry_run_fails_where_the_command_would_before_its_first_trial(tmp_path, capsys):
    out = tmp_path / "out"
    bad = ["--set", 'protocol.conditions=["smoother","kalman"]']
    assert run_cli("experiment", "paper_table2", *bad, "--out", str(out), "--dry-run") == 1
    assert "has no raw; add raw or give annoyance.level_n" in capsys.readouterr().err
    out.mkdir()
    (out / "results.csv").write_text("mine")
    assert run_cli("sweep", "rates", "--out", str(out), "--dry-run") == 1
    assert "already holds results.csv" in capsys.readouterr().err
    assert run_cli("sweep", "rates", "--out", str(out), "--dry-run", "--force") == 0
    assert (out / "results.csv").read_text() == "mine"


def test_run_refuses_an_unknown_measure_before_any_output(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli("run", "wall_press", "--measure", "felt,nope", "--out", str(out)) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--measure = 'nope': not a registered measure" in err
    assert not out.exists()


def test_a_misspelt_scenario_name_suggests_the_bundled_one(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_cli("run", "wall_slid", "--out", str(out)) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean 'wall_slide'?" in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[operator]\nhand_mas_kg = 0.5\n", "unknown key 'operator.hand_mas_kg'"),
        ("[operator]\nhand_mass_kg = -1\n", "operator.hand_mass_kg = -1.0: must be in"),
        ("[operator\nhand_mass_kg = 0.5\n", "not valid TOML"),
    ],
    ids=["unknown-key", "bad-value", "invalid-toml"],
)
def test_an_error_in_a_scenario_file_names_the_file(tmp_path, monkeypatch, capsys, text, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "x.toml").write_text(text)
    assert run_cli("run", "scenarios/x.toml", "--set", "duration_s=1", "--dry-run") == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"mhi-mujoco: error: {Path('scenarios/x.toml')}: ") and message in err


def test_an_error_of_an_override_does_not_blame_the_file(tmp_path, capsys):
    scenario = tmp_path / "x.toml"
    scenario.write_text("[operator]\nhand_mass_kg = 0.5\n")
    bad = ["--set", "operator.hand_mass_kg=-1", "--dry-run"]
    assert run_cli("run", str(scenario), *bad) == 1
    err = capsys.readouterr().err
    assert err == "mhi-mujoco: error: operator.hand_mass_kg = -1.0: must be in [0.01, 20]\n"
    assert run_cli("run", "wall_slide", *bad) == 1
    assert "wall_slide" not in capsys.readouterr().err
