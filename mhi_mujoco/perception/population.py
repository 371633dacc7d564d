"""The population psychometric model: every annoyance report, one likelihood.

The threshold rule (``thresholds``) keeps one number per subject and condition, the
stiffness below the first report, and drops every later report; its mean is biased
(imputed below the grid, censored above it). This module fits a model to *every* binary
report instead:

- Subject s has in condition c a log-tolerance t_sc [ln(N/mm)]. Across subjects
  (t_s,raw, t_s,smoother) is bivariate normal: means μ_c, standard deviations σ_c,
  correlation ρ (one condition: univariate). ρ is the subject's own sensitivity acting in
  both conditions; leaving it out would make the ratio's interval wrong.
- A report at stiffness k [N/mm] has probability

      P(report | k, t) = λ/2 + (1 − λ)·Φ((ln k − t)/w),

  w the psychometric function's standard deviation in ln stiffness (shared by the
  conditions), λ in [0, 1) the share of stimulus-independent responses, half of them
  reports. Reports are independent given t; missing ones (code −1) are left out.
- Per condition the mean tolerance is exp(μ + σ²/2) [N/mm] and the median exp(μ); the
  headline ``ratio`` is mean_smoother / mean_raw (the ratio of means, as the paper's ratio
  of mean thresholds), ``ratio_median`` = exp(μ_2 − μ_1).

Any design (``fit_population_records``): the presentations one row each, any number per
subject, condition and stiffness, at any stiffnesses. A subject's likelihood given t is the
product over its presentations, p^yes·(1 − p)^no per distinct stimulus (identical stimuli
counted once, with their counts). Staircases, QUEST+ and the method of limits choose the
next stimulus from earlier reports only, so the choice rule leaves the likelihood as it is.
``fit_population`` is the table form (one report per subject, condition and stiffness) of
the same likelihood, with the defaults below, and gives the numbers it always gave.

- Lapses (``lapse``): "symmetric" as above; "guess_and_lapse": a guess rate γ (reports
  far below the tolerance) and a lapse rate λ (silences far above it) apart,
  P = γ + (1 − γ − λ)·Φ((ln k − t)/w), each in [0, 0.5]; "none": P = Φ((ln k − t)/w).
- ``width_per_condition``: a width w_c per condition instead of one.
- A width prior (``WidthPrior``, log-normal on w, default median 0.25 ln units, sd of ln w
  0.5), for designs whose reports cannot identify the slope: in a method-of-limits
  series every silence lies below every report, a clean step, whatever w; the likelihood
  knows w only from where the series start, and often not at all (the width runs to its
  floor). Maximum likelihood on one ascending series per subject and condition (random
  start in the grid's lowest third, the typical case below, 20 subjects, seed 200, 200
  panels) failed 36 times and its ratio interval held the truth in 149/200 (0.745); with
  the prior 1 failure and 181/200 (0.905). ``width_prior="auto"`` (the default of
  ``fit_population_records``) maximises with the prior when every subject's reports in
  every condition are a clean step, or when the unpenalised fit fails; ``slope_prior``
  names what was used. The prior's log density is added to the log-likelihood (and its
  curvature to the information); ``log_likelihood`` is the reports' alone.

Coverage per design, simulated from a known truth (``tests/test_population_designs.py``:
``studies.coverage``'s typical case, raw 0.5 N/mm, smoother 0.9, σ 0.55, ρ 0.8, w 0.35,
λ 0; 20 subjects with 60 presentations each (30 a condition) through
``designs.simulate_design``; 200 panels a design, seed 200; intervals as below):
random order 193/200 (0.965), method of limits (alternating series, random starts)
193/200, constant stimuli with repeats 195/200, 1-up-2-down staircase 195/200, QUEST+
193/200, one ascending series 181/200 (0.905); no fit failed but one of the ascending
series (its smoother condition explained by lapses of 22 %, μ at its bound). With lapses
of 5 % (the lapse case, λ 0.05, ratio 1.8; 100 panels a design, seed 300): 94, 95, 96,
94, 97 and 87 of 100 in the same order, 2 failures (both one ascending series). One
ascending series is the weak design: a start above the subject's tolerance censors it,
and its Wald interval is too narrow (the log ratio's spread over panels 0.24, the median
standard error 0.17). A fit took 0.05–0.1 s (random order, method of limits, constant
stimuli), 0.15 s (QUEST+), 0.7 s (the staircase: its continuous stimuli give some 150
distinct ones a condition), on a shared two-core machine.

The fit maximises the marginal likelihood, each subject's t integrated out by the trapezoid
rule on a grid of G nodes in standardized units z = (t − μ_c)/σ_c, ±6 sd in steps of 0.1
sd, finer where w/σ is small (``population_quadrature``: the grid, its step and its
measured accuracy). The bivariate case needs no conditional grid: on the product of the two
marginal grids the joint density in (z_1, z_2) depends on ρ alone, so a subject's marginal
likelihood is the bilinear form L_1ᵀ·F(ρ)·L_2 of its two per-condition likelihood vectors,
cost O(S·G²). Each L_c is one matrix product of the subject's report counts with ln p and
ln(1 − p) on the grid (in blocks of 256 stimuli), scaled by its maximum so that nothing
underflows; a subject whose sum is still tiny (parameters far from its reports) is summed
in logs instead, a few subjects at a time: (subjects, G, G) arrays of at most 4e6 numbers,
so that on the finest grid (1201 nodes) 40 such subjects peak at 0.36 GB, not 2.5 GB
(measured). The gradient is analytic (posterior expectations of the per-node derivatives),
so scipy's bounded truncated Newton (TNC) converges in about 30 evaluations, and the
observed information is the central-difference Jacobian of that gradient.

Where the pieces are: ``population_params`` (``PopulationParams``, ``WidthPrior``, the fit's
parameter vector), ``population_reports`` (the reports as the likelihood uses them, their
checks, the parameters' bounds and what a parameter on its bound means),
``population_quadrature`` (the quadrature grid, its step and its accuracy, and the
psychometric table on it), ``population_fit`` (``PopulationFit``, and the intervals of the
means and the ratio, with their measured coverage); this module holds the marginal
likelihood, the maximisation and the entry points, and re-exports the public names.

One fit of a 20-subject, two-condition, 30-stiffness panel takes about 0.1 s on a shared
two-core machine (0.09 s a fit over the 800 fits of the default coverage study).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import scipy.optimize
import scipy.special

from mhi_mujoco.perception.population_fit import (
    CONFIDENCE,
    INTERVAL_METHOD,
    MODEL,
    PopulationFit,
    _failed,
    _summarise,
)
from mhi_mujoco.perception.population_params import (
    _LAPSE_PARAMETERS,
    DEFAULT_WIDTH_PRIOR,
    NO_PRIOR,
    LapseModel,
    PopulationParams,
    WidthPrior,
    _Model,
    _unpack,
    _Values,
)
from mhi_mujoco.perception.population_quadrature import (
    _Z_STEP,
    _exp,
    _Nodes,
    _nodes,
    _product,
    _psychometric,
    _z_step,
)
from mhi_mujoco.perception.population_reports import (
    _check_conditions,
    _check_grid,
    _Panel,
)

__all__ = [
    "CONFIDENCE",
    "DEFAULT_WIDTH_PRIOR",
    "INTERVAL_METHOD",
    "MODEL",
    "NO_PRIOR",
    "LapseModel",
    "PopulationFit",
    "PopulationParams",
    "WidthPrior",
    "fit_population",
    "fit_population_records",
    "simulate_reports",
    "subject_log_likelihood",
]

_HESSIAN_STEP = 1e-4  # central-difference step of the gradient, in the fitted coordinates
_K_CHUNK = 256  # stimuli per block of the psychometric table: (2·256, 5·1201) at most
_BAD_CHUNK = 4_000_000  # elements of the (subjects, G, G) log path per block (32 MB)


def simulate_reports(
    params: PopulationParams,
    grid_n_per_mm: Sequence[float] | np.ndarray,
    subjects: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Draw a panel from the model: every subject sees every stiffness once per condition.

    Args:
      params: the population.
      grid_n_per_mm: the stiffnesses [N/mm], > 0.
      subjects: how many, >= 1.
      rng: the source of randomness (tolerances first, then reports).

    Returns:
      (subjects, conditions, stiffnesses) int8: 1 reported annoying, 0 not.
    """
    x = np.log(_check_grid(grid_n_per_mm))
    if subjects < 1:
        raise ValueError(f"subjects = {subjects!r}: must be >= 1")
    mu, sd = np.array(params.mu), np.array(params.sigma)
    z = rng.standard_normal((subjects, mu.size))
    if mu.size == 2:  # ρ through the conditional t_2 | t_1
        z[:, 1] = params.rho * z[:, 0] + math.sqrt(1 - params.rho**2) * z[:, 1]
    t = mu + sd * z  # (S, C)
    u = (x - t[:, :, None]) / params.width  # (S, C, K)
    p = params.lapse / 2 + (1 - params.lapse) * scipy.special.ndtr(u)
    return (rng.random(p.shape) < p).astype(np.int8)


