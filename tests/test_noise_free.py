"""The noise-free quantities: the per-trial felt ratio and the subjects' true 50 % points,
on measures built with a known law."""

import numpy as np
import pytest

from mhi_mujoco.perception.noise_free import felt_ratio, power_law, true_midpoints
from mhi_mujoco.studies.experiment.protocol import Trial

GRID = np.linspace(0.3, 1.5, 30)


def _trials(nsubjects: int) -> list[Trial]:
    return [
        Trial(s, c, j, float(GRID[j]), 1, 0)
        for s in range(nsubjects)
        for c in ("raw", "smoother")
        for j in range(len(GRID))
    ]


def _measure(trials, a: dict, alpha: float) -> np.ndarray:
    """Felt vibration a_c·k^α, the smoother's a divided by a constant."""
    return np.array([a[t.condition] * t.stiffness_n_per_mm**alpha for t in trials])


def test_a_power_law_is_fitted_exactly():
    log_a, alpha = power_law(GRID, 0.04 * GRID**0.9)
    assert alpha == pytest.approx(0.9, rel=1e-12) and log_a == pytest.approx(np.log(0.04))


def test_the_true_50_percent_point_solves_the_law_for_the_subjects_level():
    trials = _trials(3)
    alpha, factor = 0.9, 2.26
    measure = _measure(trials, {"raw": 0.05, "smoother": 0.05 / factor}, alpha)
    sensitivity = np.array([0.8, 1.0, 1.25])
    out = true_midpoints(trials, measure, 0.03, sensitivity, GRID, ("raw", "smoother"))
    raw = out["conditions"]["raw"]["per_subject"]
    # a·k^α = level·s  <=>  k = (level·s / a)^(1/α)
    assert raw == pytest.approx(list((0.03 * sensitivity / 0.05) ** (1 / alpha)), rel=1e-9)
    # Dividing the measure by a constant moves every point by that constant^(1/α).
    assert out["ratio"] == pytest.approx(factor ** (1 / alpha), rel=1e-9)
    assert out["conditions"]["smoother"]["exponent"] == pytest.approx(alpha, rel=1e-9)


def test_the_felt_ratio_pairs_the_trials_of_one_subject_and_stiffness():
    trials = _trials(2)
    measure = _measure(trials, {"raw": 0.06, "smoother": 0.02}, 1.0)
    measure[0] = 0.0  # nothing to feel in one raw trial: its pair is left out
    out = felt_ratio(trials, measure, 2, len(GRID))
    assert out["median"] == pytest.approx(3.0) and out["n"] == 2 * len(GRID) - 1
