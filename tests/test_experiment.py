import csv
import json
from collections import Counter

import numpy as np
import pytest
from small_panel import PAPER_PROTOCOL, SMALL_PANEL

from mhi_mujoco.cli import main
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.loop.scenario import load_scenario
from mhi_mujoco.studies.experiment.protocol import load_experiment, plan_trials, run_experiment
from mhi_mujoco.studies.experiment.summary import summarize_experiment

PROTOCOL, SMALL = PAPER_PROTOCOL, SMALL_PANEL


def test_paper_protocol_structure():
    cfg = load_experiment(PROTOCOL)
    grid = cfg.protocol.stiffness_grid()
    assert len(grid) == 30 and grid[0] == 0.3 and grid[-1] == 1.5
    np.testing.assert_allclose(np.diff(grid), 1.2 / 29)  # evenly spaced
    assert cfg.protocol.trial_s == 3.0 and cfg.protocol.subjects == 20
    subjects, trials = plan_trials(cfg)
    assert len(subjects) == 20 and len(trials) == 1200
    # Every subject sees every (condition, stiffness) once, in its own random order.
    cells = Counter((t.subject, t.condition, t.stiffness_index) for t in trials)
    assert set(cells.values()) == {1} and len(cells) == 1200
    orders = {}
    for t in trials:
        orders.setdefault(t.subject, []).append((t.order, t.condition, t.stiffness_index))
    sequences = [tuple((c, j) for _, c, j in sorted(o)) for o in orders.values()]
    assert all(sorted(o)[0][0] == 1 and sorted(o)[-1][0] == 60 for o in orders.values())
    assert len(set(sequences)) == 20  # no two subjects share an order
    # A subject's raw and smoothed trials at one stiffness share the touch (seed).
    seeds = {}
    for t in trials:
        seeds.setdefault((t.subject, t.stiffness_index), set()).add(t.seed)
    assert all(len(s) == 1 for s in seeds.values())


@pytest.fixture(scope="module")
def small_result():
    return run_experiment(load_experiment(PROTOCOL, SMALL))


@pytest.mark.slow
def test_small_panel_is_deterministic(small_result):
    again = run_experiment(load_experiment(PROTOCOL, SMALL))
    np.testing.assert_array_equal(
        again.measures.felt_vibration_n, small_result.measures.felt_vibration_n
    )
    a, b = summarize_experiment(again), summarize_experiment(small_result)
    for key in ("thresholds_n_per_mm", "ratio", "paired", "calibration"):
        assert a[key] == b[key]


def test_every_subject_tolerates_at_least_as_stiff_a_wall_with_smoothing(small_result):
    # With the hard threshold (a report exactly when the measure exceeds the level), on
    # the same simulated trials: the smoother's ripple is smaller at every touch.
    from mhi_mujoco.studies.experiment.protocol import analyse

    cfg = load_experiment(PROTOCOL, [*SMALL, 'panel.psychometric="step"'])
    step = analyse(cfg, small_result.trials, small_result.measures)
    raw = [t.value for t in step.thresholds["raw"]]
    smoother = [t.value for t in step.thresholds["smoother"]]
    assert all(s >= r for s, r in zip(smoother, raw, strict=True)), (raw, smoother)


def test_summary_reports_the_rule_and_the_interval_censored_fit(small_result):
    summary = summarize_experiment(small_result)
    for condition, entry in summary["thresholds_n_per_mm"].items():
        values = [v for v in entry["per_subject"] if v is not None]
        assert entry["median"] == pytest.approx(np.median(values))  # the rule's values
        assert entry["sd"] == pytest.approx(np.std(values, ddof=1))
        cases = entry["edge_cases"]
        assert entry["censored_below"] == len(cases.get("annoyed_at_lowest", []))
        assert entry["censored_above"] == len(cases.get("never_annoyed", []))
        mle = entry["mle"]
        assert {"distribution", "mean", "sd", "median", "se_mean", "n"} <= set(mle)
        assert mle["distribution"] == "lognormal" and mle["n"] == entry["n"] == len(values)
        assert entry["mle_normal"]["distribution"] == "normal"
        if mle["mean"] is not None:  # a log-normal's mean is its median times e^(σ²/2)
            assert 0 < mle["median"] <= mle["mean"], condition
    paired = summary["paired"]
    difference = paired["mle_difference"]
    assert difference["distribution"] == "normal" and difference["n"] == 3
    # Every rule difference is >= 0 here (see the test above); the fit agrees in sign.
    assert paired["mean_difference"] > 0
    if difference["mean"] is None:  # only where the intervals leave the likelihood no maximum
        from mhi_mujoco.perception.thresholds import (
            difference_interval,
            has_maximum,
            threshold_interval,
        )

        grid = small_result.cfg.protocol.stiffness_grid()
        t = small_result.thresholds
        bounds = np.array([
            difference_interval(threshold_interval(r, grid), threshold_interval(m, grid))
            for r, m in zip(t["raw"], t["smoother"], strict=True)
        ])  # fmt: skip
        assert not has_maximum(bounds[:, 0], bounds[:, 1])
    else:
        assert difference["mean"] > 0
    raw = summary["thresholds_n_per_mm"]["raw"]["mle"]["mean"]
    smoother = summary["thresholds_n_per_mm"]["smoother"]["mle"]["mean"]
    assert summary["ratio_mle"] == pytest.approx(smoother / raw, rel=1e-12)