def fit_population(
    reports: np.ndarray,
    grid_n_per_mm: Sequence[float] | np.ndarray,
    *,
    conditions: Sequence[str] = ("raw", "smoother"),
) -> PopulationFit:
    """Fit the population model to every report by maximum marginal likelihood.

    The table form of ``fit_population_records`` (one report per subject, condition and
    stiffness; symmetric lapses, one width, no width prior).

    Args:
      reports: (subjects, conditions, stiffnesses) of 1 (annoyed), 0 (not), −1 (no report).
      grid_n_per_mm: the stiffnesses [N/mm], strictly increasing, > 0, at least 2.
      conditions: the names of the reports' conditions (1 or 2); with two the ratio is
        second / first.

    Returns:
      The fit; NaN with ``converged=False`` when the likelihood has no finite optimum
      (e.g. every report one way).

    Raises:
      ValueError: wrong shapes, a bad grid, codes other than −1, 0, 1.
    """
    return _fit(_Panel.of(reports, grid_n_per_mm, conditions))


def fit_population_records(
    subject: Sequence[Any] | np.ndarray,
    condition: Sequence[Any] | np.ndarray,
    stiffness_n_per_mm: Sequence[float] | np.ndarray,
    report: Sequence[int] | np.ndarray,
    *,
    conditions: Sequence[str] = ("raw", "smoother"),
    width_per_condition: bool = False,
    lapse: LapseModel = "symmetric",
    width_prior: WidthPrior | Literal["auto"] | None = "auto",
) -> PopulationFit:
    """Fit the population model to presentations of any design, one row each.

    Any number of presentations per subject, condition and stiffness, at any stiffnesses
    (a grid in random order, method-of-limits series, constant stimuli with repeats,
    staircases, QUEST+): a subject's likelihood is the product over its presentations,
    identical stimuli grouped with counts.

    Args:
      subject: (N,) subject labels (any hashable values).
      condition: (N,) condition names (members of ``conditions``) or integer indices.
      stiffness_n_per_mm: (N,) the stimulus of each presentation [N/mm], finite, > 0.
      report: (N,) 1 (annoyed), 0 (not), −1 (no report: left out).
      conditions: the conditions' names (1 or 2); with two the ratio is second / first.
      width_per_condition: a psychometric width per condition instead of one shared.
      lapse: "symmetric": P = λ/2 + (1 − λ)·Φ; "guess_and_lapse": P = γ + (1 − γ − λ)·Φ;
        "none": P = Φ.
      width_prior: a ``WidthPrior`` to maximise with; None: plain maximum likelihood;
        "auto": ``DEFAULT_WIDTH_PRIOR`` when the data cannot identify the slope (every
        subject's reports in every condition a clean step, as method-of-limits series
        are, or an unpenalised fit that fails), else none. ``slope_prior`` says which.

    Returns:
      The fit; NaN with ``converged=False`` when the likelihood has no finite optimum.

    Raises:
      ValueError: arrays of different lengths, unknown conditions, bad stiffnesses or
        codes, or an unknown ``lapse``.
    """
    if lapse not in _LAPSE_PARAMETERS:
        raise ValueError(f"lapse = {lapse!r}: must be one of {', '.join(_LAPSE_PARAMETERS)}")
    if not (width_prior is None or width_prior == "auto" or isinstance(width_prior, WidthPrior)):
        raise ValueError(f"width_prior = {width_prior!r}: must be a WidthPrior, 'auto' or None")
    names = _check_conditions(conditions)
    model = _Model(len(names), width_per_condition=bool(width_per_condition), lapse=lapse)
    panel = _Panel.of_records(subject, condition, stiffness_n_per_mm, report, names, model)
    if width_prior != "auto":
        return _fit(_with_prior(panel, width_prior))
    if not panel.separable():
        fit = _fit(panel)
        if fit.converged or not panel.identifiable():
            return fit
    return _fit(_with_prior(panel, DEFAULT_WIDTH_PRIOR))


