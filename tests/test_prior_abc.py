"""The ABC maths of the prior study (``studies/prior/abc.py``) against problems whose
posterior is known: pure numpy, no simulation."""

import math

import numpy as np
import pytest

from mhi_mujoco.studies.prior import abc


def _linear_gaussian(n: int, noise: float, seed: int = 0):
    """theta ~ N(0, 1), s = theta + N(0, noise^2): the posterior given s_obs is
    N(s_obs / (1 + noise^2), noise^2 / (1 + noise^2))."""
    rng = np.random.default_rng(seed)
    theta = rng.standard_normal(n)
    return theta, theta + noise * rng.standard_normal(n)


def _weighted_mean_sd(values, weights):
    mean = np.average(values, weights=weights)
    return mean, math.sqrt(np.average((values - mean) ** 2, weights=weights))


def test_the_regression_adjustment_recovers_the_exact_linear_gaussian_posterior():
    noise, observed = 0.5, 1.0
    theta, s = _linear_gaussian(40_000, noise)
    exact_mean, exact_sd = observed / (1 + noise**2), noise / math.sqrt(1 + noise**2)
    distances = abc.scaled_distances(s[:, None], np.array([observed]), np.array([1.0]))
    # Half the draws accepted: rejection alone is far too wide, the adjustment is exact
    # for a linear model with a constant residual (Beaumont et al. 2002).
    accepted, bandwidth = abc.accept_closest(distances, 0.5)
    weights = abc.epanechnikov(distances[accepted], bandwidth)
    adjusted, beta = abc.regression_adjust(
        theta[accepted, None], s[accepted, None], np.array([observed]), weights
    )
    # The slope of theta on s is 1 / (1 + noise^2) = 0.8; 40,000 draws fit it to ~0.01.
    assert beta[0, 0] == pytest.approx(1 / (1 + noise**2), abs=0.02)
    mean, sd = _weighted_mean_sd(adjusted[:, 0], weights)
    raw_mean, raw_sd = _weighted_mean_sd(theta[accepted], weights)
    # ~15,000 effective draws: the mean's MC error ~0.004, the sd's ~0.003.
    assert mean == pytest.approx(exact_mean, abs=0.02)
    assert sd == pytest.approx(exact_sd, abs=0.02)
    assert raw_sd > exact_sd + 0.08  # rejection alone: 0.57, wider (a test that can fail)
    assert abs(raw_mean - exact_mean) > 0.1


def test_an_irrelevant_second_summary_leaves_the_adjusted_posterior_exact():
    noise, observed = 0.5, np.array([1.0, 0.0])
    theta, s = _linear_gaussian(40_000, noise, seed=1)
    junk = np.random.default_rng(2).standard_normal(len(theta))
    summaries = np.column_stack([s, junk])  # (n, 2)
    distances = abc.scaled_distances(summaries, observed, np.array([1.0, 1.0]))
    accepted, bandwidth = abc.accept_closest(distances, 0.3)
    weights = abc.epanechnikov(distances[accepted], bandwidth)
    adjusted, beta = abc.regression_adjust(
        theta[accepted, None], summaries[accepted], observed, weights
    )
    assert abs(beta[1, 0]) < 0.03  # no weight on the junk summary
    mean, sd = _weighted_mean_sd(adjusted[:, 0], weights)
    assert mean == pytest.approx(0.8, abs=0.02)  # 1 / (1 + 0.25)
    assert sd == pytest.approx(0.5 / math.sqrt(1.25), abs=0.02)