def test_calibration_uses_the_raw_condition_only(small_result):
    summary = summarize_experiment(small_result)
    assert summary["calibration"]["fitted"] is True
    # Changing the smoother's measures cannot move the fitted level.
    from mhi_mujoco.studies.experiment.protocol import fit_level, report_quantiles

    trials, m = small_result.trials, small_result.measures.felt_vibration_n.copy()
    sens = np.array([small_result.subjects[t.subject].sensitivity for t in trials])
    grid = small_result.cfg.protocol.stiffness_grid()
    smoother = np.array([t.condition == "smoother" for t in trials])
    m[smoother] *= 10.0
    quantile = report_quantiles(small_result.cfg, trials)
    annoyance = small_result.cfg.annoyance
    level = fit_level(
        trials, m, sens, grid, 3, 0.525, quantile=quantile,
        estimator=annoyance.calibrate_estimator, tie=annoyance.calibrate_tie,
    )  # fmt: skip
    assert level == small_result.level_n
    # The default aims the estimand the paper's 0.525 is, the mean of rule thresholds.
    assert summary["calibration"]["estimator"] == "rule"
    assert summary["calibration"]["estimand_matches_paper"] is True


@pytest.mark.slow
def test_experiment_command_writes_its_files_and_table(tmp_path, capsys):
    out = tmp_path / "exp"
    args = ["experiment", PROTOCOL, "--out", str(out)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "paper (Table 2)" in printed and "0.525 ± 0.008" in printed
    results = json.loads((out / "results.json").read_text())
    for condition in ("raw", "smoother"):
        entry = results["thresholds_n_per_mm"][condition]
        assert {"mean", "sem", "per_subject"} <= set(entry) and len(entry["per_subject"]) == 3
    assert results["paper"]["raw"] == {"mean": 0.525, "sem": 0.008}
    assert results["trials"] == 36 and results["wall_time_s"] > 0 and "ratio" in results
    with (out / "trials.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 36
    assert {"subject", "condition", "stiffness_n_per_mm", "order", "annoyed", "vibration"} <= set(
        rows[0]
    )
    assert {r["condition"] for r in rows} == {"raw", "smoother"}
    assert (out / "thresholds.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "experiment.rrd").stat().st_size > 0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("protocol.stiffness_count=0", "the stiffness grid is empty"),
        ("protocol.trial_s=0", "protocol.trial_s = 0.0: must be > 0"),
        ("protocol.trial_s=-3", "protocol.trial_s = -3.0: must be > 0"),
        ("protocol.subjects=0", "need at least 1 subject"),
        (
            'protocol.conditions=["raw", "kalmn"]',
            "protocol.conditions = 'kalmn': not a registered estimator",
        ),
        ("protocol.bogus=1", "unknown key 'protocol.bogus'"),
    ],
)
def test_bad_protocols_are_one_line_errors_with_no_output(tmp_path, capsys, override, message):
    out = tmp_path / "exp"
    assert main(["experiment", PROTOCOL, "--out", str(out), "--set", override]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.exists()


def test_scenario_and_experiment_files_are_not_confused():
    with pytest.raises(ScenarioError, match="is an experiment protocol"):
        load_scenario(PROTOCOL)
    with pytest.raises(ScenarioError, match="is a scenario, not an experiment"):
        load_experiment("wall_slide")


def test_an_interrupted_experiment_leaves_no_results(tmp_path, monkeypatch, capsys):
    import mhi_mujoco.studies.experiment.report as report

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "summarize_experiment", interrupted)
    out = tmp_path / "exp"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    args = ["experiment", PROTOCOL, "--out", str(out)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 130
    # Nothing of the results; the user's file kept; the finished chunks kept for --resume.
    assert sorted(p.name for p in out.iterdir()) == [".partial", "notes.txt"]
    # ... and the message says so, and how to go on.
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert "no results were written, but 1 finished chunk(s) are kept in" in last
    assert "--resume" in last and "--force" in last


def _experiment_args(out, *extra):
    args = ["experiment", PROTOCOL, "--out", str(out), "--set", "protocol.chunk_trials=12"]
    for override in SMALL:
        args += ["--set", override]
    return [*args, *extra]


@pytest.mark.slow
def test_resume_continues_an_interrupted_run_to_the_same_numbers(tmp_path, monkeypatch, capsys):
    import mhi_mujoco.studies.experiment.protocol as experiment

    reference = tmp_path / "whole"
    assert main(_experiment_args(reference)) == 0
    expected = json.loads((reference / "results.json").read_text())
    assert not (reference / ".partial").exists()

    original, calls = experiment._run_chunk, []

    def interrupt_second_chunk(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    out = tmp_path / "interrupted"
    monkeypatch.setattr(experiment, "_run_chunk", interrupt_second_chunk)
    assert main(_experiment_args(out)) == 130
    assert not (out / "results.json").exists()
    assert sorted(p.name for p in (out / ".partial").iterdir()) == [
        "chunk_00000.npz",
        "experiment.json",
    ]
    # Without --resume the interrupted run is not overwritten.
    assert main(_experiment_args(out)) == 1
    assert "holds an interrupted run; pass --resume" in capsys.readouterr().err

    monkeypatch.setattr(experiment, "_run_chunk", original)
    calls.clear()
    assert main(_experiment_args(out, "--resume")) == 0
    resumed = json.loads((out / "results.json").read_text())
    for key in (
        "thresholds_n_per_mm",
        "ratio",
        "paired",
        "calibration",
        "other_detectors",
        "failed_trials",
        "trials",
    ):
        assert resumed[key] == expected[key], key
    assert (out / "trials.csv").read_text() == (reference / "trials.csv").read_text()
    assert not (out / ".partial").exists()


def _interrupt_after_a_kept_chunk(monkeypatch):
    """Interrupt an experiment in its second chunk, its first kept without simulating
    it (a chunk's measures of 12 trials, all zero)."""
    import mhi_mujoco.studies.experiment.protocol as experiment

    calls = []

    def first_then_interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        zeros = np.zeros(12)
        detected = {name: zeros for name in experiment.measured_detectors(args[0].cfg)}
        return {"detected": detected, "max": zeros, "kept": {}, "failures": []} | {
            "wall_s": 0.0,
            "floor_s": 0.0,
        }

    monkeypatch.setattr(experiment, "experiment_chunk", first_then_interrupted)


def test_an_experiment_interrupted_before_its_first_chunk_leaves_nothing(
    tmp_path, monkeypatch, capsys
):
    import mhi_mujoco.studies.experiment.protocol as experiment

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "_run_chunk", interrupted)
    out = tmp_path / "exp"
    assert main(_experiment_args(out)) == 130
    assert "interrupted; nothing was written" in capsys.readouterr().err
    assert not out.exists()  # neither results nor an empty .partial (the sweep's rule)


def test_resume_refuses_another_configuration(tmp_path, monkeypatch, capsys):
    _interrupt_after_a_kept_chunk(monkeypatch)
    out = tmp_path / "exp"
    assert main(_experiment_args(out)) == 130
    assert "1 finished chunk(s) are kept" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(_experiment_args(out, "--resume", "--set", "protocol.seed=5")) == 1
    assert "made with another experiment configuration" in capsys.readouterr().err
    assert main(["experiment", PROTOCOL, "--out", str(tmp_path / "none"), "--resume"]) == 1
    assert "holds no interrupted run" in capsys.readouterr().err


@pytest.mark.slow
def test_an_experiment_with_a_failed_trial_lists_it_and_exits_3(tmp_path, capsys, monkeypatch):
    from mhi_mujoco.loop import engine

    original = engine.ClosedLoop.__init__

    def init(self, scenarios, nthread=0, model=None, **options):
        original(self, scenarios, nthread=nthread, model=model, **options)
        self.batch.expand("actuator_gear")[4, self.layout.hand_actuators[0], 0] = 1e30

    monkeypatch.setattr(engine.ClosedLoop, "__init__", init)
    out = tmp_path / "exp"
    args = ["experiment", PROTOCOL, "--out", str(out)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 3
    captured = capsys.readouterr()
    assert "FAILED TRIALS: 1" in captured.out and "1 of 36 trials failed" in captured.err
    results = json.loads((out / "results.json").read_text())
    (failed,) = results["failed_trials"]
    # The batch holds the trials grouped by condition: its trial 4 is the experiment's
    # fifth trial of the first condition.
    _, trials = plan_trials(load_experiment(PROTOCOL, SMALL))
    first = [i for i, t in enumerate(trials) if t.condition == "raw"]
    assert failed["trial"] == first[4] and "MuJoCo warning" in failed["cause"]
    condition = failed["condition"]
    subject = failed["subject"]
    entry = results["thresholds_n_per_mm"][condition]
    assert entry["per_subject"][subject] is None
    assert subject in entry["edge_cases"]["failed_trial"]
    assert entry["n"] == 2


@pytest.mark.slow
def test_any_registered_estimator_can_be_a_condition(tmp_path, capsys):
    # Conditions beyond the paper's: the detector is still fitted on raw alone, and the
    # thresholds of raw and smoother keep their keys.
    out = tmp_path / "out"
    conditions = 'protocol.conditions=["raw", "smoother", "kalman", "oracle"]'
    assert main(["experiment", PROTOCOL, "--out", str(out), "--set", conditions, *_sets()]) == 0
    results = json.loads((out / "results.json").read_text())
    thresholds = results["thresholds_n_per_mm"]
    assert list(thresholds) == ["raw", "smoother", "kalman", "oracle"]
    assert thresholds["oracle"]["oracle"] and not thresholds["kalman"]["oracle"]
    assert thresholds["raw"]["ratio_to_raw"] == 1.0
    assert thresholds["smoother"]["ratio_to_raw"] == pytest.approx(results["ratio"], rel=1e-12)
    rows = list(csv.DictReader((out / "trials.csv").read_text().splitlines()))
    assert {r["condition"] for r in rows} == {"raw", "smoother", "kalman", "oracle"}
    # Grouping the batch by condition gives every trial exactly what it gets in the
    # paper's two-condition batch: the same seed, the same touch, the same measure.
    two = tmp_path / "two"
    assert main(["experiment", PROTOCOL, "--out", str(two), *_sets()]) == 0
    measure = {
        (r["subject"], r["condition"], r["stiffness_n_per_mm"]): r["vibration"] for r in rows
    }
    for row in csv.DictReader((two / "trials.csv").read_text().splitlines()):
        key = (row["subject"], row["condition"], row["stiffness_n_per_mm"])
        assert float(measure[key]) == pytest.approx(float(row["vibration"]), rel=1e-9)


def _sets() -> list[str]:
    return [arg for pair in (("--set", s) for s in SMALL) for arg in pair]


def _platform_travel_in_contact(name: str) -> tuple[float, float]:
    """Platform travel along the wall's normal and along the wall, during contact, summed
    over one subject's raw trials [m]."""
    from mhi_mujoco.loop.engine import ClosedLoop
    from mhi_mujoco.studies.experiment.protocol import trial_scenario

    cfg = load_experiment(name, SMALL)
    subjects, trials = plan_trials(cfg)
    picked = [t for t in trials if t.subject == 0 and t.condition == "raw"]
    trace = ClosedLoop([trial_scenario(cfg, subjects[0], t) for t in picked]).run()
    along = across = 0.0
    for k in range(len(picked)):
        normal = trace.wall_normal[k][:2]
        step = np.diff(trace.platform_true[k][:, :2], axis=0)
        contact = np.linalg.norm(trace.force[k], axis=1)[1:] > 0
        along += np.abs(step[contact] @ normal).sum()
        across += np.abs(step[contact] @ np.array([-normal[1], normal[0]])).sum()
    return along, across


def test_taps_move_the_platform_along_the_normal_and_the_walk_along_the_wall():
    # The paper's geometry (its Fig. 2): the platform re-centres along the wall's normal
    # at every tap; in the oblique protocol it walks along the wall instead.
    along, across = _platform_travel_in_contact("paper_table2_taps")
    assert along > 0.03 and across < 1e-3 * along
    along, across = _platform_travel_in_contact("paper_table2")
    assert across > 10 * along


def test_the_report_has_no_line_without_a_value(small_result):
    """Detector ratios that could not be fitted leave no dangling heading behind."""
    from mhi_mujoco.studies.experiment.report import format_experiment

    summary = summarize_experiment(small_result)
    assert summary["other_detectors"]  # the bundled protocol compares other detectors
    assert "ratio with other detector measures" in format_experiment(summary)
    unfitted = {k: {**v, "ratio": None} for k, v in summary["other_detectors"].items()}
    text = format_experiment({**summary, "other_detectors": unfitted})
    assert "ratio with other detector measures" not in text
    assert not any(line.rstrip().endswith(":") for line in text.splitlines())


def test_resume_refuses_an_experiments_chunk_of_other_trials(tmp_path):
    import mhi_mujoco.studies.experiment.protocol as experiment
    from mhi_mujoco.core.errors import OutputError
    from mhi_mujoco.outputs.checkpoint import keep_chunk

    keep_chunk(tmp_path, 0, range(0, 6), {"failures": [], "wall_s": 0.0, "floor_s": 0.0})
    with pytest.raises(OutputError, match="holds a chunk 0 of other trials"):
        experiment._kept_chunks(tmp_path, [range(0, 12)])
