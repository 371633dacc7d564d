import math

import numpy as np
import pytest

from mhi_mujoco.perception.thresholds import (
    ANNOYED_AT_LOWEST,
    FAILED_TRIAL,
    NEVER_ANNOYED,
    NON_MONOTONIC,
    Threshold,
    difference_interval,
    fit_interval_censored,
    fit_tolerances,
    mean_sem,
    spread,
    stiffness_threshold,
    threshold_interval,
    wilcoxon_signed_rank,
)

GRID = [0.3, 0.4, 0.5, 0.6]


@pytest.mark.parametrize(
    ("annoyed", "value", "cases"),
    [
        ([0, 0, 1, 1], 0.4, ()),  # the largest stiffness below the first annoying one
        ([0, 0, 0, 1], 0.5, ()),
        ([0, 0, 0, 0], 0.6, (NEVER_ANNOYED,)),  # censored at the top of the grid
        ([1, 1, 1, 1], 0.2, (ANNOYED_AT_LOWEST,)),  # one step below the grid
        ([0, 1, 0, 1], 0.3, (NON_MONOTONIC,)),  # the first annoying one decides
        ([1, 0, 0, 0], 0.2, (ANNOYED_AT_LOWEST, NON_MONOTONIC)),
    ],
)
def test_threshold_rule_on_hand_made_reports(annoyed, value, cases):
    threshold = stiffness_threshold(GRID, [bool(a) for a in annoyed])
    assert threshold.value == pytest.approx(value)
    assert threshold.cases == cases


def test_threshold_of_a_single_stiffness_annoying_is_zero():
    assert stiffness_threshold([0.5], [True]).value == 0.0


def test_threshold_rule_rejects_bad_grids():
    with pytest.raises(ValueError, match="strictly increasing"):
        stiffness_threshold([0.5, 0.4], [False, True])
    with pytest.raises(ValueError, match="non-empty"):
        stiffness_threshold([], [])


def test_mean_sem_of_known_values():
    mean, sem, n = mean_sem([1.0, 2.0, 3.0, math.nan])
    assert (mean, n) == (2.0, 3)
    assert sem == pytest.approx(1.0 / math.sqrt(3))  # sd 1, n 3


def test_wilcoxon_all_positive_gives_the_smallest_p():
    # n = 5, all positive: only 1 of the 32 sign patterns is as extreme on each side.
    test = wilcoxon_signed_rank([0.1, 0.2, 0.3, 0.4, 0.5])
    assert test.statistic == 15 and test.p_value == pytest.approx(2 / 32)


def test_wilcoxon_matches_the_exact_count_by_hand():
    # Ranks 1..8, one negative at rank 2: W− = 2; subsets of 1..8 with sum <= 2 are
    # {}, {1}, {2}: p = 2 · 3 / 256.
    test = wilcoxon_signed_rank([1, -2, 3, 4, 5, 6, 7, 8])
    assert test.p_value == pytest.approx(6 / 256)


def test_wilcoxon_drops_zeros_and_averages_tied_ranks():
    test = wilcoxon_signed_rank([0.0, 1.0, 1.0, -1.0, 2.0])
    assert (test.n, test.zeros) == (4, 1)
    assert test.statistic == pytest.approx(8.0)  # ranks 2, 2, 4 positive
    assert test.p_value == pytest.approx(0.5)
    assert wilcoxon_signed_rank([0.0, 0.0]).p_value == 1.0


def test_wilcoxon_is_symmetric_under_sign_flip():
    rng = np.random.default_rng(0)
    d = rng.normal(0.3, 1.0, size=12)
    assert wilcoxon_signed_rank(d).p_value == pytest.approx(wilcoxon_signed_rank(-d).p_value)


