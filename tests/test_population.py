"""The population psychometric model: quadrature, recovery, coverage, edge cases."""

import json
import math

import numpy as np
import pytest
from scipy import integrate, optimize, special, stats

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.population import (
    PopulationParams,
    _log_likelihood,
    _Panel,
    fit_population,
    simulate_reports,
    subject_log_likelihood,
)
from mhi_mujoco.studies.coverage import (
    DEFAULT_CASES,
    CoverageCfg,
    load_coverage,
    population_case,
    run_coverage,
)

GRID = np.linspace(0.3, 1.5, 30)  # the experiment's stiffnesses [N/mm]
X = np.log(GRID)
TYPICAL = DEFAULT_CASES[0].params  # raw 0.5, smoother 0.9 N/mm; σ 0.55, ρ 0.8, w 0.35


def params(*, sigma=0.55, rho=0.8, width=0.35, lapse=0.0, means=(0.5, 0.9)):
    return population_case(
        "p", mean_n_per_mm=means, sigma_ln=(sigma,) * len(means), rho=rho, width_ln=width,
        lapse=lapse,
    ).params  # fmt: skip


def report_log_likelihood(t, codes, width, lapse):
    """Σ over one subject's reports of ln P(report | t), at each t (N,), by hand."""
    p = lapse / 2 + (1 - lapse) * special.ndtr((X[None, :] - t[:, None]) / width)
    with np.errstate(divide="ignore"):
        terms = np.where(codes == 1, np.log(p), np.where(codes == 0, np.log1p(-p), 0.0))
    return terms.sum(axis=1)


# Both regimes of the quadrature: w ≪ σ (a subject's likelihood in t is a fraction of w
# wide, about 0.05 sd here: the grid is refined; at the default 0.1 sd it errs by 7e-3
# nats) and w ~ σ.
SHARP = {"sigma": 0.6, "width": 0.05, "rho": 0.8, "lapse": 0.0}
BROAD = {"sigma": 0.55, "width": 0.35, "rho": 0.5, "lapse": 0.05}


@pytest.mark.parametrize("regime", [SHARP, BROAD], ids=["w<<sigma", "w~sigma"])
def test_one_condition_marginal_matches_adaptive_quadrature(regime):
    p = params(means=(0.5,), **{k: v for k, v in regime.items() if k != "rho"})
    reports = simulate_reports(p, GRID, 4, np.random.default_rng(3))
    ours = subject_log_likelihood(p, reports, GRID)
    mu, sigma = p.mu[0], p.sigma[0]
    for s in range(4):

        def integrand(t, s=s):
            ll = report_log_likelihood(np.array([t]), reports[s, 0], p.width, p.lapse)[0]
            return math.exp(ll) * stats.norm.pdf(t, mu, sigma)

        value, _ = integrate.quad(
            integrand, mu - 9 * sigma, mu + 9 * sigma, points=X, limit=500, epsabs=0, epsrel=1e-12
        )
        # 1e-6 nats: the trapezoid error is below 1e-12 and the truncation at ±6 sd is
        # measured at 1e-8 (a subject far in the tail feels it most).
        assert ours[s] == pytest.approx(math.log(value), abs=1e-6)


@pytest.mark.parametrize("regime", [SHARP, BROAD], ids=["w<<sigma", "w~sigma"])
def test_two_condition_marginal_matches_a_dense_grid_in_t(regime):
    p = params(**regime)
    reports = simulate_reports(p, GRID, 2, np.random.default_rng(4))
    ours = subject_log_likelihood(p, reports, GRID)
    # The reference: a 1000 × 1000 trapezoid in (t_1, t_2) itself, ±8 sd, with the
    # bivariate normal's own density: node spacing 0.01 ln units, a third of the sharp
    # regime's ~w/3 (and no shared code with the model's standardized product grid).
    n = 1000
    t = [np.linspace(m - 8 * s, m + 8 * s, n) for m, s in zip(p.mu, p.sigma, strict=True)]
    s1, s2 = p.sigma
    cov = [[s1**2, p.rho * s1 * s2], [p.rho * s1 * s2, s2**2]]
    grid_t = np.stack(np.meshgrid(t[0], t[1], indexing="ij"), axis=-1)
    log_f = stats.multivariate_normal(p.mu, cov).logpdf(grid_t)
    trapezoid = np.r_[0.5, np.ones(n - 2), 0.5]
    log_w = [np.log((ti[1] - ti[0]) * trapezoid) for ti in t]
    for s in range(2):
        ll = [report_log_likelihood(t[c], reports[s, c], p.width, p.lapse) for c in (0, 1)]
        a = ll[0][:, None] + log_w[0][:, None] + log_f + ll[1][None, :] + log_w[1][None, :]
        # 1e-6 nats: the two quadratures agree to 1e-7 (the ±6 sd truncation, above).
        assert ours[s] == pytest.approx(special.logsumexp(a), abs=1e-6)


