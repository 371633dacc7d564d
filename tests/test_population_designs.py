"""The population model on presentations of any design: long-format records, repeated
presentations, guess and lapse rates, a width per condition, the width prior, and the
ratio interval's coverage under each design, simulated from a known truth."""

import json
import math
import time

import numpy as np
import pytest
from scipy import integrate, special, stats

from mhi_mujoco.perception import population
from mhi_mujoco.perception.designs import DESIGNS, Observers, simulate_design
from mhi_mujoco.perception.population import (
    DEFAULT_WIDTH_PRIOR,
    PopulationParams,
    WidthPrior,
    _log_likelihood,
    _Model,
    _objective,
    _Panel,
    fit_population,
    fit_population_records,
    simulate_reports,
)
from mhi_mujoco.studies.coverage import DEFAULT_CASES

GRID = np.linspace(0.3, 1.5, 30)  # the experiment's stiffnesses [N/mm]
TYPICAL = DEFAULT_CASES[0].params  # raw 0.5, smoother 0.9 N/mm; σ 0.55, ρ 0.8, w 0.35
SUBJECTS = 20
TRIALS = 60  # per subject, both conditions: the paper's 30 stiffnesses each


def table_records(reports: np.ndarray, grid: np.ndarray):
    """A (subjects, conditions, stiffnesses) table as long-format columns."""
    s, c, k = np.indices(reports.shape)
    return s.ravel(), c.ravel(), grid[k.ravel()], reports.ravel()


def tolerances(params: PopulationParams, subjects: int, rng) -> np.ndarray:
    """Each subject's log-tolerance per condition, (S, 2), drawn from the population."""
    z = rng.standard_normal((subjects, 2))
    z[:, 1] = params.rho * z[:, 0] + math.sqrt(1 - params.rho**2) * z[:, 1]
    return np.array(params.mu) + np.array(params.sigma) * z


def constant_stimuli(t, widths, guess, lapse, stimuli, repeats, rng):
    """Records of every subject seeing every stimulus ``repeats`` times per condition,
    with P = γ + (1 − γ − λ)·Φ((ln k − t)/w_c): what designs.Observers cannot draw (its
    lapses are symmetric, its width one per subject)."""
    s, c, k, _ = np.indices((t.shape[0], 2, stimuli.size, repeats))
    u = (np.log(stimuli)[k] - t[s, c]) / np.asarray(widths)[c]
    p = guess + (1 - guess - lapse) * special.ndtr(u)
    report = (rng.random(p.shape) < p).astype(np.int8)
    return s.ravel(), c.ravel(), stimuli[k].ravel(), report.ravel()


def ascending_series(params: PopulationParams, subjects: int, rng):
    """One ascending method-of-limits series per subject and condition, from a random
    start in the grid's lowest third, up to the first report (or off the grid): the
    design whose slope the reports cannot identify."""
    t = tolerances(params, subjects, rng)
    start = rng.integers(0, math.ceil(GRID.size / 3), size=t.shape)
    rows = []
    for (s, c), first in np.ndenumerate(start):
        for i in range(first, GRID.size):
            p = params.lapse / 2 + (1 - params.lapse) * special.ndtr(
                (math.log(GRID[i]) - t[s, c]) / params.width
            )
            report = int(rng.random() < p)
            rows.append((s, c, GRID[i], report))
            if report:
                break
    s, c, k, r = np.array(rows).T
    return s.astype(int), c.astype(int), k, r.astype(int)


def design_records(design: str, params: PopulationParams, rng):
    """A panel of ``SUBJECTS`` drawn from ``params`` and run through ``design``."""
    if design == "ascending_once":
        return ascending_series(params, SUBJECTS, rng)
    observers = Observers(
        threshold=np.exp(tolerances(params, SUBJECTS, rng)),
        width_ln=params.width,
        lapse=params.lapse,
    )
    data = simulate_design(design, observers, GRID, TRIALS, rng)
    return data.subject, data.condition, data.stiffness_n_per_mm, data.report


ALL_DESIGNS = (*DESIGNS, "ascending_once")


def coverage(design: str, panels: int, seed: int, params: PopulationParams = TYPICAL):
    """Over ``panels`` panels: how many 95 % ratio intervals hold the true ratio, how many
    fits failed, and the mean time per fit [s]."""
    covered = failed = 0
    seconds = 0.0
    for i in range(panels):
        records = design_records(design, params, np.random.default_rng((seed, i)))
        start = time.perf_counter()
        fit = fit_population_records(*records)
        seconds += time.perf_counter() - start
        failed += not fit.converged
        covered += bool(fit.ratio_low <= params.ratio <= fit.ratio_high)
    return covered, failed, seconds / panels