def _with_prior(panel: _Panel, prior: WidthPrior | None) -> _Panel:
    return dataclasses.replace(panel, model=dataclasses.replace(panel.model, prior=prior))


def _fit(panel: _Panel) -> PopulationFit:
    """Maximise, refine the quadrature where w/σ is small, and summarise."""
    if not panel.identifiable():
        return _failed(panel)
    theta0 = _start(panel)
    bounds = panel.bounds()
    theta, converged = _maximise(panel, theta0, bounds, _Z_STEP)
    step = _z_step(panel, theta)
    # w/σ small: the default grid is too coarse for it; refine, unless the fit has
    # already failed (w at its floor would ask for the finest grid for nothing).
    if converged and step < _Z_STEP and panel.on_boundary(theta, bounds) is not None:
        theta, converged = _maximise(panel, theta, bounds, step)
    fixed = panel.on_boundary(theta, bounds) if converged else None
    if fixed is None:
        return _failed(panel)
    covariance = _covariance(panel, theta, fixed, step)
    loglik = float(_log_likelihood(panel, theta, step)[0].sum())
    return _summarise(panel, theta, covariance, fixed, loglik)


def subject_log_likelihood(
    params: PopulationParams,
    reports: np.ndarray,
    grid_n_per_mm: Sequence[float] | np.ndarray,
    *,
    z_step: float | None = None,
) -> np.ndarray:
    """Each subject's marginal log-likelihood of its reports, t integrated out [nats].

    The quadrature ``fit_population`` maximises (``population_quadrature``), exposed for
    model comparison and for checking it against a brute-force integral.

    Args:
      params: the population (as many conditions as ``reports``).
      reports: (subjects, conditions, stiffnesses) of 1, 0, −1.
      grid_n_per_mm: the stiffnesses [N/mm].
      z_step: the quadrature step [sd]; None: the one ``fit_population`` uses for these
        parameters (0.1, finer where w/σ is small).

    Returns:
      (subjects,) log-likelihoods.
    """
    names = tuple(f"c{i}" for i in range(len(params.mu)))
    panel = _Panel.of(reports, grid_n_per_mm, names)
    theta = panel.theta_of(params)
    return _log_likelihood(panel, theta, z_step or _z_step(panel, theta))[0]


