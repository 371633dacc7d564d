"""The boundary from the growth rate: the root of a line fitted across seeds, Fieller's
interval and its coverage, and the zwidth table's columns beside the votes' boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mhi_mujoco.analysis.boundary_fit import growth_root
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.studies.zwidth.analysis import zwidth_boundary

# A light grip's loop: growth 0.41 /s per N/mm through 0 at 2.22 N/mm.
SLOPE, ROOT = 0.41, 2.22


def _trials(stiffness, seeds, spread, rng):
    k = np.repeat(np.asarray(stiffness, dtype=float), seeds)
    return k, SLOPE * (k - ROOT) + spread * rng.standard_normal(k.size)


def test_the_root_of_a_noisy_line_and_the_coverage_of_its_interval():
    rng = np.random.default_rng(0)
    grid = ROOT * 2.0 ** (np.arange(-3, 3) / 4)  # off the root
    covered, widths = 0, []
    for _ in range(400):
        k, g = _trials(grid, 8, 0.05, rng)
        fit = growth_root(k, g, np.ones(k.size, bool))
        assert fit.fit == "growth_root"
        covered += fit.low <= ROOT <= fit.high
        widths.append(fit.high - fit.low)
    # A 95 % interval: 380 of 400 expected, the binomial's 2.5–97.5 % is 371–388.
    assert 368 <= covered <= 392
    assert np.median(widths) < 0.05 * ROOT


def test_without_scatter_the_root_is_exact():
    k = np.array([1.5, 1.5, 2.0, 2.0, 2.5, 2.5])
    fit = growth_root(k, SLOPE * (k - ROOT), np.ones(6, bool))
    assert fit.boundary == pytest.approx(ROOT, rel=1e-12)
    assert fit.low == pytest.approx(ROOT, rel=1e-9) and fit.high == pytest.approx(ROOT, rel=1e-9)
    assert fit.slope == pytest.approx(SLOPE)


def test_a_bouncing_trial_s_saturated_growth_is_left_out():
    # The unstable side clips: a bouncing trial reads a small positive growth (wall_press
    # at b = 4: +0.03 /s at 11.3 N/mm, against the line's +1.2): the bracket (8, 11.3)
    # with the bounce in the fit would put the root near 10.4 N/mm.
    k = np.array([5.66] * 4 + [8.0] * 4 + [11.3] * 4)
    g = np.where(k < 10, 0.41 * (k - 8.245), 0.03)
    bounced = k > 10
    fit = growth_root(k, g, ~bounced)
    assert fit.boundary == pytest.approx(8.245, rel=1e-9)
    naive = growth_root(k, g, np.ones(k.size, bool))
    assert naive.boundary > 9.0  # what reading the clipped cycles would give


def test_diverged_trials_grow_but_take_no_part_in_the_line():
    k = np.array([1.5, 1.5, 2.0, 2.0, 3.0, 3.0])
    g = np.array([-0.5, -0.5, -0.1, -0.1, math.inf, math.inf])
    linear = np.isfinite(g)
    fit = growth_root(k, g, linear)
    assert fit.fit == "growth_root" and fit.n_fit == 4
    assert fit.boundary == pytest.approx(2.125)  # the line through (1.5, −0.5), (2, −0.1)
    with pytest.raises(ScenarioError, match="NaN"):
        growth_root(k, np.where(linear, g, np.nan), linear)


def test_a_root_far_from_where_the_trials_change_side_gives_the_bracket():
    # Decaying rings whose rates hardly change with K (a tap's bouncing ring, wall_tap
    # with the oracle): the line's root lands far below the stiffness where the trials
    # start to grow.
    k = np.repeat([8.0, 11.3, 16.0, 22.6], 4)
    g = np.array([-0.30, -0.31, -0.29, -0.30, -0.28, -0.29, -0.27, -0.28] + [-0.26] * 4 + [0.3] * 4)
    fit = growth_root(k, g, k < 20)
    assert (fit.fit, fit.low, fit.high) == ("bracket", 16.0, 22.6)


def test_where_the_growth_does_not_cross_zero_on_the_grid():
    k = np.array([1.0, 2.0, 3.0])
    assert growth_root(k, [-1.0, -0.5, -0.1], [True] * 3).fit == "above_grid"
    below = growth_root(k, [0.1, 0.5, 1.0], [True] * 3)
    assert below.fit == "below_grid" and below.high == 1.0
    # Every trial near the crossing bounced: only the bracket is known.
    bracket = growth_root(k, [-0.5, 0.2, 0.3], [True, False, False])
    assert (bracket.fit, bracket.low, bracket.high) == ("bracket", 1.0, 2.0)


def test_a_slope_not_significant_gives_the_bracket_not_a_root():
    # Means −0.05 and +0.05 /s 0.1 N/mm apart, seeds scattered by ±0.55 /s: the slope
    # (1 /s per N/mm, its standard error 4.5) could be 0, and so the root anywhere:
    # Fieller's interval is open, and what is known is where the trials change side.
    k = np.repeat([2.0, 2.1], 3)
    g = np.array([-0.6, -0.05, 0.5, -0.5, 0.05, 0.6])
    fit = growth_root(k, g, np.ones(6, bool))
    assert (fit.fit, fit.low, fit.high, fit.n_fit) == ("bracket", 2.0, 2.1, 6)


def test_the_zwidth_table_takes_the_growth_boundary_and_keeps_the_votes():
    rng = np.random.default_rng(1)
    k, g = _trials([1.0, 1.41, 2.0, 2.83, 4.0], 8, 0.05, rng)
    table = {
        "k": list(k),
        "b": [0.0] * k.size,
        "growth_rate_per_s": list(g),
        "airtime_share": [0.0] * k.size,
        # The old threshold's votes: unstable from −0.1 /s up.
        "unstable": list(g >= -0.1),
    }
    (row,) = zwidth_boundary(table, "k", "b")
    # Within a factor 2 of the bracket (2.0, 2.83): 1.41 to 4.0 N/mm.
    assert row["fit"] == "growth_root" and row["n_growth"] == 32
    assert row["boundary_low"] <= ROOT <= row["boundary_high"]
    assert row["growth_slope"] == pytest.approx(SLOPE, rel=0.1)
    # The votes at a threshold read the boundary where the growth is −0.1 /s.
    assert row["fit_votes"] in ("logistic", "separated")
    assert row["boundary_votes"] < row["boundary"]
    # A table without growth rates (an older sweep's) takes the votes' boundary.
    del table["growth_rate_per_s"]
    (old,) = zwidth_boundary(table, "k", "b")
    assert old["boundary"] == old["boundary_votes"] and old["n_growth"] == 0