# --- the records' likelihood ---------------------------------------------------------


def test_records_of_a_table_give_the_table_fit():
    reports = simulate_reports(TYPICAL, GRID, SUBJECTS, np.random.default_rng(1))
    reports[3, 1, 4] = -1  # a missing report is dropped either way
    table = fit_population(reports, GRID)
    records = fit_population_records(*table_records(reports, GRID), width_prior=None)
    # The same likelihood from another start (the table's start uses its grid): the same
    # optimum to the optimiser's tolerance, 1e-5 in the parameters.
    assert records.converged and records.n_reports == table.n_reports == 1199
    assert records.log_likelihood == pytest.approx(table.log_likelihood, abs=1e-6)
    for name in ("ratio", "ratio_low", "ratio_high", "width", "rho"):
        assert getattr(records, name) == pytest.approx(getattr(table, name), rel=1e-4), name
    assert records.slope_prior == table.slope_prior == "none"


def test_row_order_and_labels_do_not_change_the_fit():
    s, c, k, r = table_records(simulate_reports(TYPICAL, GRID, 12, np.random.default_rng(2)), GRID)
    order = np.random.default_rng(3).permutation(s.size)
    names = np.array(["raw", "smoother"])[c]
    labels = np.array([f"subject-{i:02d}" for i in s])  # sorted as the numbers are
    plain = fit_population_records(s, c, k, r)
    shuffled = fit_population_records(labels[order], names[order], k[order], r[order])
    # The same counts in the same order of distinct stimuli: bit for bit.
    assert shuffled.ratio == plain.ratio and shuffled.se_ratio == plain.se_ratio


@pytest.mark.parametrize("lapse", ["symmetric", "guess_and_lapse", "none"])
def test_repeated_presentations_match_adaptive_quadrature(lapse):
    # One condition, two subjects, each stimulus shown 1-4 times: the likelihood of a
    # subject is the product over its presentations, p^yes·(1 − p)^no per stimulus.
    rng = np.random.default_rng(4)
    k = np.repeat(GRID[::3], rng.integers(1, 5, size=GRID[::3].size))
    subject = np.repeat([0, 1], k.size)
    stiffness = np.tile(k, 2)
    t_true = np.repeat([-0.7, -0.3], k.size)
    report = rng.random(subject.size) < special.ndtr((np.log(stiffness) - t_true) / 0.3)
    model = _Model(1, lapse=lapse)
    panel = _Panel.of_records(subject, np.zeros_like(subject), stiffness, report, ("raw",), model)
    mu, sigma, width, guess, miss = -0.6, 0.5, 0.3, 0.03, 0.06
    tail = {"symmetric": [guess + miss], "guess_and_lapse": [guess, miss], "none": []}[lapse]
    floor, top = {"symmetric": ((guess + miss) / 2,) * 2, "guess_and_lapse": (guess, miss),
                  "none": (0.0, 0.0)}[lapse]  # fmt: skip
    theta = np.array([mu, math.log(sigma), math.log(width), *tail])
    ours = _log_likelihood(panel, theta, 0.1)[0]
    for s in (0, 1):
        x, y = np.log(stiffness[subject == s]), report[subject == s]

        def integrand(t, x=x, y=y):
            u = (x - t) / width
            p, q = (
                floor + (1 - floor - top) * special.ndtr(u),
                top + (1 - floor - top) * special.ndtr(-u),
            )
            with np.errstate(divide="ignore"):  # a log of 0 in the branch not taken
                ll = np.sum(np.where(y, np.log(p), np.log(q)))
            return math.exp(ll) * stats.norm.pdf(t, mu, sigma)

        value, _ = integrate.quad(integrand, mu - 9 * sigma, mu + 9 * sigma, points=x[::4],
                                  limit=500, epsabs=0, epsrel=1e-12)  # fmt: skip
        # 1e-6 nats: the quadrature's error (test_population's bound for the same grid).
        assert ours[s] == pytest.approx(math.log(value), abs=1e-6)