def _condition_terms(panel: _Panel, i: int, t: np.ndarray, v: _Values) -> np.ndarray:
    """Per subject and node the log-likelihood of condition i's reports and its
    derivatives, (B, S, G); the stimuli in blocks of ``_K_CHUNK`` (a staircase's
    continuous stimuli can number hundreds), so that the psychometric table stays small."""
    x, counts = panel.xs[i], panel.counts[i]
    k, blocks = x.size, 3 + panel.model.n_lapse
    lapse = panel.model.lapse
    if k <= _K_CHUNK:
        total = (
            _product(counts, _psychometric(x, t, v.widths[i], v, lapse))
            if k
            else np.zeros((counts.shape[0], blocks * t.size))  # a condition without reports
        )
    else:
        total = np.zeros((counts.shape[0], blocks * t.size))
        for a in range(0, k, _K_CHUNK):
            b = min(a + _K_CHUNK, k)
            block = np.concatenate([counts[:, a:b], counts[:, k + a : k + b]], axis=1)
            total += _product(block, _psychometric(x[a:b], t, v.widths[i], v, lapse))
    return total.reshape(-1, blocks, t.size).transpose(1, 0, 2)


def _log_likelihood(panel: _Panel, theta: np.ndarray, step: float):
    """Per-subject marginal log-likelihoods (S,) and the gradient of their sum in theta."""
    model = panel.model
    c = model.ncond
    v = _unpack(theta, model)
    nodes = _nodes(step)
    z = nodes.z
    terms = [_condition_terms(panel, i, v.mu[i] + v.sigma[i] * z, v) for i in range(c)]
    # per condition (B, S, G): ln L, d/dt, d/d ln w, d/d each lapse parameter
    if c == 1:
        a = terms[0][0] + nodes.log_prior
        total = scipy.special.logsumexp(a, axis=1)
        posterior = [_exp(a - total[:, None])]
    else:
        total, posterior, d_rho = _joint(terms[0][0], terms[1][0], nodes, v.rho)
    grad = np.zeros(theta.size)
    for i in range(c):
        _, d_t, d_w, *d_lapse = (np.sum(posterior[i] * a, axis=0) for a in terms[i])  # (G,)
        grad[i] = d_t.sum()
        grad[c + i] = (d_t @ z) * v.sigma[i]
        grad[model.width_index(i)] += d_w.sum()
        for j, d in enumerate(d_lapse):
            grad[model.lapse_start + j] += d.sum()
    if c == 2:
        grad[2 * c] = d_rho * (1 - v.rho**2)  # d/d atanh ρ
    return total, grad


