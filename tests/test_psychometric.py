"""The psychometric panel: seeded report probabilities instead of a hard threshold."""

import csv

import numpy as np
import pytest
from small_panel import PAPER_PROTOCOL, SMALL_PANEL

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.annoyance import report_probability, report_quantile
from mhi_mujoco.perception.panel import PanelCfg
from mhi_mujoco.studies.experiment.calibration import _reports
from mhi_mujoco.studies.experiment.protocol import (
    fit_level,
    load_experiment,
    plan_trials,
    raw_mean_threshold,
    report_draw,
    report_quantiles,
    run_experiment,
)
from mhi_mujoco.studies.experiment.report import trial_rows

PROTOCOL, SMALL = PAPER_PROTOCOL, SMALL_PANEL


def db(x: float) -> float:
    return 10 ** (x / 20)


@pytest.mark.parametrize("width", [1.0, 4.0, 8.0])
def test_normal_rises_from_a_quarter_to_three_quarters_over_its_width(width):
    p = report_probability(np.array([db(-width / 2), 1.0, db(width / 2)]), 1.0, "normal", width)
    np.testing.assert_allclose(p, [0.25, 0.5, 0.75], atol=1e-12)


def test_weibull_is_half_at_the_level_and_its_quartiles_are_the_width_apart():
    width = 4.0
    beta = 20 * np.log10(np.log(4) / np.log(4 / 3)) / width  # 3.415
    assert beta == pytest.approx(3.415, abs=1e-3)
    assert report_probability(np.array([1.0]), 1.0, "weibull", width)[0] == pytest.approx(0.5)
    # x at 25 % and 75 % by hand: 1 - exp(-ln2 x^beta) = p.
    x25 = (np.log(4 / 3) / np.log(2)) ** (1 / beta)
    x75 = (np.log(4) / np.log(2)) ** (1 / beta)
    assert 20 * np.log10(x75 / x25) == pytest.approx(width)
    p = report_probability(np.array([x25, x75]), 1.0, "weibull", width)
    np.testing.assert_allclose(p, [0.25, 0.75], atol=1e-12)


def test_step_and_no_measure():
    p = report_probability(np.array([0.99, 1.0, 1.01]), 1.0, "step", 4.0)
    np.testing.assert_array_equal(p, [0.0, 0.0, 1.0])  # strictly above the level
    for shape in ("normal", "weibull", "step"):
        assert report_probability(np.array([0.0]), 0.02, shape, 4.0)[0] == 0.0


@pytest.mark.parametrize("shape", ["normal", "weibull"])
def test_quantile_inverts_the_probability(shape):
    u = np.linspace(0.01, 0.99, 50)
    x = report_quantile(u, shape, 3.0)
    assert np.all(np.diff(x) > 0)
    np.testing.assert_allclose(report_probability(x, 1.0, shape, 3.0), u, atol=1e-12)


def test_panel_rejects_an_unknown_shape_or_a_zero_width():
    with pytest.raises(ScenarioError, match=r"panel\.psychometric = 'probit'"):
        PanelCfg(psychometric="probit")
    with pytest.raises(ScenarioError, match=r"panel\.psychometric_width_db"):
        PanelCfg(psychometric_width_db=0.0)


def test_report_draws_are_seeded_per_trial_and_independent_of_the_other_conditions():
    assert report_draw(1, 2, "raw", 3) == report_draw(1, 2, "raw", 3)
    assert report_draw(1, 2, "raw", 3) != report_draw(1, 2, "smoother", 3)
    a = plan_trials(load_experiment(PROTOCOL, SMALL))[1]
    b = plan_trials(load_experiment(PROTOCOL, [*SMALL, 'protocol.conditions=["raw", "kalman"]']))[1]
    draws_a = {(t.subject, t.stiffness_index): t.report_draw for t in a if t.condition == "raw"}
    draws_b = {(t.subject, t.stiffness_index): t.report_draw for t in b if t.condition == "raw"}
    assert draws_a == draws_b


@pytest.fixture(scope="module")
def small():
    return run_experiment(load_experiment(PROTOCOL, SMALL))


@pytest.mark.slow
def test_a_report_is_its_draw_below_its_probability(small):
    draws = np.array([t.report_draw for t in small.trials])
    ok = np.isfinite(small.report_probability)
    assert ok.all()
    np.testing.assert_array_equal(small.reports[ok] > 0, draws[ok] < small.report_probability[ok])
    assert 0 < small.reports.sum() < len(small.reports)  # some reports, not all
    rows = trial_rows(small)
    assert [r["p_report"] for r in rows] == pytest.approx(list(small.report_probability))


@pytest.mark.slow
def test_trials_csv_gains_p_report(tmp_path):
    from mhi_mujoco.cli import main

    out = tmp_path / "exp"
    args = ["experiment", PROTOCOL, "--out", str(out)]
    for override in SMALL:
        args += ["--set", override]
    assert main(args) == 0
    with (out / "trials.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    p = np.array([float(r["p_report"]) for r in rows])
    assert np.all((p >= 0) & (p <= 1)) and 0 < p.min() < p.max() < 1


@pytest.mark.slow
def test_the_mle_calibration_is_the_nearest_of_every_candidate(small):
    # The bisection of fit_level against a brute force over every candidate level.
    cfg, trials = small.cfg, small.trials
    measure = small.measures.felt_vibration_n
    sens = np.array([small.subjects[t.subject].sensitivity for t in trials])
    q = report_quantiles(cfg, trials)
    grid = cfg.protocol.stiffness_grid()
    raw = np.array([t.condition == "raw" for t in trials])
    critical = np.unique(measure[raw] / (sens[raw] * q[raw]))
    candidates = np.concatenate([[critical[0] * 0.5], critical * (1 + 1e-9)])

    def gap(level):
        reports = _reports(measure, level, sens, [], q)
        return abs(raw_mean_threshold(trials, reports, grid, 3, "mle") - 0.525)

    gaps = [gap(c) for c in candidates]
    best = min(gaps)

    def fit(tie):
        return fit_level(
            trials, measure, sens, grid, 3, 0.525, quantile=q, estimator="mle", tie=tie
        )

    # Of the equally near levels, "lowest" is the smallest; the plateau's levels all give
    # the same raw reports, the middle one between its ends.
    low, middle, high = fit("lowest"), fit("middle"), fit("highest")
    assert low == candidates[np.flatnonzero(np.isclose(gaps, best, atol=1e-12))[0]]
    assert gap(middle) == pytest.approx(best, abs=1e-12) and low <= middle <= high
    if high > low:
        assert middle == pytest.approx(np.sqrt(low * high), rel=1e-6)
    raw_reports = [_reports(measure, level, sens, [], q)[raw] for level in (low, middle, high)]
    assert all(np.array_equal(raw_reports[0], r) for r in raw_reports)


def test_the_step_function_gives_the_hard_threshold(small):
    from mhi_mujoco.perception.annoyance import annoyed
    from mhi_mujoco.studies.experiment.protocol import analyse

    cfg = load_experiment(PROTOCOL, [*SMALL, 'panel.psychometric="step"'])
    step = analyse(cfg, small.trials, small.measures)
    sens = np.array([step.subjects[t.subject].sensitivity for t in step.trials])
    expected = annoyed(step.measures.felt_vibration_n, step.level_n, sens)
    np.testing.assert_array_equal(step.reports > 0, expected)
    assert set(np.unique(step.report_probability)) <= {0.0, 1.0}