@pytest.mark.parametrize(
    "model",
    [
        _Model(2, lapse="guess_and_lapse"),
        _Model(2, width_per_condition=True, lapse="none", prior=DEFAULT_WIDTH_PRIOR),
        _Model(2, width_per_condition=True, lapse="symmetric"),
    ],
    ids=["guess-and-lapse", "widths-none-prior", "widths-symmetric"],
)
def test_objective_gradient_matches_central_differences(model):
    rng = np.random.default_rng(5)
    records = constant_stimuli(tolerances(TYPICAL, 15, rng), (0.3, 0.4), 0.04, 0.02,
                               GRID[::5], 3, rng)  # fmt: skip
    panel = _Panel.of_records(*records, ("raw", "smoother"), model)
    theta = np.array([-0.8, -0.3, -0.6, -0.5, 1.0, *[-1.1] * model.n_width,
                      *[0.03] * model.n_lapse])  # fmt: skip
    _, grad = _objective(panel, theta, 0.1)
    h = 1e-6
    numeric = [
        (_objective(panel, theta + h * e, 0.1)[0] - _objective(panel, theta - h * e, 0.1)[0])
        / (2 * h)
        for e in np.eye(theta.size)
    ]
    # Central differences of a sum of a few hundred nats: good to about 1e-7 relative.
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5)


def test_the_log_path_in_blocks_matches_one_block(monkeypatch):
    # Far from the reports every subject's sum is tiny (the log path); in blocks of one
    # subject (small memory) it gives what one block gives.
    reports = simulate_reports(TYPICAL, GRID, 6, np.random.default_rng(6))
    panel = _Panel.of(reports, GRID, ("raw", "smoother"))
    theta = panel.theta_of(TYPICAL)
    theta[:2] += 4.0  # μ far above every report
    whole = _log_likelihood(panel, theta, 0.05)
    monkeypatch.setattr(population, "_BAD_CHUNK", 1)
    blocks = _log_likelihood(panel, theta, 0.05)
    np.testing.assert_allclose(blocks[0], whole[0], rtol=1e-13)  # the same sums
    np.testing.assert_allclose(blocks[1], whole[1], rtol=1e-12)


def test_many_distinct_stimuli_in_blocks_match_one_block(monkeypatch):
    rng = np.random.default_rng(7)
    k = np.exp(rng.uniform(math.log(0.3), math.log(1.5), 400))  # 400 distinct stimuli
    records = constant_stimuli(tolerances(TYPICAL, 8, rng), (0.35, 0.35), 0.0, 0.0, k, 1, rng)
    panel = _Panel.of_records(*records, ("raw", "smoother"), _Model(2))
    theta = panel.theta_of(TYPICAL)
    blocks = _log_likelihood(panel, theta, 0.1)
    monkeypatch.setattr(population, "_K_CHUNK", 10_000)
    whole = _log_likelihood(panel, theta, 0.1)
    np.testing.assert_allclose(blocks[0], whole[0], rtol=1e-12)  # sums in another order
    np.testing.assert_allclose(blocks[1], whole[1], rtol=1e-10)


# --- the new parameters ---------------------------------------------------------------


@pytest.fixture(scope="module")
def asymmetric_fit():
    rng = np.random.default_rng(8)
    t = tolerances(TYPICAL, 150, rng)
    records = constant_stimuli(t, (0.25, 0.45), 0.08, 0.03, GRID[::3], 4, rng)
    return fit_population_records(*records, width_per_condition=True, lapse="guess_and_lapse")


def test_guess_lapse_and_widths_are_recovered_within_three_standard_errors(asymmetric_fit):
    fit = asymmetric_fit
    assert fit.converged and fit.lapse_model == "guess_and_lapse" and math.isnan(fit.width)
    pairs = [
        (fit.guess, fit.se_guess, 0.08),
        (fit.lapse, fit.se_lapse, 0.03),
        (fit.width_per_condition[0], fit.se_width_per_condition[0], 0.25),
        (fit.width_per_condition[1], fit.se_width_per_condition[1], 0.45),
        (fit.ratio, fit.se_ratio, TYPICAL.ratio),
    ]
    for estimate, se, true in pairs:
        # 3 standard errors: five checks all pass together with probability above 0.98.
        assert 0 < se < 0.2 and abs(estimate - true) < 3 * se, (estimate, se, true)


def test_to_dict_adds_the_new_keys_and_keeps_the_old(asymmetric_fit):
    data = json.loads(json.dumps(asymmetric_fit.to_dict()))
    old = fit_population(simulate_reports(TYPICAL, GRID, 10, np.random.default_rng(9)), GRID)
    assert set(old.to_dict()) == set(data)  # the same top-level keys
    assert set(data["slope"]) >= {"width_ln_stiffness", "se", "per_condition", "prior"}
    assert data["slope"]["width_ln_stiffness"] is None  # a width per condition instead
    raw = data["slope"]["per_condition"]["raw"]["width_ln_stiffness"]
    assert raw == pytest.approx(asymmetric_fit.width_per_condition[0])
    assert data["lapse"]["model"] == "guess_and_lapse"
    assert data["lapse"]["guess"] == pytest.approx(asymmetric_fit.guess)
    assert old.to_dict()["lapse"]["guess"] == pytest.approx(old.lapse / 2)  # λ/2 symmetric
    assert old.to_dict()["model"] == population.MODEL and "guess + (1 - guess" in data["model"]
    assert data["slope"]["model"] == "per_condition" and old.width_model == "shared"