def _joint(ll_1, ll_2, nodes: _Nodes, rho: float):
    """The bivariate marginal: L_1ᵀ·F(ρ)·L_2 per subject, in (z_1, z_2) on the product grid.

    The trapezoid rule on a lattice of step h integrates a normal to within its Fourier
    transform at the dual lattice: exp(−(2π/h)²·(1 − |ρ|)) along the diagonal, 3e-9 at
    h = 0.1 and |ρ| = 0.995. Returns the per-subject log-likelihood (S,), the posterior
    marginals of the two conditions' nodes [(S, G), (S, G)] and d(Σ log-likelihood)/dρ.
    """
    q = 1 - rho**2
    quad = (nodes.square - 2 * rho * nodes.product) / q
    log_f = nodes.log_weights2 - 0.5 * math.log(q) - 0.5 * quad  # (G, G)
    score = (rho + nodes.product - rho * quad) / q  # d ln f / dρ, (G, G)
    top_f, top_1, top_2 = log_f.max(), ll_1.max(axis=1), ll_2.max(axis=1)
    # Each factor scaled to its maximum and cut to 0 below e^-200 of it: a product of
    # three stays above e^-600 (no subnormals, which would slow the products a
    # hundredfold), and what is cut is below e^-190 of the largest term, negligible unless
    # the sum is itself tiny (then the log path below).
    f, l1, l2 = (
        np.exp(np.where(a < -200.0, -np.inf, a))
        for a in (log_f - top_f, ll_1 - top_1[:, None], ll_2 - top_2[:, None])
    )
    v = _product(l1, f)  # (S, G) over z_2
    m = np.sum(v * l2, axis=1)
    u = _product(l2, f.T)  # (S, G) over z_1
    d_rho = np.sum(_product(l1, f * score) * l2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        total = np.log(m) + top_1 + top_2 + top_f
        p1, p2 = l1 * u / m[:, None], l2 * v / m[:, None]
        d_rho = d_rho / m
    # Far from a subject's reports the sum can still be tiny: that one in logs, a few
    # subjects at a time, so that the (subjects, G, G) arrays stay near 32 MB even on the
    # finest grid (1201² nodes a subject).
    bad = np.flatnonzero(~(m > math.exp(-50.0)))
    per_block = max(1, _BAD_CHUNK // log_f.size)
    for start in range(0, bad.size, per_block):
        rows = bad[start : start + per_block]
        log_w = ll_1[rows, :, None] + log_f[None] + ll_2[rows, None, :]  # (B, G, G)
        total[rows] = scipy.special.logsumexp(log_w, axis=(1, 2))
        w = _exp(log_w - total[rows, None, None])
        p1[rows], p2[rows] = w.sum(axis=2), w.sum(axis=1)
        d_rho[rows] = np.sum(w * score, axis=(1, 2))
    return total, [p1, p2], float(d_rho.sum())


def _start(panel: _Panel) -> np.ndarray:
    """Starting values: each subject's t (from its share of reports on a table, else its
    own best t at a middling width), then the best of a few psychometric widths."""
    t, seen = _grid_start(panel) if panel.grid_start else _records_start(panel)  # (C, S)
    seen_all = np.all(seen > 0, axis=0)
    if seen_all.sum() >= 2:  # subjects without reports say nothing
        t = t[:, seen_all]
    mu = t.mean(axis=1)
    sigma = np.clip(t.std(axis=1), 0.1, 2.0)
    rho = []
    if panel.ncond == 2:
        r = np.corrcoef(t) if np.all(t.std(axis=1) > 0) else np.eye(2)
        rho = [math.atanh(float(np.clip(r[0, 1], -0.9, 0.9)))]
    m = panel.model
    lapse = {"symmetric": [0.02], "guess_and_lapse": [0.01, 0.01], "none": []}[m.lapse]
    candidates = [
        np.array([*mu, *np.log(sigma), *rho, *[math.log(w)] * m.n_width, *lapse])
        for w in (0.1, 0.25, 0.5)
    ]
    values = [_objective(panel, c, _Z_STEP)[0] for c in candidates]
    return candidates[int(np.argmin(np.nan_to_num(values, nan=np.inf)))]


def _grid_start(panel: _Panel) -> tuple[np.ndarray, np.ndarray]:
    """A subject reports at about the share of the grid's stiffnesses above its tolerance."""
    x = panel.xs[0]
    k = x.size
    counts = np.stack(panel.counts)  # (C, S, 2K)
    yes = counts[..., :k].sum(axis=2)  # (C, S)
    seen = counts.sum(axis=2)
    share = np.where(seen > 0, yes / np.maximum(seen, 1), 0.5)
    levels = np.concatenate([[x[0] - (x[1] - x[0])], x, [x[-1] + (x[-1] - x[-2])]])
    return np.interp(k - share * k + 0.5, np.arange(k + 2), levels), seen


def _records_start(panel: _Panel) -> tuple[np.ndarray, np.ndarray]:
    """Each subject's most likely t on a grid, at w = 0.2 with 4 % lapses: any design."""
    ts, seen = [], []
    for x, counts in zip(panel.xs, panel.counts, strict=True):
        k = x.size
        if k == 0:
            ts.append(np.zeros(counts.shape[0]))
            seen.append(np.zeros(counts.shape[0]))
            continue
        t = np.linspace(x[0] - 1.0, x[-1] + 1.0, 201)
        u = (x[None, :] - t[:, None]) / 0.2  # (T, K)
        p = 0.02 + 0.96 * scipy.special.ndtr(u)
        ll = _product(counts, np.concatenate([np.log(p), np.log1p(-p)], axis=1).T)  # (S, T)
        ts.append(t[np.argmax(ll, axis=1)])
        seen.append(counts.sum(axis=1))
    return np.array(ts), np.array(seen)


def _objective(panel: _Panel, theta: np.ndarray, step: float) -> tuple[float, np.ndarray]:
    """−(log-likelihood + the width prior's log density) and its gradient in theta."""
    total, grad = _log_likelihood(panel, theta, step)
    value, gradient = -float(total.sum()), -grad
    prior = panel.model.prior
    if prior is not None:
        m = panel.model
        index = slice(m.width_start, m.width_start + m.n_width)
        z = (theta[index] - math.log(prior.median_ln)) / prior.sd_log
        value += float(0.5 * np.sum(z * z))
        gradient[index] += z / prior.sd_log
    return value, gradient


def _maximise(panel, theta0, bounds, step) -> tuple[np.ndarray, bool]:
    def objective(theta):
        value, gradient = _objective(panel, theta, step)
        if not math.isfinite(value):
            return 1e300, np.zeros_like(theta)
        return value, gradient

    # Truncated Newton (TNC) rather than L-BFGS-B: the same optimum (to 1e-5 in theta,
    # 1e-9 nats), but scipy's L-BFGS-B calls a multithreaded BLAS whose idle workers spin,
    # which made whole fits three times slower on a loaded two-core machine.
    result = scipy.optimize.minimize(
        objective,
        np.clip(theta0, *np.array(bounds).T),
        jac=True,
        method="TNC",
        bounds=bounds,
        options={"maxfun": 1000},
    )
    # A line search can fail at the optimum (rounding); accept a small projected gradient
    # as well.
    lo, hi = np.array(bounds).T
    g = result.jac.copy()
    g[(result.x <= lo) & (g > 0)] = 0
    g[(result.x >= hi) & (g < 0)] = 0
    ok = bool(result.success or np.max(np.abs(g)) < 1e-3)
    return result.x, ok and bool(np.isfinite(result.fun))


def _covariance(panel, theta, fixed, step) -> np.ndarray:
    """Inverse observed information in theta, the width prior's curvature included (NaN
    rows and columns for ``fixed`` parameters, and everywhere when it is not positive
    definite)."""
    n = theta.size
    hessian = np.zeros((n, n))
    for j in range(n):
        h = _HESSIAN_STEP
        plus, minus = theta.copy(), theta.copy()
        plus[j] += h
        if j >= panel.model.lapse_start and theta[j] < h:  # λ, γ near 0: forward, >= 0
            minus[j] = theta[j]
            plus[j] = theta[j] + h
            h_total = h
        else:
            minus[j] -= h
            h_total = 2 * h
        g_plus = _objective(panel, plus, step)[1]
        g_minus = _objective(panel, minus, step)[1]
        hessian[:, j] = (g_plus - g_minus) / h_total
    hessian = (hessian + hessian.T) / 2
    free = ~fixed
    sub = hessian[np.ix_(free, free)]
    if not (np.all(np.isfinite(sub)) and np.all(np.linalg.eigvalsh(sub) > 0)):
        return np.full((n, n), np.nan)
    # A fixed parameter contributes nothing to the others' errors (0 in the delta
    # method); its own error is NaN (see population_fit._summarise).
    covariance = np.zeros((n, n))
    covariance[np.ix_(free, free)] = np.linalg.inv(sub)
    return covariance