def test_wilcoxon_all_positive_with_ties_is_the_exact_count():
    # 20 differences on a grid, all positive, many tied (the paper panel's case): the
    # all-plus assignment is the only one as extreme on each side, whatever the ties:
    # p = 2 / 2^20 (scipy's untied exact distribution gives it exactly).
    d = 0.0414 * np.array(
        [5, 7, 7, 10, 10, 12, 13, 13, 13, 14, 14, 14, 15, 15, 17, 17, 18, 19, 19, 20]
    )
    test = wilcoxon_signed_rank(d)
    assert (test.statistic, test.n, test.zeros) == (210, 20, 0)
    assert test.p_value == pytest.approx(2 / 2**20, rel=1e-12)


def test_wilcoxon_float_noise_does_not_split_a_tie():
    # 0.5379310344827586 and ...587 are the same grid difference: one tie of two, ranks
    # 1.5 each, exactly as with equal numbers.
    a = wilcoxon_signed_rank([0.5379310344827586, -0.5379310344827587, 1.0])
    b = wilcoxon_signed_rank([0.5, -0.5, 1.0])
    assert a == b and a.statistic == 4.5


def test_spread_is_median_and_sample_sd():
    assert spread([1.0, 2.0, 4.0, math.nan]) == (2.0, pytest.approx(math.sqrt(7 / 3)))


@pytest.mark.parametrize(
    ("annoyed", "interval"),
    [
        ([0, 0, 1, 1], (0.4, 0.5)),  # tolerated 0.4, annoyed at 0.5
        ([0, 1, 0, 1], (0.3, 0.4)),  # non-monotonic: the first annoying one decides
        ([0, 0, 0, 0], (0.6, math.inf)),  # never annoyed: right-censored
        ([1, 1, 1, 1], (0.0, 0.3)),  # annoyed at the lowest: below the grid
        ([1, 0, 0, 0], (0.0, 0.3)),
    ],
)
def test_threshold_interval_brackets_the_tolerance(annoyed, interval):
    threshold = stiffness_threshold(GRID, [bool(a) for a in annoyed])
    assert threshold_interval(threshold, GRID) == pytest.approx(interval)


def test_threshold_interval_of_a_failed_trial_is_nan():
    lower, upper = threshold_interval(Threshold(math.nan, (FAILED_TRIAL,)), GRID)
    assert math.isnan(lower) and math.isnan(upper)


def test_difference_interval_holds_every_difference_of_its_members():
    raw, smoother = (0.3, 0.4), (0.5, 0.6)
    assert difference_interval(raw, smoother) == pytest.approx((0.1, 0.3))
    rng = np.random.default_rng(1)
    r, s = rng.uniform(*raw, 1000), rng.uniform(*smoother, 1000)
    lower, upper = difference_interval(raw, smoother)
    assert np.all((s - r > lower) & (s - r < upper))
    # Censored members: below the grid (lower 0) and never annoyed (upper inf).
    assert difference_interval((0.0, 0.3), (0.6, math.inf)) == (pytest.approx(0.3), math.inf)
    assert all(math.isnan(b) for b in difference_interval((math.nan, math.nan), smoother))


def test_mle_of_narrow_intervals_is_the_sample_mean_and_sd():
    # Intervals 2e-3 wide around a seeded sample: the MLE is that of the exact values, the
    # sample mean and the ddof-0 sd, to within the interval's half-width and the
    # optimiser's tolerance; the observed information gives se = sd / sqrt(n).
    rng = np.random.default_rng(7)
    x = rng.normal(0.6, 0.2, 200)
    fit = fit_interval_censored(x - 1e-3, x + 1e-3)
    assert fit.mean == pytest.approx(x.mean(), abs=1e-3)
    assert fit.sd == pytest.approx(x.std(), rel=1e-2)
    assert fit.se_mean == pytest.approx(fit.sd / math.sqrt(200), rel=1e-2)
    assert (fit.distribution, fit.n, fit.median) == ("normal", 200, fit.mean)


