"""The example plug-ins of ``examples/plugins``, installed as a lab would install them.

Each example is a small package with an entry point in its ``pyproject.toml``: an
estimator (the midpoint of the last two odometry samples), a
renderer (a wall with Hannaford and Ryu's passivity controller), a platform controller
(a deadband), an operator (press and hold), a detector (force jerk), a measure (the
force's swing), a sensor with the estimator that reads it (optical flow) and a study
(identifying the device from a trace or a log). The tests lay
each one out as ``pip install`` would (its module and a ``*.dist-info`` holding the
entry points its ``pyproject.toml`` declares) on the path of a fresh process, and run
the real command line there: ``run``, ``sweep`` and ``experiment`` take them by name.
"""

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "plugins"
# Every entry point the examples declare: (group, name).
GROUPS = (
    ("mhi_mujoco.estimators", "midpoint"),
    ("mhi_mujoco.renderers", "passive_wall"),
    ("mhi_mujoco.controllers", "deadband"),
    ("mhi_mujoco.operators", "press_hold"),
    ("mhi_mujoco.detectors", "force_jerk"),
    ("mhi_mujoco.measures", "force_peak_to_peak"),
    ("mhi_mujoco.sensors", "optical_flow"),
    ("mhi_mujoco.estimators", "flow"),
    ("mhi_mujoco.studies", "device_id"),
)


def install_examples(site: Path) -> dict[str, str]:
    """Every example package into ``site`` (module and dist-info with its entry points);
    the environment of a process that sees them."""
    site.mkdir(exist_ok=True)
    for folder in sorted(EXAMPLES.iterdir()):
        project = tomllib.loads((folder / "pyproject.toml").read_text())["project"]
        for module in folder.glob("*.py"):
            shutil.copy(module, site / module.name)
        info = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(
            f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n"
        )
        sections = [
            f"[{group}]\n" + "".join(f"{name} = {target}\n" for name, target in entries.items())
            for group, entries in project["entry-points"].items()
        ]
        (info / "entry_points.txt").write_text("\n".join(sections))
    return {**os.environ, "PYTHONPATH": str(site)}


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> dict[str, str]:
    return install_examples(tmp_path_factory.mktemp("site"))


def cli(env: dict[str, str], cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mhi_mujoco", *args],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
    )


def run_metrics(env, cwd: Path, name: str, *overrides: str, estimator: str = "raw") -> dict:
    args = [a for o in overrides for a in ("--set", o)]
    done = cli(env, cwd, "run", "wall_tap", "--estimator", estimator, "--out", name, *args)
    assert done.returncode == 0, done.stderr
    summary = json.loads((cwd / name / "summary.json").read_text())
    return summary


def test_every_example_declares_one_entry_point_of_its_kind():
    found = []
    for folder in EXAMPLES.iterdir():
        project = tomllib.loads((folder / "pyproject.toml").read_text())["project"]
        found += [
            (group, name) for group, entries in project["entry-points"].items() for name in entries
        ]
    assert sorted(found) == sorted(GROUPS)


def test_list_names_every_installed_example_under_its_kind(env, tmp_path):
    done = cli(env, tmp_path, "list")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    under = {}
    for i, line in enumerate(lines):
        if line.startswith("  plug-ins:"):
            kind = next(k for k in reversed(lines[:i]) if not k.startswith(" ")).split(":")[0]
            under[kind] = line.removeprefix("  plug-ins:").split(", ")
    heading = {
        "mhi_mujoco.estimators": "estimators",
        "mhi_mujoco.renderers": "renderers",
        "mhi_mujoco.controllers": "platform controllers",
        "mhi_mujoco.operators": "operators",
        "mhi_mujoco.detectors": "measures",  # the older group of the measure kind
        "mhi_mujoco.measures": "measures",
        "mhi_mujoco.sensors": "sensors",
        "mhi_mujoco.studies": "studies",
    }
    for group, name in GROUPS:
        assert name in [n.strip() for n in under[heading[group]]], (group, done.stdout)


