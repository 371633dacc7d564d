"""The psychophysical designs: their estimators on observers of known threshold, the
long format, the errors, and QUEST+ against an independent reference."""

import itertools
import math

import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.designs import (
    DESIGNS,
    STAIRCASE_TARGET,
    DesignSettings,
    Observers,
    quest_plus_choose,
    quest_plus_likelihood,
    quest_plus_parameters,
    quest_plus_update,
    simulate_design,
    spearman_karber,
)

GRID = np.linspace(0.3, 1.5, 30)  # the paper's grid [N/mm]
STEP_LN = math.log(GRID[1] / GRID[0])  # the grid's largest step in ln k


def _observers(tau: np.ndarray, width: float = 0.0, lapse: float = 0.0) -> Observers:
    return Observers(threshold=np.stack([tau, tau * 1.5], axis=1), width_ln=width, lapse=lapse)


# Noise-free observers (w = 0, no lapse) with thresholds well inside the grid: what each
# design's estimator can resolve at best, [ln k]:
# random_order: the largest grid stiffness below τ, so within one step below;
# method_of_limits: the geometric middle of the two grid stiffnesses around τ;
# constant_stimuli: the middle between the two levels around τ (half a level spacing,
#   log(1.5/0.3)/5/2 = 0.161);
# staircase: oscillates around τ with the small step (range/16 = 0.10) once it got there;
# quest_plus: within its threshold grid's spacing, 0.092 (its widths start at 0.06).
RESOLUTION_LN = {
    "random_order": STEP_LN,
    "method_of_limits": STEP_LN,
    "constant_stimuli": math.log(5) / 5 / 2,
    "staircase": math.log(5) / 16 * 1.01,
    "quest_plus": (math.log(5) + 0.6) / 24,
}


@pytest.mark.parametrize("design", DESIGNS)
def test_each_design_recovers_a_noise_free_observers_threshold(design):
    tau = np.exp(np.linspace(math.log(0.4), math.log(0.95), 12))
    data = simulate_design(design, _observers(tau), GRID, 120, np.random.default_rng(3))
    error = np.log(data.thresholds) - np.log(np.stack([tau, tau * 1.5], axis=1))
    assert np.all(np.abs(error) <= RESOLUTION_LN[design] + 1e-12), (design, error)
    if design == "random_order":  # the rule's threshold lies below τ, never above
        assert np.all(error <= 1e-12)


def test_the_staircase_converges_on_the_70_7_percent_point():
    rng = np.random.default_rng(5)
    tau = np.full(4000, 0.6)
    obs = _observers(tau, width=0.2)
    data = simulate_design("staircase", obs, GRID, 240, rng)
    target = np.log(obs.point(STAIRCASE_TARGET))  # 0.6·exp(0.2·0.545)
    bias = np.mean(np.log(data.thresholds) - target, axis=0)
    # Levitt's rule aims at 70.7 %; a finite run with a 0.1 step in ln k lands within a
    # fifth of the observer's width (0.04) of it, far from the 50 % point (0.109 away).
    assert np.all(np.abs(bias) < 0.04), bias


def test_spearman_karber_gives_the_mean_of_a_linear_cdf():
    # A cdf rising linearly from 0 at x = −0.5 to 1 at 4.5 (uniform, mean 2), read at
    # the integers 0..4: p = 0.1, 0.3, ..., 0.9; Spearman–Kärber is exact for it.
    x = np.arange(5.0)
    p = (x + 0.5) / 5
    assert spearman_karber(x, p) == pytest.approx(2.0, abs=1e-12)


@pytest.mark.parametrize("design", DESIGNS)
def test_the_long_format_holds_every_presentation_by_subject(design):
    tau = np.full(6, 0.6)
    data = simulate_design(design, _observers(tau, 0.2), GRID, 60, np.random.default_rng(0))
    n = data.subject.size
    assert data.condition.shape == data.stiffness_n_per_mm.shape == data.report.shape == (n,)
    assert n <= 6 * 60 and np.all(np.diff(data.subject) >= 0)
    per_condition = np.bincount(data.condition + 2 * data.subject, minlength=12)
    assert np.all(per_condition == per_condition[0])  # the conditions matched
    assert data.report.dtype == np.int8 and set(np.unique(data.report)) <= {0, 1}
    assert data.thresholds.shape == (6, 2)
    lo, hi = GRID[0] * (1 - 1e-12), GRID[-1] * (1 + 1e-12)
    assert np.all((data.stiffness_n_per_mm >= lo) & (data.stiffness_n_per_mm <= hi))


