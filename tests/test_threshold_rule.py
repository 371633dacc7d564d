"""The threshold rule as a choice (``protocol.threshold_rule``): both readings of the
paper's sentence, against their literal definitions, and the calibration aiming the
chosen rule's mean."""

import dataclasses

import numpy as np
import pytest
from small_panel import PAPER_PROTOCOL, SMALL_PANEL

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.thresholds import (
    ANNOYED_AT_LOWEST,
    NEVER_ANNOYED,
    THRESHOLD_RULES,
    stiffness_threshold,
    threshold_index,
    threshold_interval,
)
from mhi_mujoco.studies.experiment.protocol import (
    analyse,
    load_experiment,
    raw_mean_threshold,
    report_quantiles,
    rule_means,
    run_experiment,
)
from mhi_mujoco.studies.experiment.summary import summarize_experiment

GRID = np.linspace(0.3, 1.5, 7)


def literal(annoyed, rule):
    """Each rule as its sentence says, by walking the grid (−1: below it)."""
    if rule == "first_report":
        for j, a in enumerate(annoyed):
            if a:
                return j - 1
        return len(annoyed) - 1
    unreported = [j for j, a in enumerate(annoyed) if not a]
    return unreported[-1] if unreported else -1


@pytest.mark.parametrize("rule", THRESHOLD_RULES)
def test_each_rule_is_its_literal_reading_on_random_reports(rule):
    rng = np.random.default_rng(3)
    rows = rng.random((400, GRID.size)) < rng.random((400, 1))
    got = threshold_index(rows, rule)
    assert got.tolist() == [literal(row, rule) for row in rows]
    for row in rows[:60]:
        t = stiffness_threshold(GRID, row, rule)
        j = literal(row, rule)
        assert t.value == pytest.approx(GRID[j] if j >= 0 else GRID[0] - (GRID[1] - GRID[0]))
        assert (ANNOYED_AT_LOWEST in t.cases) == (j < 0)
        assert (NEVER_ANNOYED in t.cases) == (not row.any())
        low, high = threshold_interval(t, GRID)
        assert low <= t.value + 1e-12 and high > low


def test_the_rules_differ_only_on_non_monotonic_reports():
    monotonic = np.array([0, 0, 0, 1, 1, 1, 1], dtype=bool)
    bumpy = np.array([0, 1, 0, 0, 1, 0, 1], dtype=bool)
    assert {stiffness_threshold(GRID, monotonic, r).value for r in THRESHOLD_RULES} == {GRID[2]}
    assert stiffness_threshold(GRID, bumpy, "first_report").value == GRID[0]
    assert stiffness_threshold(GRID, bumpy, "largest_unreported").value == GRID[5]
    top = stiffness_threshold(
        GRID, np.array([0, 1, 0, 0, 0, 0, 0], dtype=bool), "largest_unreported"
    )
    assert top.value == GRID[-1] and threshold_interval(top, GRID) == (GRID[-1], np.inf)


def test_an_unknown_rule_is_refused_in_one_line():
    with pytest.raises(ScenarioError, match=r"protocol\.threshold_rule") as error:
        load_experiment(PAPER_PROTOCOL, ["protocol.threshold_rule='largest'"])
    assert "\n" not in str(error.value) and "first_report" in str(error.value)
    with pytest.raises(ValueError, match="threshold rule"):
        threshold_index(np.zeros((2, 3), dtype=bool), "median")


@pytest.fixture(scope="module")
def small():
    return run_experiment(load_experiment(PAPER_PROTOCOL, SMALL_PANEL))


@pytest.mark.parametrize("rule", THRESHOLD_RULES)
def test_the_calibration_aims_the_chosen_rules_mean(small, rule):
    cfg = small.cfg
    cfg = dataclasses.replace(cfg, protocol=dataclasses.replace(cfg.protocol, threshold_rule=rule))
    result = analyse(cfg, small.trials, small.measures, other_detectors=False)
    grid = cfg.protocol.stiffness_grid()
    reached = raw_mean_threshold(result.trials, result.reports, grid, 3, "rule", rule)
    # the nearest achievable raw mean: no candidate level is nearer the target
    measure = small.measures.felt_vibration_n
    sensitivity = np.array([result.subjects[t.subject].sensitivity for t in result.trials])
    critical = measure / (sensitivity * report_quantiles(cfg, result.trials))
    levels = np.unique(critical[np.isfinite(critical)]) * (1 + 1e-9)
    means = rule_means(result.trials, critical, [], grid, levels, rule)
    target = cfg.annoyance.calibrate_to_n_per_mm
    assert abs(reached - target) <= np.nanmin(np.abs(means - target)) + 1e-12
    summary = summarize_experiment(result)
    assert summary["threshold_rule"]["name"] == rule
    assert summary["thresholds_n_per_mm"]["raw"]["mean"] == pytest.approx(reached)


def test_rule_means_equal_the_per_level_reference(small):
    """The vectorised calibration against the per-level reference it replaced, with report
    quantiles, failed trials and a fourth subject who saw nothing."""
    from mhi_mujoco.physics.failures import Failure
    from mhi_mujoco.studies.experiment.calibration import _reports

    result = small
    grid = result.cfg.protocol.stiffness_grid()
    sensitivity = np.array([result.subjects[t.subject].sensitivity for t in result.trials])
    quantile = report_quantiles(result.cfg, result.trials)
    measure = small.measures.felt_vibration_n.copy()
    raw = [i for i, t in enumerate(result.trials) if t.condition == "raw"]
    failed = [raw[3]]  # one subject without a threshold
    measure[failed] = np.nan
    failures = [Failure(trial=i, tick=0, time_s=0.0, cause="diverged") for i in failed]
    levels = np.geomspace(np.nanmin(measure) / 3, np.nanmax(measure) * 2, 25)
    critical = measure / (sensitivity * quantile)
    for rule in THRESHOLD_RULES:
        fast = rule_means(result.trials, critical, failures, grid, levels, rule, nsubjects=4)
        slow = []
        for level in levels:
            reports = _reports(measure, level, sensitivity, failures, quantile)
            slow.append(raw_mean_threshold(result.trials, reports, grid, 4, "rule", rule))
        np.testing.assert_allclose(fast, slow, rtol=1e-12)
        # the fourth subject (no trials) counts as never annoyed: the top of the grid
        three = rule_means(result.trials, critical, failures, grid, levels, rule)
        assert np.all(fast >= three - 1e-12) and np.any(fast > three)