def test_one_report_per_condition_gives_the_bivariate_normal_probability():
    # Without lapses a report is ln k − t − w·ε > 0, ε standard normal, so with one report
    # per condition P(yes, no) is a bivariate normal orthant: exact, no quadrature.
    p = params(rho=0.8, width=0.2, means=(0.5, 0.9))
    reports = np.full((2, 2, GRID.size), -1, dtype=np.int8)  # −1: no report
    reports[0, :, 5] = (1, 0)  # yes at 0.51 N/mm raw, no at 0.51 N/mm smoother
    reports[1, :, 20] = (1, 1)
    s1, s2 = (math.hypot(s, p.width) for s in p.sigma)
    r = p.rho * p.sigma[0] * p.sigma[1] / (s1 * s2)
    ours = subject_log_likelihood(p, reports, GRID)
    for s, (i, signs) in enumerate([(5, (1, -1)), (20, (1, 1))]):
        a = [signs[c] * (X[i] - p.mu[c]) / (s1, s2)[c] for c in (0, 1)]
        cov = [[1, signs[0] * signs[1] * r], [signs[0] * signs[1] * r, 1]]
        exact = stats.multivariate_normal.cdf(a, [0, 0], cov, abseps=1e-12, releps=1e-12)
        assert ours[s] == pytest.approx(math.log(exact), abs=1e-7)  # the cdf's own accuracy


def test_missing_reports_are_left_out():
    reports = simulate_reports(TYPICAL, GRID, 5, np.random.default_rng(5))
    holes = reports.copy()
    holes[:, :, 7] = -1
    keep = np.arange(GRID.size) != 7
    with_holes = subject_log_likelihood(TYPICAL, holes, GRID)
    without = subject_log_likelihood(TYPICAL, reports[:, :, keep], GRID[keep])
    np.testing.assert_allclose(with_holes, without, rtol=0, atol=1e-12)  # the same sums


def test_gradient_matches_central_differences():
    reports = simulate_reports(params(lapse=0.05), GRID, 20, np.random.default_rng(6))
    panel = _Panel.of(reports, GRID, ("raw", "smoother"))
    theta = panel.theta_of(params(lapse=0.05)) + 0.05  # away from the optimum
    _, grad = _log_likelihood(panel, theta, 0.1)
    h = 1e-6
    numeric = [
        (
            _log_likelihood(panel, theta + h * e, 0.1)[0].sum()
            - _log_likelihood(panel, theta - h * e, 0.1)[0].sum()
        )
        / (2 * h)
        for e in np.eye(theta.size)
    ]
    # Central differences of a sum near 400 nats are good to about 1e-7 relative.
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5)


def test_simulated_report_rate_is_the_marginal_probability():
    p = params(lapse=0.1)
    reports = simulate_reports(p, GRID, 20000, np.random.default_rng(7))
    assert reports.shape == (20000, 2, GRID.size) and reports.dtype == np.int8
    for c in (0, 1):
        exact = p.lapse / 2 + (1 - p.lapse) * stats.norm.cdf(
            (X - p.mu[c]) / math.hypot(p.sigma[c], p.width)
        )
        # 5 binomial standard errors of a share from 20000 subjects: 0.018.
        np.testing.assert_allclose(reports[:, c].mean(axis=0), exact, atol=0.018)


@pytest.fixture(scope="module")
def large_fit():
    truth = params(lapse=0.05)
    reports = simulate_reports(truth, GRID, 300, np.random.default_rng(8))
    return truth, fit_population(reports, GRID)