@pytest.mark.slow
def test_a_measure_plugin_adds_its_column_to_the_summary_and_the_leaderboard(env, tmp_path):
    done = cli(
        env, tmp_path, "run", "wall_slide", "--estimator", "raw,smoother", "--set",
        "duration_s=2", "--measure", "force_peak_to_peak", "--measure", "force_jerk",
        "--out", "p2p",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    raw, smoother = json.loads((tmp_path / "p2p" / "summary.json").read_text())["trials"]
    for trial in (raw, smoother):
        assert list(trial["metrics"])[-2:] == ["force_peak_to_peak", "force_jerk"]
        # a swing of the force in contact: more than its ripple's RMS, less than its peak
        m = trial["metrics"]
        assert m["vibration_rms_n"] < m["force_peak_to_peak"] < m["force_max_n"]
    # the odometry's steps swing the raw force more than the smoothed one
    assert raw["metrics"]["force_peak_to_peak"] > smoother["metrics"]["force_peak_to_peak"]
    header = (tmp_path / "p2p" / "leaderboard.csv").read_text().splitlines()[0].split(",")
    assert "force_peak_to_peak" in header and "force_jerk" in header


@pytest.mark.slow
@pytest.mark.parametrize("folder", sorted(p.name for p in EXAMPLES.iterdir()))
def test_each_example_tests_itself_with_the_pytest_plugin(env, folder):
    """Each package's own CI: its tests, run from its folder with the package installed,
    use mhi-mujoco's pytest plug-in (a component's against its pinned baseline, the study
    on a trace the plug-in runs)."""
    package = EXAMPLES / folder
    tests = "".join(p.read_text() for p in (package / "tests").glob("test_*.py"))
    assert "mhi_baseline" in tests or "mhi_trace" in tests
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
        env=env, cwd=package, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert " passed" in done.stdout and "failed" not in done.stdout


@pytest.mark.slow
def test_a_sensor_plugin_reaches_an_estimator_and_leaves_the_others_alone(env, tmp_path):
    common = ["--estimator", "raw,flow", "--set", "duration_s=2"]
    sensor = ["--set", 'sensors.extra=["optical_flow"]']
    done = cli(env, tmp_path, "run", "wall_slide", *common, *sensor, "--out", "flow")
    assert done.returncode == 0, done.stderr
    raw, flow = json.loads((tmp_path / "flow" / "summary.json").read_text())["trials"]
    assert flow["estimator"] == "flow"
    # 0.1 mm every 5 ms against the wheels' 1 mm every 10 ms: smaller steps, less error
    assert flow["metrics"]["force_jump_max_n"] < 0.5 * raw["metrics"]["force_jump_max_n"]
    assert flow["metrics"]["estimate_error_rms_m"] < 0.5 * raw["metrics"]["estimate_error_rms_m"]
    # the extra sensor changes nothing of the trials that do not read it
    done = cli(
        env,
        tmp_path,
        "run",
        "wall_slide",
        "--set",
        "duration_s=2",
        "--estimator",
        "raw",
        "--out",
        "raw",
    )
    assert done.returncode == 0, done.stderr
    alone = json.loads((tmp_path / "raw" / "summary.json").read_text())["metrics"]
    lag, lag_alone = raw["metrics"].pop("lag_s"), alone.pop("lag_s")
    assert raw["metrics"] == alone
    # the lag's cross-correlation runs over the batch's FFTs: equal to their rounding
    assert lag == pytest.approx(lag_alone, rel=1e-9)
    # the estimator without its sensor: one line naming what to add
    done = cli(env, tmp_path, "run", "wall_slide", *common, "--out", "missing")
    assert done.returncode != 0 and 'sensors.extra = ["optical_flow"]' in done.stderr


@pytest.mark.slow
def test_a_study_plugin_runs_from_its_file_and_from_a_log(env, tmp_path):
    study = EXAMPLES / "device_identification" / "device_id.toml"
    done = cli(env, tmp_path, "sweep", str(study), "--out", "id")
    assert done.returncode == 0, done.stderr
    found = json.loads((tmp_path / "id" / "identified.json").read_text())
    assert len(found["fits"]) == 3
    for name, error in found["relative_error"].items():
        assert abs(error) < 0.05, (name, error)  # against the model's own values
    # the first fit's data as a real device's log: the same numbers from the CSV
    log = tmp_path / "log.toml"
    log.write_text('kind = "device_id"\n[source]\ncsv = "id/fit.csv"\n')
    done = cli(env, tmp_path, "sweep", str(log), "--out", "from_log")
    assert done.returncode == 0, done.stderr
    again = json.loads((tmp_path / "from_log" / "identified.json").read_text())
    first, logged = found["fits"][0], again["fits"][0]
    assert logged["mass_kg"] == pytest.approx(first["mass_kg"], rel=1e-9)
    assert again["reference"] is None  # a log has no model to check against
    # a typo in its file: one line, nothing written
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "device_id"\n[source]\nscenario = "wall_tap"\n[fit]\nskip = 1\n')
    done = cli(env, tmp_path, "sweep", str(bad), "--out", "bad")
    assert done.returncode == 1 and "unknown key 'skip'" in done.stderr
    assert done.stderr.count("\n") == 1 and not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_the_midpoint_estimator_halves_the_odometrys_force_steps(env, tmp_path):
    done = cli(
        env, tmp_path, "run", "wall_slide", "--estimator", "raw,midpoint", "--set",
        "duration_s=1.5", "--out", "midpoint",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    raw, midpoint = json.loads((tmp_path / "midpoint" / "summary.json").read_text())["trials"]
    assert midpoint["estimator"] == "midpoint"
    assert midpoint["metrics"]["force_jump_max_n"] < 0.8 * raw["metrics"]["force_jump_max_n"]


@pytest.mark.slow
def test_an_unknown_name_lists_the_registered_ones_plugins_included(env, tmp_path):
    for key, listed in [
        ("renderer.name", "wall, proxy, passive_wall"),
        ("platform.controller.name", "velocity, position_on_odometry, deadband"),
        ("operator.name", "script, tour, press_hold"),
    ]:
        done = cli(env, tmp_path, "run", "wall_tap", "--set", f"{key}=nope")
        assert done.returncode == 1
        assert done.stderr.count("\n") == 1, done.stderr
        assert f"{key} = 'nope': not a registered" in done.stderr
        assert listed in done.stderr
    done = cli(env, tmp_path, "experiment", "paper_table2", "--set", "annoyance.measure=nope")
    assert "flat_band_20_500hz, above_100hz, force_step, force_jerk" in done.stderr
    assert done.returncode == 1


@pytest.mark.slow
def test_the_passive_wall_dissipates_what_the_sampled_wall_generates(env, tmp_path):
    # Past the sampled wall's own boundary (about 20 N/mm with the true pose) the held
    # force generates energy; the controller, observing it at x̂E, takes most of it out.
    # With no damping allowed it is the wall's own law, bit for bit.
    stiff = "wall.stiffness_n_per_mm=25"
    wall = run_metrics(env, tmp_path, "wall", stiff, estimator="oracle")["metrics"]
    passive = run_metrics(
        env, tmp_path, "passive", stiff, "renderer.name=passive_wall",
        "renderer.passive_wall.max_damping_n_s_per_m=1000", estimator="oracle",
    )  # fmt: skip
    idle = run_metrics(
        env, tmp_path, "idle", stiff, "renderer.name=passive_wall",
        "renderer.passive_wall.max_damping_n_s_per_m=0", estimator="oracle",
    )  # fmt: skip
    assert passive["resolved_scenario"]["renderer"]["name"] == "passive_wall"
    assert idle["metrics"] == wall
    assert wall["wall_energy_max_j"] > 0.01
    assert passive["metrics"]["wall_energy_max_j"] < 0.25 * wall["wall_energy_max_j"]
    assert passive["metrics"]["cycle_amplitude_n"] < 0.5 * wall["cycle_amplitude_n"]


@pytest.mark.slow
def test_the_deadband_keeps_the_platform_still_and_press_hold_drives_the_hand(env, tmp_path):
    default = run_metrics(env, tmp_path, "default")["metrics"]
    # Without a deadband it is the velocity law, bit for bit; with 0.2 m the tap stays
    # inside it and the platform is never commanded to move (only the wall's push on the
    # arm moves it a little), so the odometry, and the estimate, err less.
    zero, still = (
        run_metrics(
            env, tmp_path, f"deadband_{r}", "platform.controller.name=deadband",
            f"platform.controller.deadband.radius_m={r}",
        )["metrics"]
        for r in (0, 0.2)
    )  # fmt: skip
    assert zero == default
    assert still["estimate_error_max_m"] < 0.5 * default["estimate_error_max_m"]
    # press_hold presses to its depth and holds: deeper asks for more force.
    shallow, deep = (
        run_metrics(
            env, tmp_path, f"press_{d}", "operator.name=press_hold",
            f"operator.press_hold.depth_m={d}",
        )["metrics"]
        for d in (0.002, 0.01)
    )  # fmt: skip
    assert 0.0 < shallow["force_max_n"] < deep["force_max_n"]


@pytest.mark.slow
def test_a_sweep_zips_the_plugins_with_the_builtins(env, tmp_path):
    sweep = tmp_path / "plugins.toml"
    sweep.write_text(
        'base = "wall_tap"\nseeds = 1\n[set]\nduration_s = 1.0\n"estimator.name" = "raw"\n'
        '[zip]\n"renderer.name" = ["wall", "passive_wall"]\n'
        '"platform.controller.name" = ["velocity", "deadband"]\n'
        '"operator.name" = ["script", "press_hold"]\n'
        '[plot]\nx = "renderer.name"\ny = ["force_max_n"]\n'
    )
    done = cli(env, tmp_path, "sweep", str(sweep), "--out", "swept")
    assert done.returncode == 0, done.stderr
    rows = (tmp_path / "swept" / "results.csv").read_text().splitlines()
    assert len(rows) == 3 and "passive_wall" in rows[2] and "deadband" in rows[2]


@pytest.mark.slow
def test_an_experiment_runs_on_every_kind_of_plugin(env, tmp_path):
    overrides = [
        "protocol.subjects=2",
        "protocol.panels=20",
        "annoyance.measure=force_jerk",
        "scenario.renderer.name=passive_wall",
        "scenario.platform.controller.name=deadband",
        "scenario.operator.name=press_hold",
    ]
    args = [a for o in overrides for a in ("--set", o)]
    done = cli(env, tmp_path, "experiment", "paper_table2_taps", "--out", "exp", *args)
    assert done.returncode == 0, done.stderr
    results = json.loads((tmp_path / "exp" / "results.json").read_text())
    resolved = results["resolved"]
    assert resolved["annoyance"]["measure"] == "force_jerk"
    assert resolved["scenario"]["renderer"]["name"] == "passive_wall"
    assert resolved["scenario"]["operator"]["name"] == "press_hold"
    assert results["calibration"]["measure"] == "force_jerk"
    assert results["calibration"]["value"] > 0.0 and results["trials"] == 2 * 60
    assert set(results["other_detectors"]) == {
        "felt", "flat_band_20_500hz", "above_100hz", "force_step",
    }  # fmt: skip


@pytest.mark.slow
def test_the_plugins_guide_gives_what_the_passive_walls_command_measures(env, tmp_path):
    # The guide's command (the default passive_wall), and the same with the wall's law.
    guide = " ".join((EXAMPLES.parents[1] / "docs" / "guides" / "plugins.md").read_text().split())
    said = re.search(
        r"from ([\d.]+) to ([\d.]+) mJ and the limit cycle's amplitude from ([\d.]+) to ([\d.]+) N",
        guide,
    )
    assert said, "the guide's sentence on the passive wall moved"
    stiff = "wall.stiffness_n_per_mm=25"
    energy_mj, cycle_n = [], []
    for name in ("wall", "passive_wall"):
        metrics = run_metrics(
            env, tmp_path, name, stiff, f"renderer.name={name}", estimator="oracle"
        )
        energy_mj.append(round(metrics["metrics"]["wall_energy_max_j"] * 1e3, 1))
        cycle_n.append(round(metrics["metrics"]["cycle_amplitude_n"], 2))
    assert [float(v) for v in said.groups()] == [*energy_mj, *cycle_n]
