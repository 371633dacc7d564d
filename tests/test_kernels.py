"""The compiled laws: each against a hand computation or numpy's own."""

import math

import numpy as np
import pytest

from mhi_mujoco import kernels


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


def test_the_cache_is_keyed_over_every_kernel_file(tmp_path, monkeypatch):
    """A change to any file of the kernels' folder moves the cache to a fresh folder (a
    kernel calling a law of another file never keeps a stale copy), under the user's
    ``NUMBA_CACHE_DIR`` when set; numba's own setting is left as it was for others."""
    import os
    import shutil
    from pathlib import Path

    import numba

    real = kernels.cache_dir()
    for kernel in (kernels.fold_tick, kernels.proxy_rows):
        assert Path(kernel._cache._cache_path).is_relative_to(real)
    assert os.environ.get("NUMBA_CACHE_DIR", "") == numba.config.CACHE_DIR

    copy = tmp_path / "kernels"
    shutil.copytree(
        Path(kernels.laws.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__")
    )
    monkeypatch.setattr(kernels, "_HERE", copy)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    first = kernels.cache_dir()
    assert first.parent == tmp_path / "cache" and first.is_dir()
    assert first.name == real.name  # the same files, the same key
    with open(copy / "proxy.py", "a") as handle:
        handle.write("\n# an edit\n")
    assert kernels.cache_dir().name != first.name
