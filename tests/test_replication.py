"""The replication planner: its test, false-positive rates, power, files and keys."""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.designs import DESIGNS
from mhi_mujoco.studies.replication.report import POWER_COLUMNS, write_power_csv
from mhi_mujoco.studies.replication.study import (
    PAPER_EFFECT,
    BasePopulation,
    ReplicationCfg,
    false_positive_checks,
    load_replication,
    one_sided_paired_t,
    power_rows,
    simulate_thresholds,
    smallest_studies,
    spread_ln_measure,
)

GRID = np.linspace(0.3, 1.5, 30)


def _population(width_ln: float = 0.35) -> BasePopulation:
    """Observers like paper_table2's (ln τ_raw ~ N(−0.55, 0.55²), w ≈ 0.35 ln k)."""
    return BasePopulation(
        conditions=("raw", "smoother"),
        log_a=np.zeros((4, 2)),
        exponent=np.ones((4, 2)),
        tau_raw_n_per_mm=np.full(4, 0.6),
        width_ln=np.full(4, width_ln),
        sigma_ln_measure=width_ln,
        mu_ln=-0.55,
        sigma_ln=0.55,
    )


def _rows(design, cfg, trials=60):
    estimates = simulate_thresholds(design, _population(), cfg, GRID, trials)
    return power_rows(design, estimates, cfg, trials)


def test_the_paired_t_test_agrees_with_scipys():
    d = np.random.default_rng(0).normal(0.1, 0.3, size=(200, 8, 2))
    ours = one_sided_paired_t(d, 0.05)
    p = stats.ttest_1samp(d, 0.0, axis=1, alternative="greater").pvalue
    assert np.array_equal(ours, p < 0.05)


def test_the_paired_t_test_rejects_a_constant_positive_difference():
    d = np.stack([np.full((5, 1), 0.2), np.zeros((5, 1))])  # sd 0: mean > 0 rejects
    assert one_sided_paired_t(d, 0.05)[:, 0].tolist() == [True, False]


@pytest.mark.parametrize("design", DESIGNS)
def test_no_design_rejects_more_often_than_alpha_without_an_effect(design):
    # 400 experiments of 10 subjects (2000 of 2): the rate within 3 Monte-Carlo s.e. of
    # α = 0.05 (0.033 at n = 400, 0.015 at n = 2000).
    cfg = ReplicationCfg(subjects=(2, 10), effects=(1.0,), experiments=400, seed=3)
    for check in false_positive_checks(_rows(design, cfg), cfg.alpha):
        assert check["within_3se"], check
        # Exchangeable conditions: no mean ln difference (z of a standard normal).
        assert abs(check["bias_z"]) < 3.5, check


def test_power_grows_with_subjects():
    cfg = ReplicationCfg(
        designs=("random_order",), subjects=(3, 6, 12), effects=(1.15,), experiments=200
    )
    power = [r["power"] for r in _rows("random_order", cfg)]
    assert power[0] < power[1] < power[2], power
    # And at the paper's effect 12 subjects are plenty (the effect is 0.50 in ln k, the
    # per-subject scatter of a difference about 0.23).
    cfg = ReplicationCfg(subjects=(12,), effects=(PAPER_EFFECT,), experiments=100)
    assert _rows("random_order", cfg)[0]["power"] > 0.95


def test_the_ratio_bias_is_zero_without_an_effect():
    cfg = ReplicationCfg(subjects=(20,), effects=(1.0,), experiments=100)
    row = _rows("quest_plus", cfg)[0]
    # Exchangeable conditions: the mean estimated ratio is 1 within 3 s.e. (and the
    # ratio of means of positive values is biased upward by at most ~sd², 0.001 here).
    assert abs(row["ratio_bias"]) < 3 * row["ratio_sd"] / math.sqrt(row["n_experiments"]) + 0.002


def test_the_smallest_study_is_the_one_of_fewest_trials_that_reaches_the_target():
    rows = [
        {"design": "staircase", "effect": 1.3, "subjects": s, "trials_per_subject": t,
         "power": p, "power_se": 0.01}
        for s, t, p in [(5, 60, 0.5), (10, 60, 0.85), (5, 120, 0.82), (20, 60, 0.99)]
    ]  # fmt: skip
    cfg = ReplicationCfg(designs=("staircase",), effects=(1.0, 1.3))
    (best,) = smallest_studies(rows, cfg)
    # 5 x 120 and 10 x 60 are 600 trials each: the one of fewer subjects.
    assert (best["subjects"], best["trials_per_subject"]) == (5, 120)