@pytest.mark.slow
def test_large_panel_recovers_the_parameters_within_three_standard_errors(large_fit):
    truth, fit = large_fit
    assert fit.converged and fit.n_subjects == 300 and fit.n_reports == 300 * 2 * 30
    pairs = [
        (fit.mu[0], fit.se_mu[0], truth.mu[0]),
        (fit.mu[1], fit.se_mu[1], truth.mu[1]),
        (fit.sigma[0], fit.se_sigma[0], truth.sigma[0]),
        (fit.sigma[1], fit.se_sigma[1], truth.sigma[1]),
        (fit.rho, fit.se_rho, truth.rho),
        (fit.width, fit.se_width, truth.width),
        (fit.lapse, fit.se_lapse, truth.lapse),
        (fit.ratio, fit.se_ratio, truth.ratio),
        (fit.mean_n_per_mm[0], fit.se_mean_n_per_mm[0], truth.mean_n_per_mm[0]),
    ]
    for estimate, se, true in pairs:
        # 3 standard errors: nine checks all pass together with probability above 0.97.
        assert 0 < se < 0.2 and abs(estimate - true) < 3 * se, (estimate, se, true)
    assert fit.ratio_low < fit.ratio < fit.ratio_high


def test_to_dict_is_plain_json_with_the_results_keys(large_fit):
    _, fit = large_fit
    data = json.loads(json.dumps(fit.to_dict()))
    assert set(data["conditions"]) == {"raw", "smoother"}
    assert data["conditions"]["raw"]["mean_n_per_mm"] == pytest.approx(fit.mean_n_per_mm[0])
    assert data["ratio_95"] == pytest.approx([fit.ratio_low, fit.ratio_high])
    assert data["converged"] is True and data["lapse"]["value"] == pytest.approx(fit.lapse)
    # The 25 %-75 % rise by solving Φ((ln k − t)/w) = 0.25 and 0.75 for k, in dB.
    k25, k75 = (
        optimize.brentq(lambda k, q=q: stats.norm.cdf(math.log(k) / fit.width) - q, 1e-3, 1e3)
        for q in (0.25, 0.75)
    )
    rise = data["slope"]["rise_25_75_percent_db_of_stiffness"]
    assert rise == pytest.approx(20 * math.log10(k75 / k25), rel=1e-9)


@pytest.fixture(scope="module")
def coverage():
    # 40 panels of 20 subjects of the typical case (see population_coverage for 200 each).
    return run_coverage(CoverageCfg(panels=40, cases=DEFAULT_CASES[:1]))


@pytest.mark.slow
def test_ratio_interval_covers_at_the_nominal_rate(coverage):
    ratio = coverage["cases"][0]["ratio"]
    assert ratio["failed"] == 0
    # Under 95 % coverage, P(covered <= 32 of 40) = 0.014: 33 is the binomial bound.
    assert ratio["covered"] >= 33
    # ... and not by being wide: an oracle who knew every subject's t exactly would get a
    # median width of 2·2.093·1.8·sqrt(2σ²(1 − ρ)/20) = 0.59; estimating t from the reports
    # widens it, measured 0.76 over 200 panels; 1.5 × the oracle is the bound.
    oracle = 2 * stats.t.ppf(0.975, 19) * TYPICAL.ratio * math.sqrt(2 * 0.55**2 * 0.2 / 20)
    assert ratio["median_interval_width"] < 1.5 * oracle


@pytest.mark.slow
def test_mean_intervals_cover_at_the_nominal_rate(coverage):
    for mean in coverage["cases"][0]["means"].values():
        assert mean["covered"] >= 33  # the binomial bound, as for the ratio


@pytest.mark.slow
def test_ratio_is_nearly_unbiased(coverage):
    ratio = coverage["cases"][0]["ratio"]
    # 40 panels: the median of estimates with a spread of about 0.17 (se_ratio) is known
    # to about 0.035; 0.1 is three of those.
    assert abs(ratio["median_bias"]) < 0.1