def test_observers_report_at_half_their_lapse_far_below_threshold():
    obs = _observers(np.array([1.0]), width=0.1, lapse=0.1)
    p = obs.probability(np.array([[[1e-3, 1.0, 1e3]]]).repeat(2, axis=1))
    assert p[0, 0] == pytest.approx([0.05, 0.5, 0.95], abs=1e-12)


def _run(design, observers, grid, trials):
    return simulate_design(design, observers, grid, trials, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda o: _run("bisection", o, GRID, 60), "design"),
        (lambda o: _run("staircase", o, GRID, 61), "multiple"),
        (lambda o: _run("staircase", o, GRID[::-1], 60), "grid"),
        (lambda o: _run("method_of_limits", o, GRID, 20), "complete"),
        (lambda o: Observers(threshold=np.array([[0.5, -1.0]]), width_ln=0.1), "threshold"),
        (lambda o: Observers(threshold=np.ones((2, 2)), width_ln=np.ones(3)), "width_ln"),
        (lambda o: Observers(threshold=np.ones((2, 2)), width_ln=0.1, lapse=1.0), "lapse"),
        (lambda o: DesignSettings(quest_lapses=(1.5,)), "quest_lapses"),
    ],
)  # fmt: skip
def test_bad_designs_and_observers_are_refused(call, match):
    with pytest.raises(ScenarioError, match=match):
        call(_observers(np.full(2, 0.6), 0.1))


# --- QUEST+ against a loop-based reference (Watson, J. Vision 17(3):10, 2017) ------------


def _phi(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


class ReferenceQuestPlus:
    """QUEST+ as the paper describes it, one parameter and one outcome at a time: a prior
    over the parameter grid; for each stimulus, each outcome's probability, the posterior
    it would leave and that posterior's entropy; the stimulus of least expected entropy;
    Bayes' rule for the outcome seen."""

    def __init__(self, ln_stimuli, ln_taus, widths, lapses):
        self.stimuli = list(ln_stimuli)
        self.params = list(itertools.product(ln_taus, widths, lapses))
        self.prior = [1.0 / len(self.params)] * len(self.params)

    @staticmethod
    def psi(x, params, outcome):
        ln_tau, w, lapse = params
        p_yes = lapse / 2 + (1 - lapse) * _phi((x - ln_tau) / w)
        return p_yes if outcome == 1 else 1.0 - p_yes

    def expected_entropy(self, i):
        total = 0.0
        for outcome in (0, 1):
            joint = [
                p * self.psi(self.stimuli[i], q, outcome)
                for p, q in zip(self.prior, self.params, strict=True)
            ]
            p_outcome = sum(joint)
            posterior = [j / p_outcome for j in joint]
            entropy = -sum(p * math.log(p) for p in posterior if p > 0)
            total += p_outcome * entropy
        return total

    def choose(self):
        entropies = [self.expected_entropy(i) for i in range(len(self.stimuli))]
        return entropies.index(min(entropies)), entropies

    def update(self, i, outcome):
        joint = [
            p * self.psi(self.stimuli[i], q, outcome)
            for p, q in zip(self.prior, self.params, strict=True)
        ]
        total = sum(joint)
        self.prior = [j / total for j in joint]


def test_quest_plus_matches_a_loop_based_reference_trial_by_trial():
    grid = np.linspace(0.3, 1.5, 12)
    settings = DesignSettings(
        quest_threshold_count=9,
        quest_threshold_margin_ln=0.17,  # not symmetric about the stimuli: no exact ties
        quest_widths_ln=(0.05, 0.15, 0.4),
        quest_lapses=(0.0, 0.05),
    )
    parameters = quest_plus_parameters(grid, settings)
    likelihood = quest_plus_likelihood(np.log(grid), parameters)
    ln_taus = np.linspace(math.log(0.3) - 0.17, math.log(1.5) + 0.17, 9)
    reference = ReferenceQuestPlus(np.log(grid), ln_taus, (0.05, 0.15, 0.4), (0.0, 0.05))
    posterior = np.full((1, len(parameters)), 1.0 / len(parameters))
    truth = (math.log(0.7), 0.2, 0.02)
    draws = np.random.default_rng(11).random(25)
    for u in draws:
        index, entropy = quest_plus_choose(posterior, likelihood)
        ref_index, ref_entropy = reference.choose()
        assert int(index[0]) == ref_index
        np.testing.assert_allclose(entropy[0], ref_entropy, rtol=0, atol=1e-9)
        outcome = int(u < ReferenceQuestPlus.psi(math.log(grid[ref_index]), truth, 1))
        posterior = quest_plus_update(posterior, likelihood, index, np.array([outcome]))
        reference.update(ref_index, outcome)
        np.testing.assert_allclose(posterior[0], reference.prior, rtol=0, atol=1e-9)