def test_a_spread_of_the_effect_keeps_the_null_and_raises_the_true_ratio():
    cfg = ReplicationCfg(subjects=(10,), effects=(1.0, 1.3), experiments=300, effect_sd_ln=0.3)
    rows = _rows("constant_stimuli", cfg)
    (check,) = false_positive_checks(rows, cfg.alpha)
    assert check["within_3se"], check  # a median effect of 1 is still no effect
    assert rows[1]["true_ratio"] == pytest.approx(1.3 * math.exp(0.045), rel=1e-12)
    # The subjects' spread of the effect enters the paired differences: less power than
    # with the same effect for everyone.
    same = _rows(
        "constant_stimuli", ReplicationCfg(subjects=(10,), effects=(1.0, 1.3), experiments=300)
    )
    assert rows[1]["power"] < same[1]["power"] - 0.1


def test_power_csv_has_the_documented_columns(tmp_path):
    cfg = ReplicationCfg(subjects=(4,), effects=(1.0, 1.3), experiments=5)
    path = tmp_path / "power.csv"
    write_power_csv(_rows("staircase", cfg), path)
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == POWER_COLUMNS
    for column in ("design", "subjects", "trials_per_subject", "effect", "power", "power_se",
                   "ratio_bias", "ratio_sd", "n_experiments"):  # fmt: skip
        assert column in POWER_COLUMNS
    assert [r["effect"] for r in rows] == ["1.0", "1.3"]


def test_the_spread_of_a_normal_psychometric_function_in_ln_measure():
    # 4 dB from 25 % to 75 %: σ = 4 / (2·0.6745) dB = 2.965 dB = 0.3414 in ln measure.
    expected = 4.0 / (2 * stats.norm.ppf(0.75)) * math.log(10) / 20
    assert spread_ln_measure("normal", 4.0) == pytest.approx(expected, rel=1e-12)
    assert spread_ln_measure("step", 4.0) == 0.0


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("colour=1", "unknown key 'colour'.*valid keys: description"),
        ("designs=['bisection']", "designs: 'bisection': must be one of random_order"),
        ("trials_per_subject=[61]", "trials_per_subject: 61: must be even"),
        ("effects=[0.0]", r"effects: 0.0: must be > 0"),
        ("subjects=[1]", "subjects: 1: must be >= 2"),
        ("alpha=0.7", r"alpha = 0.7: must be in \(0, 0.5\)"),
        ("experiments='many'", "experiments = 'many': must be an integer"),
        ("settings.quest_widths=[1]", "unknown key 'settings.quest_widths'"),
    ],
)
def test_bad_keys_are_refused_in_one_line(override, match):
    with pytest.raises(ScenarioError, match=match) as error:
        load_replication("replication", [override])
    assert "\n" not in str(error.value)


def test_the_bundled_study_loads_with_the_papers_effect():
    cfg = load_replication("replication")
    assert cfg.effects[0] == 1.0 and cfg.effects[-1] == pytest.approx(0.863 / 0.525, rel=1e-12)
    assert cfg.designs == DESIGNS


def test_a_bad_base_experiment_key_is_refused_before_anything_runs(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "mhi_mujoco", "sweep", "replication", "--out", str(tmp_path / "r"),
         "--dry-run", "--set", "experiment_set=['protocol.colour=1']"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode != 0
    assert "protocol.colour" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.slow
def test_the_command_writes_the_study_on_a_tiny_experiment(tmp_path):
    out = tmp_path / "rep"
    done = subprocess.run(
        [sys.executable, "-m", "mhi_mujoco", "sweep", "replication", "--out", str(out),
         "--set", "experiment_set=['protocol.subjects=2', 'protocol.stiffness_count=5']",
         "--set", "subjects=[2, 4]", "--set", "trials_per_subject=[20]",
         "--set", "experiments=10", "--set", "check_subjects=1"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    for design in DESIGNS:  # a progress line per design
        assert f"  {design}: 1 budgets" in done.stderr
    assert "smallest study with power >= 0.8" in done.stdout
    with (out / "power.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(DESIGNS) * 2 * 3  # designs x subjects x effects
    summary = json.loads((out / "replication.json").read_text())
    points = summary["power_law_check"]["points"]
    assert len(points) == 1 * 2 * 3  # subjects x conditions x stiffnesses
    # The off-grid measures agree with the law within a few times its grid residual.
    for p in points:
        assert abs(p["relative_error"]) < 0.1, p
    assert (out / "power.png").stat().st_size > 10_000
