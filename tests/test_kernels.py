"""The compiled laws: each against a hand computation or numpy's own."""

import math

import numpy as np
import pytest

from mhi_mujoco.core import kernels


def test_maximum_keeps_nan_as_numpy_does():
    assert kernels.maximum(1.0, 2.0) == 2.0 and kernels.maximum(3.0, -1.0) == 3.0
    assert math.isnan(kernels.maximum(1.0, np.nan)) and math.isnan(kernels.maximum(np.nan, 1.0))


@pytest.mark.slow
def test_a_nan_tick_makes_the_folded_maxima_nan():
    n = 2
    zeros3, zeros = np.zeros((n, 3)), np.zeros(n)
    ee_true = np.array([[0.1, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    sums = [np.zeros(n) for _ in range(2)] + [np.full(n, -np.inf) for _ in range(2)]
    lever, energy, energy_max = np.zeros(n), np.zeros(n), np.zeros(n)
    kernels.fold_tick(
        zeros3, ee_true, zeros3, zeros, np.array([[1.0, 0, 0], [1.0, 0, 0]]), zeros,
        *sums, lever, np.zeros(n, dtype=bool), zeros, np.zeros(n), False, True, zeros3,
        np.zeros((n, 3)), np.zeros((n, 3)), energy, energy_max,
    )  # fmt: skip
    _, error_sq_max, depth_true_max, _ = sums
    assert error_sq_max[0] == 0.1**2 and depth_true_max[0] == 0.1
    assert np.isnan(error_sq_max[1]) and np.isnan(depth_true_max[1]) and np.isnan(lever[1])


def test_equation_2_is_the_papers_step():
    # y + K (x - y) with K = 0.45: from 0 towards 1 mm.
    assert kernels.equation_2(0.0, 1e-3, 0.45) == 0.45 * 1e-3
    assert kernels.equation_2(2.0, 2.0, 0.3) == 2.0


def test_the_wall_force_points_out_of_the_wall_along_its_normal():
    push = np.array([2.0])
    normal = np.array([[0.6, 0.8, 0.0]])
    force = np.empty((1, 3))
    kernels.wall_force_rows(push, normal, force)
    np.testing.assert_array_equal(force, [[-1.2, -1.6, -0.0]])
