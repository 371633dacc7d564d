"""The sensitivity study: one unknown at a time around an experiment, and its interval."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mhi_mujoco.cli import main
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.studies.sensitivity.study import (
    PAPER_RATIO,
    bootstrap_ratio,
    load_study,
    plan_study,
    run_study,
    simulation_key,
)

ROOT = Path(__file__).parents[1]
SMALL = [
    "protocol.subjects=4",
    "protocol.stiffness_count=6",
    "protocol.trial_s=1.0",
    "protocol.recorded_subjects=1",
    "protocol.stiffness_max_n_per_mm=1.3",
    "protocol.panels=20",
]
STUDY = f"""
description = "a small study"
experiment = "{(ROOT / "scenarios" / "paper_table2.toml").as_posix()}"
bootstrap = 500

[[unknown]]
name = "sensitivity spread"
key = "panel.sensitivity_spread_db"
values = [2.0, 6.0]

[[unknown]]
name = "heading quantum"
key = "scenario.sensing.odometry_yaw_quantum_rad"
values = [0.0035]
labels = ["0.2 deg"]

[[unknown]]
name = "probe"
key = "panel.psychometric"
values = ["step"]
in_interval = false
"""


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "small_study.toml"
    path.write_text(STUDY)
    return path


@pytest.fixture(scope="module")
def studied(study_file):
    return run_study(load_study(str(study_file)), SMALL)


@pytest.mark.slow
def test_variants_that_change_only_the_analysis_share_a_simulation(study_file, studied):
    planned = plan_study(load_study(str(study_file)), SMALL)
    keys = [simulation_key(v.cfg) for v in planned]
    assert len(planned) == 5 and len(set(keys)) == 2  # the baseline and the heading quantum
    assert studied.simulations == 2
    # Each row is one experiment: the baseline, then every variant in file order.
    assert [r["unknown"] for r in studied.rows] == [
        "baseline", "sensitivity spread", "sensitivity spread", "heading quantum", "probe",
    ]  # fmt: skip


@pytest.mark.slow
def test_the_interval_adds_the_swings_and_the_sampling_in_quadrature(studied):
    iv = studied.interval
    base = studied.rows[0]["ratio"]
    assert iv["baseline"] == base and iv["paper"] == pytest.approx(0.863 / 0.525)
    spread = [r["ratio"] for r in studied.rows if r["unknown"] == "sensitivity spread"]
    heading = [r["ratio"] for r in studied.rows if r["unknown"] == "heading quantum"]
    sample = bootstrap_ratio(studied.baseline, 500, 0)
    assert iv["sampling_95"] == pytest.approx(list(sample))
    down = [base - min(spread), base - min(heading), base - sample[0]]
    up = [max(spread) - base, max(heading) - base, sample[1] - base]
    low = base - math.sqrt(sum(max(d, 0) ** 2 for d in down))
    high = base + math.sqrt(sum(max(u, 0) ** 2 for u in up))
    assert iv["low"] == pytest.approx(low) and iv["high"] == pytest.approx(high)
    assert iv["contains_paper"] == (low <= PAPER_RATIO <= high)
    # The probe is reported but not counted.
    probe = next(s for s in iv["swings"] if s["unknown"] == "probe")
    assert probe["in_interval"] is False and "probe" not in iv["assumed"]
    assert iv["envelope"][0] <= min([base, *spread, *heading]) + 1e-12


@pytest.mark.slow
def test_bootstrap_keeps_each_subjects_pair(studied):
    raw = np.array([r.value for r in studied.baseline.thresholds["raw"]])
    smoother = np.array([r.value for r in studied.baseline.thresholds["smoother"]])
    low, high = bootstrap_ratio(studied.baseline, 2000, 1)
    pairs = smoother / raw
    assert pairs.min() - 1e-9 <= low <= high <= pairs.max() + 1e-9  # a mean of pairs' means


@pytest.mark.slow
def test_sweep_command_writes_the_study_files(study_file, tmp_path, capsys):
    out = tmp_path / "study"
    args = ["sweep", str(study_file), "--out", str(out)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "first-order interval" in printed and "most influential" in printed
    summary = json.loads((out / "sensitivity.json").read_text())
    assert summary["prediction_interval"]["low"] <= summary["prediction_interval"]["high"]
    assert len(summary["variants"]) == 5
    header = (out / "sensitivity.csv").read_text().splitlines()[0].split(",")
    assert {"unknown", "variant", "ratio", "ratio_mle", "raw_sem_n_per_mm"} <= set(header)
    assert (out / "sensitivity.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Nothing is replaced without --force.
    assert main(args) != 0


@pytest.mark.slow
def test_experiment_with_a_study_puts_the_interval_in_results(study_file, tmp_path):
    out = tmp_path / "exp"
    args = ["experiment", "paper_table2", "--out", str(out), "--sensitivity", str(study_file)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 0
    results = json.loads((out / "results.json").read_text())
    # The tornado's first-order interval is the study's; prediction_interval is left to a
    # prior study (its predictive interval, see test_prior_study).
    assert results["prediction_interval"] is None
    iv = results["sensitivity"]["prediction_interval"]
    assert iv["experiment"] == "paper_table2" and iv["low"] <= iv["baseline"] <= iv["high"]
    assert iv["baseline"] == results["ratio"]  # the study's baseline is this experiment
    for name in ("sensitivity.csv", "sensitivity.json", "sensitivity.png", "trials.csv"):
        assert (out / name).is_file()


@pytest.mark.slow
def test_experiment_without_a_study_has_no_interval(tmp_path):
    out = tmp_path / "exp"
    args = ["experiment", "paper_table2", "--out", str(out)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 0
    assert json.loads((out / "results.json").read_text())["prediction_interval"] is None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('\n[[unknown]]\nname = "x"\nkey = "panel.nope"\nvalues = [1]', "panel.nope"),
        ('\n[[unknown]]\nname = "x"\nkey = "panel.sensitivity_spread_db"\nvalues = [-1.0]',
         "panel.sensitivity_spread_db"),
        ('\n[[unknown]]\nname = "x"\nkey = "a.b"\nvalues = [1]\nlabels = ["a", "b"]',
         "2 labels for 1 variants"),
        ('\n[[unknown]]\nname = "x"\nvalues = [1]', "either key and values, or variants"),
        ('\n[[unknown]]\nname = "x"\nkey = "a.b"\nvalues = [1]\ncolour = 1',
         "unknown key 'colour'"),
        ("", "the study varies nothing"),
    ],
)  # fmt: skip
def test_bad_study_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(f'experiment = "paper_table2"\n{text}\n')
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(")):
        plan_study(load_study(str(path)), SMALL)


def test_bundled_study_plans(capsys):
    study = load_study("sensitivity")
    planned = plan_study(study, SMALL)
    assert planned[0].cfg.name == "paper_table2"
    names = {u.name for u in study.unknowns}
    for needed in ("detector weighting", "protocol", "walking speed", "sensitivity spread",
                   "psychometric slope", "heading quantum", "platform control",
                   "device imperfections"):  # fmt: skip
        assert needed in names
    assert any(v.cfg.name == "paper_table2_taps" for v in planned)
    assert main(["list"]) == 0
    assert "(sensitivity study)" in capsys.readouterr().out


def test_a_custom_baseline_file_is_the_one_every_variant_varies(tmp_path):
    # The baseline is this experiment's own file, not the bundled one of the same name.
    custom = tmp_path / "paper_table2.toml"
    text = (ROOT / "scenarios" / "paper_table2.toml").read_text()
    custom.write_text(text.replace("sensitivity_spread_db = 4.0", "sensitivity_spread_db = 9.0"))
    study = tmp_path / "study.toml"
    study.write_text(
        'experiment = "paper_table2"\n[[unknown]]\nname = "q"\n'
        'key = "scenario.sensing.odometry_yaw_quantum_rad"\nvalues = [0.0035]\n'
    )
    from mhi_mujoco.studies.experiment.protocol import load_experiment

    baseline = load_experiment(str(custom), SMALL)
    planned = plan_study(load_study(str(study)), SMALL, baseline)
    assert [v.cfg.panel.sensitivity_spread_db for v in planned] == [9.0, 9.0]


def test_the_felt_weighting_curve_is_part_of_the_simulation():
    from mhi_mujoco.studies.experiment.protocol import load_experiment

    base = load_experiment("paper_table2", SMALL)
    curve = load_experiment("paper_table2", [*SMALL, "annoyance.best_frequency_hz=150.0"])
    decision = load_experiment("paper_table2", [*SMALL, 'annoyance.measure="above_100hz"'])
    assert simulation_key(curve) != simulation_key(base)
    assert simulation_key(decision) == simulation_key(base)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seed = -1\n", r"seed = -1: must be in \[0, 2\*\*63\)"),
        ('[[unknown]]\nname = "x"\nkey = "a.b"\nvalues = [1, 2]\nlabels = ["a", "a"]\n',
         "each label may appear once"),
    ],
)  # fmt: skip
def test_bad_study_settings_are_caught_before_anything_runs(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(f'experiment = "paper_table2"\n{text}')
    if "unknown" not in text:
        path.write_text(path.read_text() + '[[unknown]]\nname = "x"\nkey = "a.b"\nvalues = [1]\n')
    with pytest.raises(ScenarioError, match=message):
        load_study(str(path))