def test_the_fit_on_a_bounded_prior_stays_inside_it_and_finds_the_posterior():
    # theta ~ U(0, 1), s = theta + N(0, 0.05^2), s_obs = 0.5: the posterior is
    # N(0.5, 0.05^2) (its truncation at 0 and 1 is 10 s.d.s away).
    rng = np.random.default_rng(3)
    theta = rng.random(20_000)
    s = theta + 0.05 * rng.standard_normal(theta.size)
    fit = abc.abc_fit(theta[:, None], s[:, None], np.array([0.5]), np.array([1.0]), 0.1,
                      [(0.0, 1.0, False)])  # fmt: skip
    assert fit.regressed and len(fit.accepted) == 2000
    assert np.all((fit.adjusted > 0) & (fit.adjusted < 1))
    p5, p50, p95 = abc.weighted_quantile(fit.adjusted[:, 0], fit.weights, [0.05, 0.5, 0.95])
    # 1.645 s.d.s either side; ~1,500 effective draws: quantiles good to ~0.005.
    assert p50 == pytest.approx(0.5, abs=0.01)
    assert (p5, p95) == pytest.approx((0.5 - 1.645 * 0.05, 0.5 + 1.645 * 0.05), abs=0.015)


def test_too_few_accepted_draws_skip_the_regression():
    theta = np.linspace(0.1, 0.9, 10)[:, None]
    s = np.column_stack([theta[:, 0], theta[:, 0] ** 2])  # two summaries need 4 draws
    fit = abc.abc_fit(theta, s, np.array([0.5, 0.25]), np.ones(2), 0.3, [(0.0, 1.0, False)])
    assert len(fit.accepted) == 3 and not fit.regressed
    np.testing.assert_array_equal(fit.adjusted, fit.theta)


def test_the_closest_share_and_its_bandwidth_give_every_accepted_draw_weight():
    d = np.array([0.5, 0.1, 0.3, 0.2, 0.4])
    accepted, bandwidth = abc.accept_closest(d, 0.4)
    assert list(accepted) == [1, 3] and bandwidth == 0.3  # the first draw left out
    assert np.all(abc.epanechnikov(d[accepted], bandwidth) > 0)
    assert abc.epanechnikov(np.array([0.0, 0.3, 1.0]), 0.3).tolist() == [1.0, 0.0, 0.0]


def test_the_logit_map_round_trips_and_the_log_one_too():
    x = np.array([0.3, 1.0, 2.9])
    for log in (False, True):
        back = abc.from_line(abc.to_line(x, 0.2, 3.0, log), 0.2, 3.0, log)
        np.testing.assert_allclose(back, x, rtol=1e-9)


def test_weighted_quantiles_match_numpy_for_equal_weights_and_follow_the_weights():
    v = np.arange(1.0, 102.0)
    q = abc.weighted_quantile(v, np.ones_like(v), [0.05, 0.5, 0.95])
    np.testing.assert_allclose(q, np.percentile(v, [5, 50, 95]), atol=0.6)  # midpoint rule
    assert abc.weighted_quantile([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], [0.5])[0] == 3.0


def test_the_mad_is_a_normals_sd():
    v = np.random.default_rng(4).standard_normal((20_000, 2)) * [1.0, 3.0]
    np.testing.assert_allclose(abc.mad(v), [1.0, 3.0], rtol=0.03)  # ~1 % MC error


def test_the_bootstrap_error_of_a_mean_is_the_standard_error_and_clusters_widen_it():
    rng = np.random.default_rng(5)
    n, clusters = 400, 8
    groups = np.repeat(np.arange(clusters), n // clusters)
    # A shared offset per cluster (sd 1) and the draws' own noise (sd 1).
    values = rng.standard_normal(clusters)[groups] + rng.standard_normal(n)
    iid = abc.bootstrap_se(lambda i: values[i].mean(), n, resamples=400, seed=1)
    assert float(iid) == pytest.approx(values.std(ddof=1) / math.sqrt(n), rel=0.2)
    clustered = abc.bootstrap_se(lambda i: values[i].mean(), n, groups=groups, resamples=400)
    assert float(clustered) > 2 * float(iid)  # ~sqrt(1/8 + 1/400) against sqrt(2/400)
    assert math.isnan(float(abc.bootstrap_se(lambda i: math.nan, n, resamples=5)))