def test_lognormal_mle_of_narrow_intervals_matches_its_closed_form():
    # For exact log-normal data: μ, σ are the mean and ddof-0 sd of log x; mean e^(μ+σ²/2),
    # median e^μ; the delta method gives se² = mean²(σ²/n + σ⁴/(2n)).
    rng = np.random.default_rng(8)
    x = rng.lognormal(math.log(0.5), 0.4, 300)
    fit = fit_interval_censored(x * (1 - 1e-4), x * (1 + 1e-4), "lognormal")
    mu, sigma, n = np.log(x).mean(), np.log(x).std(), 300
    mean = math.exp(mu + sigma**2 / 2)
    assert fit.median == pytest.approx(math.exp(mu), rel=1e-3)
    assert fit.mean == pytest.approx(mean, rel=1e-3)
    assert fit.se_mean == pytest.approx(
        mean * math.sqrt(sigma**2 / n + sigma**4 / (2 * n)), rel=2e-2
    )


# Five subjects in grid cells of 0.1 N/mm, two never annoyed at the top (0.7).
CENSORED_ABOVE = ([0.4, 0.5, 0.6, 0.7, 0.7], [0.5, 0.6, 0.7, math.inf, math.inf])


def test_right_censoring_raises_the_mle_above_the_naive_mean():
    # The rule's values are the lower bounds, the censored ones entered at 0.7: mean 0.58.
    # The MLE places the two censored tolerances above 0.7, so it comes out above that and
    # above the mean of the cells' midpoints with the censored ones at 0.7 (0.62).
    lower, upper = CENSORED_ABOVE
    fit = fit_interval_censored(lower, upper)
    assert fit.mean > np.mean([0.45, 0.55, 0.65, 0.7, 0.7]) > np.mean(lower)
    # Mirroring the data mirrors the fit (left-censoring is the same maths).
    mirrored = fit_interval_censored(-np.array(upper), -np.array(lower))
    assert mirrored.mean == pytest.approx(-fit.mean, abs=1e-3)  # optimiser tolerance
    assert mirrored.sd == pytest.approx(fit.sd, rel=1e-2)


def test_tolerances_below_the_grid_are_left_censored_for_the_normal():
    intervals = [(0.0, 0.3), (0.3, 0.4), (0.4, 0.5), (0.5, 0.6)]
    by_hand = fit_interval_censored([-math.inf, 0.3, 0.4, 0.5], [0.3, 0.4, 0.5, 0.6])
    assert fit_tolerances(intervals) == by_hand
    assert fit_tolerances(intervals, "lognormal") == fit_interval_censored(
        *zip(*intervals, strict=True), "lognormal"
    )


@pytest.mark.parametrize(
    ("lower", "upper"),
    [
        ([0.7, 0.7], [math.inf, math.inf]),  # all never annoyed: μ → ∞
        ([0.4, 0.4, 0.4], [0.5, 0.5, 0.5]),  # all in one cell: σ → 0
        ([0.3, 0.4], [0.4, 0.5]),  # two neighbouring cells: σ → 0 at 0.4
        ([-math.inf, 0.7], [0.3, math.inf]),  # below and above, nothing between: σ → ∞
        ([math.nan], [math.nan]),  # nothing left
    ],
)
def test_mle_without_a_maximum_is_nan(lower, upper):
    fit = fit_interval_censored(lower, upper)
    assert math.isnan(fit.mean) and math.isnan(fit.se_mean)


@pytest.mark.parametrize(
    ("lower", "upper", "distribution", "message"),
    [
        ([0.1], [0.2], "gamma", "distribution = 'gamma': not one of"),
        ([0.2], [0.1], "normal", "lower < upper"),
        ([-0.1, 0.2], [0.1, 0.3], "lognormal", "lower bounds >= 0"),
    ],
)
def test_mle_rejects_bad_input(lower, upper, distribution, message):
    with pytest.raises(ValueError, match=message):
        fit_interval_censored(lower, upper, distribution)


def test_an_interval_that_says_nothing_is_left_out():
    # A subject never annoyed in either condition: its difference lies in (-inf, inf).
    lower, upper = [0.0, 0.1, 0.2, -np.inf], [0.1, 0.3, 0.4, np.inf]
    with_it = fit_interval_censored(lower, upper)
    without = fit_interval_censored(lower[:3], upper[:3])
    assert with_it.n == 3 and with_it.mean == pytest.approx(without.mean, rel=1e-12)
