"""The headline numbers as distributions over re-drawn panels (``predictive``)."""

import json

import numpy as np
import pytest
from small_panel import PAPER_PROTOCOL, SMALL_PANEL

from mhi_mujoco.studies.experiment.predictive import (
    QUANTITIES,
    distribution,
    panel_predictive,
    redraw_panel,
)
from mhi_mujoco.studies.experiment.protocol import load_experiment, run_experiment
from mhi_mujoco.studies.experiment.summary import summarize_experiment


@pytest.fixture(scope="module")
def small():
    return run_experiment(load_experiment(PAPER_PROTOCOL, SMALL_PANEL))


def test_a_redrawn_panel_keeps_each_drawn_subjects_stored_trials(small):
    panel = redraw_panel(small, 4)
    assert len(panel.trials) == len(small.trials) and len(panel.subjects) == 3
    felt = small.measures.felt_vibration_n
    source = {}
    for trial, value in zip(panel.trials, panel.measures.felt_vibration_n, strict=True):
        # the stored trial it came from: same condition, stiffness and seed (touch)
        (i,) = [
            i
            for i, t in enumerate(small.trials)
            if (t.condition, t.stiffness_index, t.seed)
            == (trial.condition, trial.stiffness_index, trial.seed)
        ]
        assert value == felt[i]
        source.setdefault(trial.subject, set()).add(small.trials[i].subject)
    assert all(len(s) == 1 for s in source.values())  # one source subject each
    draws = [t.report_draw for t in panel.trials]
    assert draws != [t.report_draw for t in small.trials]  # new report draws
    assert [s.sensitivity for s in panel.subjects] != [s.sensitivity for s in small.subjects]


def test_the_predictive_is_deterministic_and_well_formed(small):
    a = panel_predictive(small, 12)
    b = panel_predictive(small, 12)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert a["n_panels"] == 12
    q = a["quantities"]
    assert set(QUANTITIES) <= set(q)
    summary = summarize_experiment(small)
    assert summary["panel_predictive"] is None
    assert q["ratio"]["run"] == pytest.approx(summary["ratio"])
    for key, d in q.items():
        if d["n_panels"] == 0:
            continue
        assert d["p5"] <= d["median"] <= d["p95"], key
        assert 0 <= d["run_percentile"] <= 100 and d["median_se"] >= 0
        if QUANTITIES.get(key, ("", 1.0))[1] is not None:
            assert d["paper"] is not None and 0 <= d["paper_percentile"] <= 100


def test_the_percentiles_and_their_errors_on_known_draws():
    rng = np.random.default_rng(0)
    draws = np.arange(1.0, 201.0)  # 1..200
    d = distribution(draws, 50.5, 200.5, rng)
    assert d["run_percentile"] == pytest.approx(25.0)
    assert d["paper_percentile"] == pytest.approx(100.0)
    assert d["run_percentile_se"] == pytest.approx(100 * np.sqrt(0.25 * 0.75 / 200))
    ties = distribution(np.array([1.0, 2.0, 2.0, 3.0]), 2.0, None, rng)
    assert ties["run_percentile"] == pytest.approx(50.0) and ties["paper_percentile"] is None
    # the bootstrap error of a normal sample's median: about 1.2533 sigma / sqrt(n)
    errors = [
        distribution(rng.standard_normal(2000), 0.0, None, rng)["median_se"] for _ in range(8)
    ]
    assert np.mean(errors) == pytest.approx(1.2533 / np.sqrt(2000), rel=0.1)


def test_the_report_prints_the_panels_and_a_run_without_a_value(small):
    from mhi_mujoco.studies.experiment.report import format_experiment

    predictive = panel_predictive(small, 6)
    predictive["quantities"]["population_ratio"]["run"] = None
    text = format_experiment(summarize_experiment(small, predictive=predictive))
    assert "over 6 re-drawn panels" in text and "this run has none" in text
    ratio = predictive["quantities"]["ratio"]
    assert f"{ratio['p5']:.2f}-{ratio['p95']:.2f}" in text


def test_a_third_condition_and_a_quantity_some_panels_lack(small):
    rng = np.random.default_rng(1)
    gaps = distribution(np.array([1.0, np.nan, 2.0, np.nan, 3.0]), 2.0, 1.5, rng)
    assert gaps["n_panels"] == 3 and gaps["n_without"] == 2
    empty = distribution(np.array([np.nan, np.nan]), 1.0, 1.5, rng)
    assert empty["n_panels"] == 0 and empty["median"] is None and empty["paper"] == 1.5
    assert empty["run_percentile"] is None and empty["paper_percentile"] is None
    from mhi_mujoco.studies.experiment.predictive import _other

    assert _other("kalman_mean") == ("mean of the kalman thresholds [N/mm]", None)
    assert _other("ratio_force_step")[1] is not None
