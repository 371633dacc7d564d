import math

import numpy as np
import pytest

from mhi_mujoco.thresholds import (
    ANNOYED_AT_LOWEST,
    NEVER_ANNOYED,
    NON_MONOTONIC,
    mean_sem,
    stiffness_threshold,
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