@pytest.mark.slow
def test_same_seed_same_coverage():
    cfg = CoverageCfg(panels=2, subjects=10, cases=DEFAULT_CASES[:2])
    assert run_coverage(cfg) == run_coverage(cfg)
    other = run_coverage(CoverageCfg(panels=2, subjects=10, seed=1, cases=DEFAULT_CASES[:2]))
    assert other != run_coverage(cfg)  # the seed is used


@pytest.mark.slow
def test_standard_errors_match_the_spread_of_repeated_fits():
    fits = [
        fit_population(simulate_reports(TYPICAL, GRID, 60, np.random.default_rng((9, i))), GRID)
        for i in range(16)
    ]
    log_ratio = np.log([f.ratio for f in fits])
    se = np.median([f.se_ratio / f.ratio for f in fits])
    # 16 fits estimate a spread to ±18 % (one sd); 30 % either way is the tolerance.
    assert 0.7 < se / log_ratio.std(ddof=1) < 1.3


def test_one_condition_fit_has_no_ratio():
    reports = simulate_reports(params(means=(0.5,)), GRID, 100, np.random.default_rng(10))
    fit = fit_population(reports, GRID, conditions=("raw",))
    assert fit.converged and math.isnan(fit.ratio) and math.isnan(fit.rho)
    data = fit.to_dict()
    assert data["rho"] is None and data["ratio_95"] == [None, None]
    # The mean of 100 subjects: within 3 of its standard errors of the truth.
    assert abs(fit.mean_n_per_mm[0] - 0.5) < 3 * fit.se_mean_n_per_mm[0]


def test_a_subject_without_reports_changes_nothing():
    reports = simulate_reports(TYPICAL, GRID, 20, np.random.default_rng(12))
    silent = np.concatenate([reports, np.full((1, 2, 30), -1, np.int8)])
    fit, with_silent = fit_population(reports, GRID), fit_population(silent, GRID)
    assert with_silent.n_subjects == 20 and with_silent.n_reports == fit.n_reports
    # Its marginal is its prior's mass, 1 − 2e-9, with no gradient: the same optimum, to
    # the optimiser's tolerance (1e-5 in the parameters, measured 1e-8 here).
    assert with_silent.ratio == pytest.approx(fit.ratio, rel=1e-6)
    assert with_silent.ratio_high == pytest.approx(fit.ratio_high, rel=1e-6)


def _steps() -> np.ndarray:
    t = np.random.default_rng(11).normal(-0.6, 0.5, (20, 2))
    return (X[None, None, :] > t[:, :, None]).astype(np.int8)  # every subject a clean step


@pytest.mark.parametrize(
    "reports",
    [
        np.zeros((20, 2, 30), np.int8),  # never annoyed: μ → ∞
        np.ones((20, 2, 30), np.int8),  # always annoyed: μ → −∞
        np.full((20, 2, 30), -1, np.int8),  # no reports at all
        _steps(),  # no report out of order: w → 0
        np.concatenate([_steps()[:, :1], np.zeros((20, 1, 30), np.int8)], axis=1),
    ],
    ids=["all-no", "all-yes", "none", "perfect-steps", "smoother-never"],
)
def test_reports_without_a_finite_optimum_give_a_failed_fit(reports):
    fit = fit_population(reports, GRID)
    assert not fit.converged
    assert math.isnan(fit.ratio) and all(math.isnan(m) for m in fit.mean_n_per_mm)
    data = json.loads(json.dumps(fit.to_dict()))
    assert data["converged"] is False and data["ratio"] is None