def test_method_of_limits_gets_the_width_prior_and_says_so():
    records = ascending_series(TYPICAL, SUBJECTS, np.random.default_rng(10))
    auto = fit_population_records(*records)
    assert auto.converged and auto.slope_prior == DEFAULT_WIDTH_PRIOR.describe()
    assert auto.to_dict()["slope"]["prior"].startswith("log-normal")
    # Unpenalised, only where the series start says anything about the width (and in
    # about one fit in six nothing: it runs to its floor).
    assert fit_population_records(*records, width_prior=None).slope_prior == "none"
    # A random-order panel identifies its slope: no prior.
    table = simulate_reports(TYPICAL, GRID, SUBJECTS, np.random.default_rng(11))
    assert fit_population_records(*table_records(table, GRID)).slope_prior == "none"


def test_a_tight_width_prior_holds_the_width_at_its_median():
    records = ascending_series(TYPICAL, SUBJECTS, np.random.default_rng(12))
    fit = fit_population_records(*records, width_prior=WidthPrior(median_ln=0.3, sd_log=0.01))
    # sd 0.01 in ln w: the data move w by a small fraction of that, 3 % at most.
    assert fit.converged and fit.width == pytest.approx(0.3, rel=0.03)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"report": [1, 0, 2]}, "codes must be"),
        ({"stiffness_n_per_mm": [0.5, -1.0, 0.7]}, "stiffness_n_per_mm holds -1.0"),
        ({"condition": ["raw", "smoother", "other"]}, "condition 'other': not one of"),
        ({"condition": [0, 1, 2]}, "condition indices 0..2: must be in 0..1"),
        ({"subject": [0, 1]}, r"subject of shape \(2,\)"),
        ({"lapse": "asymmetric"}, "lapse = 'asymmetric': must be one of symmetric"),
        ({"width_prior": 0.3}, "width_prior = 0.3: must be a WidthPrior"),
        ({"conditions": ("raw", "raw")}, "distinct"),
    ],
)
def test_bad_records_raise_value_error(kwargs, match):
    columns = {"subject": [0, 1, 1], "condition": [0, 1, 0],
               "stiffness_n_per_mm": [0.5, 0.6, 0.7], "report": [1, 0, 1]}  # fmt: skip
    options = {k: kwargs.pop(k) for k in list(kwargs) if k not in columns}
    columns.update(kwargs)
    with pytest.raises(ValueError, match=match):
        fit_population_records(*columns.values(), **options)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"median_ln": 0.0}, "width_prior.median_ln = 0.0"), ({"sd_log": -1.0}, "sd_log = -1.0")],
)
def test_width_prior_is_validated(kwargs, match):
    with pytest.raises(Exception, match=match):
        WidthPrior(**kwargs)


# --- coverage under each design, from a known truth -----------------------------------


# Fast: 20 panels a design (QUEST+, whose simulation takes 0.8 s a panel: 10). Under
# 95 % coverage P(covered <= 15 of 20) = 0.016 and P(covered <= 7 of 10) = 0.012: the
# bounds are 16 and 8; no more than one failed fit.
FAST = dict.fromkeys(ALL_DESIGNS, (20, 16)) | {"quest_plus": (10, 8)}


@pytest.mark.parametrize("design", ALL_DESIGNS)
def test_ratio_interval_covers_under_every_design(design):
    panels, bound = FAST[design]
    covered, failed, _ = coverage(design, panels, seed=100)
    assert failed <= 1 and covered >= bound, (covered, failed)


# Slow: 60 panels a design (with the fast test's 20, 80). Under 95 % coverage
# P(covered <= 51 of 60) = 0.003: the bound is 52 at the nominal rate; the single
# ascending series, which covers about 90 % (measured on 200 panels, see population's
# docstring), gets 48 (P(covered <= 47 of 60) < 0.005 at 90.5 %).
SLOW_PANELS = 60
SLOW_BOUNDS = dict.fromkeys(ALL_DESIGNS, 52) | {"ascending_once": 48}


@pytest.mark.slow
@pytest.mark.parametrize("design", ALL_DESIGNS)
def test_ratio_interval_covers_over_60_more_panels_of_every_design(design):
    covered, failed, _ = coverage(design, SLOW_PANELS, seed=200)
    assert failed <= 2 and covered >= SLOW_BOUNDS[design], (covered, failed)
