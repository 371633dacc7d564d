"""What a script does with the library: the leaderboard's headline numbers from
``summarize``, another seed, and an experiment's files written from ``run_experiment``."""

import json

import pytest
from small_panel import PAPER_PROTOCOL, SMALL_PANEL

import mhi_mujoco as mhi
from mhi_mujoco.analysis.leaderboard import leaderboard_rows
from mhi_mujoco.loop.metrics import summarize as trial_metrics


@pytest.fixture(scope="module")
def pair():
    base = mhi.load_scenario("wall_slide", ["duration_s=1.5"])
    return mhi.simulate([base.with_estimator("raw"), base.with_estimator("smoother")])


def test_summarize_gives_the_leaderboards_felt_vibration_and_lag(pair):
    rows = mhi.summarize(pair)
    board = leaderboard_rows(
        pair, trial_metrics(pair), mhi.load_experiment(PAPER_PROTOCOL).annoyance
    )
    for row, line in zip(rows, board, strict=True):
        assert row["felt_vibration_n"] == line["felt_vibration_n"] > 0.0
        assert row["lag_s"] == line["lag_s"]
        assert {k: v for k, v in line.items() if k in row} == row  # every other metric too
    raw, smoother = rows
    assert smoother["felt_vibration_n"] < raw["felt_vibration_n"]  # the paper's point
    assert smoother["lag_s"] > raw["lag_s"]  # ... and its price


def test_summarize_without_the_series_a_number_needs_gives_none():
    scenario = mhi.load_scenario("wall_press", ["duration_s=0.3"])
    keep = ("ee_estimate", "ee_true", "platform_true", "depth_estimate", "depth_true", "force")
    (row,) = mhi.summarize(mhi.simulate([scenario], keep=keep))
    assert row["lag_s"] is None and row["felt_vibration_n"] is not None


def test_with_seed_changes_the_seed_as_the_seed_key_does():
    base = mhi.load_scenario("wall_slide")
    assert base.with_seed(7) == mhi.load_scenario("wall_slide", ["seed=7"])
    with pytest.raises(mhi.MhiError, match=r"seed = -1: must be an integer in \[0, 2\*\*63\)"):
        base.with_seed(-1)


@pytest.mark.slow
def test_write_experiment_writes_what_the_command_writes(tmp_path):
    result = mhi.run_experiment(mhi.load_experiment(PAPER_PROTOCOL, SMALL_PANEL))
    summary = mhi.write_experiment(result, tmp_path / "table2")
    names = sorted(p.name for p in (tmp_path / "table2").iterdir())
    assert names == [
        ".mhi-mujoco-files.json",
        "experiment.rrd",
        "results.json",
        "thresholds.png",
        "trials.csv",
    ]
    assert json.loads((tmp_path / "table2" / "results.json").read_text()) == json.loads(
        json.dumps(summary)
    )
    with pytest.raises(mhi.MhiError, match="already holds"):
        mhi.write_experiment(result, tmp_path / "table2")


def test_summary_json_holds_what_summarize_returns(tmp_path, pair):
    """One set of per-trial metrics: ``summary.json`` writes ``mhi_mujoco.summarize``'s."""
    from mhi_mujoco.cli import main

    out = tmp_path / "run"
    args = ["run", "wall_slide", "--estimator", "raw,smoother", "--set", "duration_s=1.5"]
    assert main([*args, "--out", str(out)]) == 0
    trials = json.loads((out / "summary.json").read_text())["trials"]
    rows = mhi.summarize(pair)
    assert [list(t["metrics"]) for t in trials] == [list(r) for r in rows]
    assert [t["metrics"] for t in trials] == json.loads(json.dumps(rows))  # the same numbers


def test_summarize_adds_each_measure_by_name_as_the_run_does(pair):
    rows = mhi.summarize(pair, measures=["force_step", "felt"])
    for row in rows:
        assert list(row)[-2:] == ["force_step", "felt"]
        assert row["felt"] == row["felt_vibration_n"]  # one law, two names
        # the measure and the streaming metric: the same largest jump between two ticks
        assert row["force_step"] == pytest.approx(row["force_jump_max_n"], rel=1e-12)


@pytest.mark.parametrize(
    "measures, message",
    [
        (["nope"], r"measures = 'nope': not a registered measure; registered: felt,"),
        (["felt", "felt"], r"measures = 'felt': given twice"),
        (["lag_s"], r"measures = 'lag_s': not a registered measure"),
    ],
)
def test_a_bad_measure_is_a_one_line_error(pair, measures, message):
    with pytest.raises(mhi.MhiError, match=message) as caught:
        mhi.summarize(pair, measures=measures)
    assert "\n" not in str(caught.value)