@pytest.mark.parametrize(
    ("reports", "grid", "conditions", "match"),
    [
        (np.zeros((20, 30), np.int8), GRID, ("raw", "smoother"), "must be"),
        (np.zeros((20, 2, 29), np.int8), GRID, ("raw", "smoother"), r"\(subjects >= 1, 2, 30\)"),
        (np.zeros((20, 1, 30), np.int8), GRID, ("raw", "smoother"), "must be"),
        (np.full((2, 2, 30), 2, np.int8), GRID, ("raw", "smoother"), "codes must be"),
        (np.zeros((2, 2, 30), np.int8), GRID[::-1], ("raw", "smoother"), "strictly increasing"),
        (np.zeros((2, 2, 30), np.int8), GRID - 0.5, ("raw", "smoother"), "> 0"),
        (np.zeros((2, 2, 30), np.int8), GRID, ("raw", "raw"), "distinct"),
        (np.zeros((2, 3, 30), np.int8), GRID, ("a", "b", "c"), "1 or 2"),
    ],
)
def test_bad_input_raises_value_error(reports, grid, conditions, match):
    with pytest.raises(ValueError, match=match):
        fit_population(reports, grid, conditions=conditions)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mu": (0.0, 0.0, 0.0), "sigma": (1.0,) * 3}, "1 or 2"),
        ({"mu": (0.0, 0.0), "sigma": (1.0,)}, "sigma"),
        ({"mu": (0.0,), "sigma": (0.0,)}, r"sigma\[0\] = 0.0"),
        ({"mu": (math.nan,), "sigma": (1.0,)}, r"mu\[0\]"),
        ({"mu": (0.0, 0.0), "sigma": (1.0, 1.0), "rho": 1.0}, "rho = 1.0"),
        ({"mu": (0.0,), "sigma": (1.0,), "width": -1.0}, "width = -1.0"),
        ({"mu": (0.0,), "sigma": (1.0,), "lapse": 1.0}, r"lapse = 1.0: must be in \[0, 1\)"),
    ],
)
def test_params_are_validated(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        PopulationParams(**{"width": 0.3, **kwargs})


def test_params_mean_and_ratio():
    p = PopulationParams(mu=(math.log(0.5), math.log(0.5)), sigma=(0.0001, 1.0), width=0.3)
    assert p.mean_n_per_mm[1] == pytest.approx(0.5 * math.exp(0.5), rel=1e-12)  # e^(μ+σ²/2)
    assert p.ratio == pytest.approx(math.exp(0.5), rel=1e-6)


def test_load_coverage_reads_means_and_defaults():
    cfg = load_coverage(
        {
            "panels": 5,
            "stiffness_count": 10,
            "case": [{"name": "a", "mean_n_per_mm": [0.5, 0.9], "sigma_ln": [0.5, 0.6],
                      "rho": 0.7, "width_ln": 0.3}],
        }
    )  # fmt: skip
    assert (cfg.panels, cfg.subjects, cfg.grid) == (5, 20, (0.3, 1.5, 10))
    (case,) = cfg.cases
    assert case.params.mean_n_per_mm == pytest.approx((0.5, 0.9), rel=1e-12)  # round trip
    assert (case.params.rho, case.params.lapse) == (0.7, 0.0)
    assert load_coverage({}).cases == DEFAULT_CASES


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"panel": 5}, "unknown key 'panel'.*valid keys: panels, subjects"),
        ({"case": [{"name": "a", "mean": [1.0]}]}, "unknown key 'mean'.*valid keys: name"),
        ({"case": [{"name": "a", "mean_n_per_mm": [0.5]}]}, "missing sigma_ln, width_ln"),
        ({"panels": 0}, "panels = 0"),
        ({"panels": "many"}, "must be an integer"),
        ({"stiffness_max_n_per_mm": 0.2}, "must exceed"),
        (
            {"case": [{"name": "a", "mean_n_per_mm": [0.5], "sigma_ln": [0.5],
                       "width_ln": 0.3, "rho": 2.0}]},
            "rho = 2.0",
        ),
    ],
)  # fmt: skip
def test_load_coverage_rejects_bad_tables(data, match):
    with pytest.raises(ScenarioError, match=match):
        load_coverage(data)


def test_a_tiny_panel_gives_unbounded_intervals_not_an_overflow():
    # Two subjects, three stiffnesses: one degree of freedom for the t quantile (12.7),
    # so the intervals can run past what a float holds; they become open, not an error.
    grid = np.array([0.3, 0.9, 1.5])
    reports = np.array([[[0, 0, 1], [0, 1, 1]], [[0, 1, 1], [0, 0, 1]]], dtype=np.int8)
    fit = fit_population(reports, grid)
    assert fit.ratio_low <= fit.ratio <= fit.ratio_high or not fit.converged
    json.dumps(fit.to_dict(), allow_nan=False)  # plain JSON: an infinite end is None
