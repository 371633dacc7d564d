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

The fit maximises the marginal likelihood, each subject's t integrated out by the
trapezoid rule on a grid in standardized units z = (t − μ_c)/σ_c, ±6 sd (the normal's mass
beyond: 2e-9), in steps of 0.1 sd (121 nodes), finer where w/σ is small. A subject's
likelihood in t is sharp there (30 reports pin t to a fraction of w), and the trapezoid
rule on a smooth integrand errs by about exp(−2π²·(width/step)²). Measured against
nested adaptive quadrature (``scipy.integrate.quad``, relative tolerance 1e-10) for
single subjects of both conditions: w = 0.35, σ = 0.55, ρ = 0.8, λ = 0.05: 1e-14 nats at
0.1 sd, 1e-7 at 0.2 sd; w = 0.05, σ = 0.6: 7e-3 at 0.1 sd, 2e-5 at 0.07, 4e-9 at 0.05,
4e-14 at 0.02. So a subject's likelihood is about 0.6·w/σ wide in z, and the step is
min(0.1, 0.45·w/σ), at least 0.01 (``_z_step``; the fit refines the grid once it has
found w/σ). What remains is the truncation, measured at 1e-8 to 1e-7 nats (the tests).

The bivariate case needs no conditional grid: on the product of the two marginal grids the
joint density in (z_1, z_2) depends on ρ alone, so a subject's marginal likelihood is the
bilinear form L_1ᵀ·F(ρ)·L_2 of its two per-condition likelihood vectors, cost O(S·G²).
Each L_c is one matrix product of the subject's report counts with ln p and ln(1 − p)
on the grid (in blocks of 256 stimuli), scaled by its maximum so that nothing underflows;
a subject whose sum is still tiny (parameters far from its reports) is summed in logs
instead, a few subjects at a time: (subjects, G, G) arrays of at most 4e6 numbers, so that
on the finest grid (1201 nodes) 40 such subjects peak at 0.36 GB, not 2.5 GB (measured).
The gradient is analytic (posterior expectations of the per-node derivatives), so scipy's
bounded truncated Newton (TNC) converges in about 30 evaluations, and the observed
information is the central-difference Jacobian of that gradient.

Parameters are unconstrained (μ, log σ, atanh ρ, log w) except λ, which is fitted itself
in [0, 0.5]: with no lapses in the data its maximum sits on the boundary λ = 0, where a
logit would run off to −∞ and never report convergence. A parameter that ends on a
boundary where the model stays valid (λ = 0, σ at its floor, |ρ| at 0.995) is held fixed
for the standard errors of the others and gets none itself; one that ends on any other
bound (μ beyond 3 ln units outside the grid, σ or w at their ceilings, w at its floor: the
reports have no finite optimum, e.g. all one way, or every subject a perfect step) makes
the fit a failure, NaN and ``converged=False``.

The interval of the ratio is Wald's on the log ratio, ln(ratio) ± q·se (se by the delta
method), with q the t quantile of S − 1 degrees of freedom, S the subjects with reports
(2.093 for 20) rather than the normal 1.96; the means' intervals the same on ln(mean).
The log ratio's spread comes from the between-subject σ, estimated from S subjects, and
its observed-information error is up to about 20 % small with 20 subjects (as maximum
likelihood's are), so 1.96 undercovered. Measured with ``studies.coverage``'s four
default cases (raw 0.5 N/mm, smoother 0.85–0.9, σ 0.5–0.6, ρ 0.8 or 0, w 0.3–0.35, λ 0
or 0.05), 20 subjects, the share of intervals holding the true ratio over 500 panels per
case (seed 0: 200 panels, seed 1: 300), with q = 2.093: 0.964, 0.978, 0.944, 0.948; with
1.96: 0.950, 0.964, 0.930, 0.934. Profile-likelihood intervals were not tried: they need
some 15 constrained refits per panel, and the t quantile already lands in 0.94–0.98. The
per-case numbers are in ``studies.coverage``'s docstring.

One fit of a 20-subject, two-condition, 30-stiffness panel takes about 0.1 s on a shared
two-core machine (0.09 s a fit over the 800 fits of the default coverage study).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np
import scipy.optimize
import scipy.special
import scipy.stats

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import (
    Positive,
    Range,
    check_fields,
    finite_or_none,
    require_finite,
    require_positive,
)

_Z_HALF_RANGE = 6.0  # the quadrature grid's half-width [sd]: the tail beyond holds 2e-9
_Z_STEP = 0.1  # its step [sd] (see the module docstring) ...
_STEP_PER_WIDTH = 0.45  # ... or 0.45·w/σ where that is smaller ...
_Z_STEP_MIN = 0.01  # ... but not below: 1201 nodes, (G, G) arrays of 1.4e6 [sd]
_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
_RHO_MAX = 0.995  # |ρ| bound: the product grid still integrates it to 3e-9 (see _joint)
_SIGMA_BOUNDS = (0.01, 5.0)  # [ln units]
_WIDTH_BOUNDS = (0.01, 5.0)  # [ln units]
_LAPSE_MAX = 0.5
_MU_MARGIN = 3.0  # how far outside the grid's ln k range μ may go [ln units]
_HESSIAN_STEP = 1e-4  # central-difference step of the gradient, in the fitted coordinates
_K_CHUNK = 256  # stimuli per block of the psychometric table: (2·256, 5·1201) at most
_BAD_CHUNK = 4_000_000  # elements of the (subjects, G, G) log path per block (32 MB)
LapseModel = Literal["symmetric", "guess_and_lapse", "none"]
_LAPSE_PARAMETERS = {"symmetric": 1, "guess_and_lapse": 2, "none": 0}
INTERVAL_METHOD = "Wald on ln(ratio), t quantile with subjects - 1 degrees of freedom"
CONFIDENCE = 0.95

MODEL = (
    "per-subject log-tolerances bivariate normal across subjects (correlated conditions); "
    "P(report) = lapse/2 + (1 - lapse) * Phi((ln k - t) / width); marginal likelihood of "
    "every report"
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PopulationParams:
    """The population model's parameters (see the module docstring).

    Attributes:
      mu: per condition, the mean log-tolerance μ_c [ln(N/mm)]; one or two conditions.
      sigma: per condition, the log-tolerances' standard deviation σ_c across subjects
        [ln units], > 0.
      rho: correlation of a subject's two log-tolerances, in [−0.995, 0.995]; unused with
        one condition.
      width: the psychometric function's standard deviation w [ln stiffness], > 0.
      lapse: share λ of stimulus-independent responses, half of them reports, in [0, 1).
    """

    mu: tuple[float, ...]
    sigma: tuple[float, ...]
    rho: Annotated[float, Range(-_RHO_MAX, _RHO_MAX)] = 0.0
    width: Annotated[float, Positive()]
    lapse: Annotated[float, Range(0.0, 1.0)] = 0.0

    def __post_init__(self) -> None:
        if len(self.mu) not in (1, 2):
            raise ScenarioError(f"mu = {list(self.mu)!r}: must hold 1 or 2 values (conditions)")
        if len(self.sigma) != len(self.mu):
            raise ScenarioError(
                f"sigma = {list(self.sigma)!r}: must hold {len(self.mu)} values, one per mu"
            )
        for i, (m, s) in enumerate(zip(self.mu, self.sigma, strict=True)):
            require_finite(f"mu[{i}]", m)
            require_positive(f"sigma[{i}]", s)
        check_fields(self, "")
        if self.lapse == 1.0:
            raise ScenarioError("lapse = 1.0: must be in [0, 1)")

    @property
    def mean_n_per_mm(self) -> tuple[float, ...]:
        """Per condition, the mean tolerance exp(μ + σ²/2) [N/mm]."""
        return tuple(math.exp(m + s**2 / 2) for m, s in zip(self.mu, self.sigma, strict=True))

    @property
    def ratio(self) -> float:
        """mean_2 / mean_1, the ratio of the mean tolerances (NaN with one condition)."""
        means = self.mean_n_per_mm
        return means[1] / means[0] if len(means) == 2 else math.nan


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


@dataclasses.dataclass(frozen=True, kw_only=True)
class WidthPrior:
    """A weakly informative log-normal prior on the psychometric width w: ln w ~ N(ln
    median_ln, sd_log²), for designs whose reports cannot identify the slope.

    A method-of-limits series stops at its first report (ascending) or first silence
    (descending), so each subject's reports in a condition are a clean step: their
    likelihood grows without end as w → 0, and the slope is left to the prior. The
    default, median 0.25 with sd_log 0.5 (95 % of its mass in w = 0.094–0.67 ln units, a
    25 %–75 % rise of 1.3–9 dB of stiffness), spans the widths reported for stiffness and
    force judgements; its log density (constant dropped) is added to the log-likelihood
    for each fitted width.

    Attributes:
      median_ln: the prior's median of w [ln stiffness], > 0.
      sd_log: the standard deviation of ln w [ln units], > 0.
    """

    median_ln: Annotated[float, Positive()] = 0.25
    sd_log: Annotated[float, Positive()] = 0.5

    def __post_init__(self) -> None:
        check_fields(self, "width_prior.")

    def describe(self) -> str:
        """One line for ``PopulationFit.slope_prior``."""
        return f"log-normal on width: median {self.median_ln:g} ln units, sd of ln {self.sd_log:g}"


DEFAULT_WIDTH_PRIOR = WidthPrior()
NO_PRIOR = "none"


@dataclasses.dataclass(frozen=True)
class _Model:
    """Which parameters the fit has, and where they sit in theta:
    [μ (C), ln σ (C), atanh ρ (C = 2 only), ln w (1 or C), lapse parameters (0–2)]."""

    ncond: int
    width_per_condition: bool = False
    lapse: str = "symmetric"
    prior: WidthPrior | None = None

    @property
    def n_width(self) -> int:
        return self.ncond if self.width_per_condition else 1

    @property
    def width_start(self) -> int:
        return 2 * self.ncond + (1 if self.ncond == 2 else 0)

    @property
    def lapse_start(self) -> int:
        return self.width_start + self.n_width

    @property
    def n_lapse(self) -> int:
        return _LAPSE_PARAMETERS[self.lapse]

    @property
    def size(self) -> int:
        return self.lapse_start + self.n_lapse

    def width_index(self, condition: int) -> int:
        return self.width_start + (condition if self.width_per_condition else 0)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PopulationFit:
    """The population model fitted by maximum marginal likelihood (``fit_population``).

    Per-condition tuples follow ``conditions``. Standard errors come from the observed
    information (module docstring), the means' and the ratio's through the delta method;
    ``mean_low/high_n_per_mm`` and ``ratio_low/high`` are 95 % intervals by
    ``interval_method`` (on the log scale). Every number is NaN when ``converged`` is
    False; an SE is NaN for a parameter on its boundary (λ = 0, σ at 0.01, |ρ| at
    0.995). ``n_reports`` counts the reports used (codes 0 and 1), ``n_subjects`` the
    subjects with at least one.

    ``lapse`` depends on ``lapse_model``: "symmetric", the share λ of stimulus-independent
    responses, half of them reports (the table API's model); "guess_and_lapse", the miss
    rate λ at high stimulus (P → 1 − λ), with ``guess`` the report rate γ at low stimulus
    (P → γ); "none", 0. ``guess`` is always P far below the tolerance (λ/2 when
    symmetric). ``width`` is the shared width, NaN when each condition has its own
    (``width_model`` "per_condition"; ``width_per_condition`` holds them, in either
    case). ``slope_prior`` names the width prior the fit maximised with ("none": plain
    maximum likelihood).
    """

    conditions: tuple[str, ...]
    mu: tuple[float, ...]  # [ln(N/mm)]
    sigma: tuple[float, ...]  # [ln units]
    se_mu: tuple[float, ...]
    se_sigma: tuple[float, ...]
    mean_n_per_mm: tuple[float, ...]
    se_mean_n_per_mm: tuple[float, ...]
    mean_low_n_per_mm: tuple[float, ...]
    mean_high_n_per_mm: tuple[float, ...]
    median_n_per_mm: tuple[float, ...]
    rho: float  # NaN with one condition
    se_rho: float
    width: float  # [ln stiffness]
    se_width: float
    lapse: float
    se_lapse: float
    ratio: float  # mean_2 / mean_1, NaN with one condition
    se_ratio: float
    ratio_low: float
    ratio_high: float
    ratio_median: float  # exp(μ_2 − μ_1)
    log_likelihood: float
    converged: bool
    n_reports: int
    n_subjects: int
    interval_method: str = INTERVAL_METHOD
    width_per_condition: tuple[float, ...] = ()  # [ln stiffness], per condition
    se_width_per_condition: tuple[float, ...] = ()
    guess: float = math.nan  # P(report) far below the tolerance
    se_guess: float = math.nan
    lapse_model: str = "symmetric"
    slope_prior: str = NO_PRIOR
    width_model: str = "shared"  # or "per_condition"

    def to_dict(self) -> dict:
        """Plain JSON-able data for ``results.json``'s ``population`` entry (None for NaN)."""
        conditions = {
            c: {
                "mean_n_per_mm": finite_or_none(self.mean_n_per_mm[i]),
                "se_mean_n_per_mm": finite_or_none(self.se_mean_n_per_mm[i]),
                "mean_95": [
                    finite_or_none(self.mean_low_n_per_mm[i]),
                    finite_or_none(self.mean_high_n_per_mm[i]),
                ],
                "median_n_per_mm": finite_or_none(self.median_n_per_mm[i]),
                "mu_ln": finite_or_none(self.mu[i]),
                "se_mu_ln": finite_or_none(self.se_mu[i]),
                "sigma_ln": finite_or_none(self.sigma[i]),
                "se_sigma_ln": finite_or_none(self.se_sigma[i]),
            }
            for i, c in enumerate(self.conditions)
        }
        per_condition = {
            c: {"width_ln_stiffness": finite_or_none(w), "se": finite_or_none(se)}
            for c, w, se in zip(
                self.conditions, self.width_per_condition, self.se_width_per_condition, strict=True
            )
        }
        return {
            "model": _model_text(self.lapse_model, self.width_model == "per_condition"),
            "conditions": conditions,
            "ratio": finite_or_none(self.ratio),
            "se_ratio": finite_or_none(self.se_ratio),
            "ratio_95": [finite_or_none(self.ratio_low), finite_or_none(self.ratio_high)],
            "ratio_median": finite_or_none(self.ratio_median),
            "rho": finite_or_none(self.rho),
            "se_rho": finite_or_none(self.se_rho),
            "slope": {
                "width_ln_stiffness": finite_or_none(self.width),
                "se": finite_or_none(self.se_width),
                "rise_25_75_percent_db_of_stiffness": finite_or_none(_rise_db(self.width)),
                "per_condition": per_condition,
                "prior": self.slope_prior,
                "model": self.width_model,
            },
            "lapse": {
                "value": finite_or_none(self.lapse),
                "se": finite_or_none(self.se_lapse),
                "model": self.lapse_model,
                "guess": finite_or_none(self.guess),
                "se_guess": finite_or_none(self.se_guess),
            },
            "log_likelihood": finite_or_none(self.log_likelihood),
            "n_reports": self.n_reports,
            "n_subjects": self.n_subjects,
            "converged": self.converged,
            "interval_method": self.interval_method,
        }


def _model_text(lapse_model: str, width_per_condition: bool) -> str:
    """``MODEL`` for the table API's model, else the same sentence with its variants."""
    if lapse_model == "symmetric" and not width_per_condition:
        return MODEL
    formula = {
        "symmetric": "lapse/2 + (1 - lapse) * Phi(...)",
        "guess_and_lapse": "guess + (1 - guess - lapse) * Phi(...)",
        "none": "Phi(...)",
    }[lapse_model]
    width = "width per condition" if width_per_condition else "one width"
    return (
        "per-subject log-tolerances bivariate normal across subjects (correlated conditions); "
        f"P(report) = {formula}, Phi((ln k - t) / width), {width}; marginal likelihood of "
        "every report"
    )


def _rise_db(width: float) -> float:
    """The rise from 25 % to 75 % of Φ((ln k − t)/w), 2·0.674·w in ln k, in dB of stiffness
    (20·log10, the convention of panel.py's psychometric_width_db)."""
    return 2 * scipy.stats.norm.ppf(0.75) * width * 20 / math.log(10)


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

    The quadrature ``fit_population`` maximises (module docstring), exposed for model
    comparison and for checking it against a brute-force integral.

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


@dataclasses.dataclass(frozen=True, kw_only=True)
class _Panel:
    """The reports as the likelihood uses them: per condition its distinct stimuli and
    each subject's counts of reports and silences at them."""

    conditions: tuple[str, ...]
    xs: tuple[np.ndarray, ...]  # per condition (K_c,) distinct ln stiffnesses
    counts: tuple[np.ndarray, ...]  # per condition (S, 2K_c): [reports | silences]
    n_reports: int
    n_subjects: int
    model: _Model
    grid_start: bool = False  # a table: start from each subject's share of reports

    @classmethod
    def of(cls, reports, grid_n_per_mm, conditions) -> _Panel:
        k = _check_grid(grid_n_per_mm)
        names = _check_conditions(conditions)
        r = np.asarray(reports)
        if r.ndim != 3 or r.shape[1:] != (len(names), k.size) or r.shape[0] < 1:
            raise ValueError(
                f"reports of shape {r.shape}: must be (subjects >= 1, {len(names)}, {k.size})"
                " (subjects, conditions, stiffnesses)"
            )
        _check_codes(r)
        x = np.log(k)
        return cls(
            conditions=names,
            xs=(x,) * len(names),
            counts=tuple(
                np.concatenate([r[:, i] == 1, r[:, i] == 0], axis=1).astype(float)
                for i in range(len(names))
            ),
            n_reports=int((r >= 0).sum()),
            n_subjects=int(np.any(r >= 0, axis=(1, 2)).sum()),  # those with reports
            model=_Model(len(names)),
            grid_start=True,
        )

    @classmethod
    def of_records(cls, subject, condition, stiffness, report, names, model) -> _Panel:
        cond, k, r = _check_records(subject, condition, stiffness, report, names)
        used = r >= 0
        _, who = np.unique(np.asarray(subject)[used], return_inverse=True)  # labels: 0..S-1
        s = int(who.max()) + 1 if who.size else 0
        xs, counts = [], []
        for i in range(len(names)):
            mine = cond[used] == i
            x, at = np.unique(np.log(k[used][mine]), return_inverse=True)
            table = np.zeros((s, 2 * x.size))
            np.add.at(table, (who[mine], at + x.size * (r[used][mine] == 0)), 1.0)
            xs.append(x)
            counts.append(table)
        return cls(
            conditions=names,
            xs=tuple(xs),
            counts=tuple(counts),
            n_reports=int(used.sum()),
            n_subjects=s,
            model=model,
        )

    @property
    def ncond(self) -> int:
        return len(self.conditions)

    def _sums(self) -> tuple[float, float, int]:
        yes = sum(float(c[:, : x.size].sum()) for x, c in zip(self.xs, self.counts, strict=True))
        no = sum(float(c[:, x.size :].sum()) for x, c in zip(self.xs, self.counts, strict=True))
        seen = int((np.sum([c.sum(axis=1) for c in self.counts], axis=0) > 0).sum())
        return yes, no, seen

    def identifiable(self) -> bool:
        """Reports both ways, from at least two subjects: else no finite optimum exists."""
        yes, no, seen = self._sums()
        return bool(yes > 0 and no > 0 and seen >= 2)

    def separable(self) -> bool:
        """Every subject's reports in every condition a clean step (each silence below
        each report): the likelihood then grows as w → 0, the slope is not identified."""
        for x, c in zip(self.xs, self.counts, strict=True):
            k = x.size
            top_no = np.where(c[:, k:] > 0, x, -np.inf).max(axis=1, initial=-np.inf)
            low_yes = np.where(c[:, :k] > 0, x, np.inf).min(axis=1, initial=np.inf)
            if np.any(top_no >= low_yes):
                return False
        return True

    def bounds(self) -> list[tuple[float, float]]:
        m = self.model
        low = min(float(x[0]) for x in self.xs if x.size)
        high = max(float(x[-1]) for x in self.xs if x.size)
        mu = (low - _MU_MARGIN, high + _MU_MARGIN)
        sigma = (math.log(_SIGMA_BOUNDS[0]), math.log(_SIGMA_BOUNDS[1]))
        rho = [(-math.atanh(_RHO_MAX), math.atanh(_RHO_MAX))] if m.ncond == 2 else []
        width = [(math.log(_WIDTH_BOUNDS[0]), math.log(_WIDTH_BOUNDS[1]))] * m.n_width
        return [mu] * m.ncond + [sigma] * m.ncond + rho + width + [(0.0, _LAPSE_MAX)] * m.n_lapse

    def on_boundary(self, theta, bounds) -> np.ndarray | None:
        """The parameters to hold fixed for the covariance, or None for a failed fit."""
        m = self.model
        c = m.ncond
        lo, hi = np.array(bounds).T
        at_lo = theta <= lo + 1e-6
        at_hi = theta >= hi - 1e-6
        valid = np.zeros(theta.size, bool)  # where the model stays valid at the bound
        valid[c : 2 * c] = at_lo[c : 2 * c] & ~at_hi[c : 2 * c]  # σ at its floor
        if c == 2:
            valid[2 * c] = at_lo[2 * c] | at_hi[2 * c]
        valid[m.lapse_start :] = at_lo[m.lapse_start :]  # λ = 0, γ = 0
        if np.any((at_lo | at_hi) & ~valid):
            return None
        return valid

    def theta_of(self, params: PopulationParams) -> np.ndarray:
        m = self.model
        if len(params.mu) != m.ncond:
            raise ValueError(f"params have {len(params.mu)} conditions, reports {m.ncond}")
        rho = [math.atanh(params.rho)] if m.ncond == 2 else []
        lapse = {
            "symmetric": [params.lapse],
            "guess_and_lapse": [params.lapse / 2] * 2,
            "none": [],
        }[m.lapse]
        widths = [math.log(params.width)] * m.n_width
        return np.array([*params.mu, *np.log(params.sigma), *rho, *widths, *lapse])


def _check_conditions(conditions) -> tuple[str, ...]:
    names = tuple(conditions)
    if len(names) not in (1, 2) or len(set(names)) != len(names):
        raise ValueError(f"conditions = {list(names)!r}: must be 1 or 2 distinct names")
    return names


def _check_codes(r: np.ndarray) -> None:
    if not np.isin(r, (-1, 0, 1)).all():
        bad = r[~np.isin(r, (-1, 0, 1))].flat[0]
        raise ValueError(f"reports hold {bad!r}: codes must be 1, 0 or -1 (no report)")


def _check_records(subject, condition, stiffness, report, names):
    """The records' condition indices (N,), stiffnesses (N,) [N/mm] and codes (N,)."""
    columns = {
        "subject": np.asarray(subject),
        "condition": np.asarray(condition),
        "stiffness_n_per_mm": np.asarray(stiffness),
        "report": np.asarray(report),
    }
    n = columns["report"].shape
    for name, a in columns.items():
        if a.ndim != 1 or a.shape != n:
            raise ValueError(f"{name} of shape {a.shape}: must be 1-D of the report's {n}")
    c = columns["condition"]
    if c.dtype.kind in "iu":
        if c.size and (c.min() < 0 or c.max() >= len(names)):
            raise ValueError(
                f"condition indices {int(c.min())}..{int(c.max())}: must be in 0..{len(names) - 1}"
            )
        cond = c.astype(int)
    else:
        unknown = sorted(set(c.tolist()) - set(names))
        if unknown:
            raise ValueError(f"condition {unknown[0]!r}: not one of {', '.join(names)}")
        cond = np.array([names.index(v) for v in c.tolist()], dtype=int)
    r = columns["report"]
    _check_codes(r)
    k = columns["stiffness_n_per_mm"].astype(float)
    if not np.all(np.isfinite(k) & (k > 0)):
        bad = float(k[~(np.isfinite(k) & (k > 0))][0])
        raise ValueError(f"stiffness_n_per_mm holds {bad!r}: must be finite and > 0 [N/mm]")
    return cond, k, r.astype(int)


def _check_grid(grid_n_per_mm) -> np.ndarray:
    k = np.asarray(grid_n_per_mm, dtype=float)
    if k.ndim != 1 or k.size < 2:
        raise ValueError(f"grid_n_per_mm of shape {k.shape}: must be 1-D with >= 2 stiffnesses")
    if not np.all(np.isfinite(k) & (k > 0)):
        raise ValueError(f"grid_n_per_mm = {k.tolist()!r}: must be finite and > 0 [N/mm]")
    if np.any(np.diff(k) <= 0):
        raise ValueError(f"grid_n_per_mm = {k.tolist()!r}: must be strictly increasing")
    return k


@dataclasses.dataclass(frozen=True)
class _Values:
    """theta in the model's own units."""

    mu: np.ndarray  # (C,) [ln(N/mm)]
    sigma: np.ndarray  # (C,) [ln units]
    rho: float
    widths: tuple[float, ...]  # (C,) [ln stiffness]
    floor: float  # P(report) far below the tolerance: λ/2 or γ
    ceiling_miss: float  # P(silence) far above it: λ/2 or λ
    gain: float  # 1 − floor − ceiling_miss
    lapse: np.ndarray  # the fitted lapse parameters, (0 to 2,)


def _unpack(theta: np.ndarray, model: _Model) -> _Values:
    c = model.ncond
    lapse = theta[model.lapse_start :]
    if model.lapse == "symmetric":
        floor = miss = float(lapse[0]) / 2
        gain = 1 - float(lapse[0])
    elif model.lapse == "guess_and_lapse":
        floor, miss = float(lapse[0]), float(lapse[1])
        gain = 1 - floor - miss
    else:
        floor = miss = 0.0
        gain = 1.0
    return _Values(
        mu=theta[:c],
        sigma=np.exp(theta[c : 2 * c]),
        rho=math.tanh(theta[2 * c]) if c == 2 else 0.0,
        widths=tuple(math.exp(theta[model.width_index(i)]) for i in range(c)),
        floor=floor,
        ceiling_miss=miss,
        gain=gain,
        lapse=lapse,
    )


@functools.lru_cache(maxsize=8)
def _nodes(step: float) -> _Nodes:
    """The quadrature nodes on [−6, 6] sd for ``step`` [sd], computed once per step."""
    n = math.ceil(_Z_HALF_RANGE / step)
    z = np.linspace(-_Z_HALF_RANGE, _Z_HALF_RANGE, 2 * n + 1)
    weights = np.full(z.size, z[1] - z[0])
    weights[[0, -1]] /= 2  # trapezoid
    log_w = np.log(weights)
    nodes = _Nodes(
        z=z,
        log_prior=log_w - 0.5 * z * z - _LOG_SQRT_2PI,
        log_weights2=log_w[:, None] + log_w[None, :] - math.log(2 * math.pi),
        square=z[:, None] ** 2 + z[None, :] ** 2,
        product=z[:, None] * z[None, :],
    )
    for field in dataclasses.fields(nodes):
        getattr(nodes, field.name).flags.writeable = False  # shared through the cache
    return nodes


@dataclasses.dataclass(frozen=True)
class _Nodes:
    z: np.ndarray  # (G,) [sd]
    log_prior: np.ndarray  # (G,) ln(weight·φ(z))
    log_weights2: np.ndarray  # (G, G) ln(weight_i·weight_j / 2π)
    square: np.ndarray  # (G, G) z_1² + z_2²
    product: np.ndarray  # (G, G) z_1·z_2


def _z_step(panel: _Panel, theta: np.ndarray) -> float:
    """The quadrature step [sd] for the parameters ``theta``: ``_Z_STEP`` unless w/σ is so
    small that a subject's likelihood, about 0.6·w/σ wide in z (measured), would get fewer
    than 1.3 nodes across that width (the smallest w_c/σ_c over the conditions)."""
    v = _unpack(theta, panel.model)
    ratio = min(w / float(s) for w, s in zip(v.widths, v.sigma, strict=True))
    return max(_Z_STEP_MIN, min(_Z_STEP, _STEP_PER_WIDTH * ratio))


def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The matrix product a·b in numpy's own loop, not BLAS: these products are small
    (10^5 to 10^6 multiplications), and a multithreaded BLAS's spinning workers slowed
    whole fits threefold or more on a shared two-core machine, where studies run many
    fits side by side."""
    return np.einsum("ij,jk->ik", a, b)


def _exp(a: np.ndarray) -> np.ndarray:
    """exp, with results below e^-600 flushed to 0: subnormal numbers make the products
    that follow a hundred times slower, and terms that small change no sum."""
    return np.exp(np.where(a < -600.0, -np.inf, a))


def _psychometric(x, t, width, v: _Values, lapse_model: str) -> np.ndarray:
    """ln p, ln(1 − p) and their derivatives at the nodes t, stacked for one product
    with a subject's [reports | silences] counts: (2K, B·G).

    Columns per node, in blocks of G: the log-likelihood of a report, then its
    derivatives in t, in ln w and in each lapse parameter (dp/p for a yes, −dp/(1 − p)
    for a no), B = 3 + the lapse parameters.
    """
    u = (x[None, :] - t[:, None]) / width  # (G, K)
    gain = v.gain
    cdf, sf = scipy.special.ndtr(u), scipy.special.ndtr(-u)
    p, q = v.floor + gain * cdf, v.ceiling_miss + gain * sf
    if min(p.min(), q.min()) > 1e-280:  # the usual case: plain floating point is exact enough
        log_p, log_q = np.log(p), np.log(q)
        inv_p, inv_q = 1 / p, 1 / q
        phi = np.exp(-0.5 * u * u) / math.sqrt(2 * math.pi)
        over_p, over_q = phi * inv_p, phi * inv_q
    else:  # far tails (no lapses, a narrow w): in logs, capped so that nothing is infinite
        log_p, log_q = scipy.special.log_ndtr(u), scipy.special.log_ndtr(-u)
        log_p = _plus_floor(log_p, v.floor, gain)
        log_q = _plus_floor(log_q, v.ceiling_miss, gain)
        log_phi = -0.5 * u * u - _LOG_SQRT_2PI
        # A report the parameters make all but impossible gets a huge derivative, never
        # an infinity (0·inf would be NaN in the product with the counts).
        inv_p, inv_q = (_exp(np.minimum(-a, 700.0)) for a in (log_p, log_q))
        over_p, over_q = (_exp(np.minimum(log_phi - a, 700.0)) for a in (log_p, log_q))
    if lapse_model == "symmetric":  # dp/dλ = 1/2 − Φ
        lapse_term = 0.5 - cdf
        lapse_yes, lapse_no = [lapse_term * inv_p], [-lapse_term * inv_q]
    elif lapse_model == "guess_and_lapse":  # dp/dγ = 1 − Φ, dp/dλ = −Φ
        lapse_yes, lapse_no = [sf * inv_p, -cdf * inv_p], [-sf * inv_q, cdf * inv_q]
    else:
        lapse_yes, lapse_no = [], []
    yes = np.concatenate([log_p, -gain / width * over_p, -gain * u * over_p, *lapse_yes])
    no = np.concatenate([log_q, gain / width * over_q, gain * u * over_q, *lapse_no])
    return np.concatenate([yes, no], axis=1).T  # (B·G, 2K) transposed


def _plus_floor(log_cdf: np.ndarray, floor: float, gain: float) -> np.ndarray:
    """ln(floor + gain·e^log_cdf), computed in logs."""
    if floor > 0:
        return np.logaddexp(math.log(floor), math.log(gain) + log_cdf)
    return log_cdf + math.log(gain) if gain != 1 else log_cdf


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
    # method); its own error is NaN (see _summarise).
    covariance = np.zeros((n, n))
    covariance[np.ix_(free, free)] = np.linalg.inv(sub)
    return covariance


def _sqrt_or_nan(x: float) -> float:
    """√x, NaN for a negative x (an information matrix that is not positive definite)."""
    return math.sqrt(x) if x >= 0 else math.nan


def _exp_or_inf(x):
    """e^x, infinite where it overflows (an interval of a tiny panel can be that wide);
    a float for a float, an array for an array."""
    x = np.asarray(x, dtype=float)
    out = np.where(np.isnan(x) | (x < 700.0), np.exp(np.minimum(x, 700.0)), np.inf)
    return float(out) if out.ndim == 0 else out


def _summarise(panel, theta, covariance, fixed, loglik) -> PopulationFit:
    m = panel.model
    c = m.ncond
    v = _unpack(theta, m)
    mu, sigma, rho = v.mu, v.sigma, v.rho
    se = np.where(fixed, np.nan, np.sqrt(np.diag(covariance)))
    q = scipy.stats.t.ppf(0.5 + CONFIDENCE / 2, panel.n_subjects - 1)
    log_mean = mu + sigma**2 / 2
    means, se_means, lows, highs = [], [], [], []
    grads = []
    for i in range(c):
        gradient = np.zeros(theta.size)  # d ln mean / d theta
        gradient[i], gradient[c + i] = 1.0, sigma[i] ** 2
        grads.append(gradient)
        se_log = _sqrt_or_nan(gradient @ covariance @ gradient)
        means.append(_exp_or_inf(log_mean[i]))
        se_means.append(means[-1] * se_log)
        lows.append(_exp_or_inf(log_mean[i] - q * se_log))
        highs.append(_exp_or_inf(log_mean[i] + q * se_log))
    ratio = se_ratio = low = high = ratio_median = math.nan
    if c == 2:
        gradient = grads[1] - grads[0]
        se_log = _sqrt_or_nan(gradient @ covariance @ gradient)
        log_ratio = log_mean[1] - log_mean[0]
        ratio = _exp_or_inf(log_ratio)
        se_ratio = ratio * se_log
        low, high = _exp_or_inf(log_ratio - q * se_log), _exp_or_inf(log_ratio + q * se_log)
        ratio_median = _exp_or_inf(mu[1] - mu[0])
    se_widths = tuple(float(w * se[m.width_index(i)]) for i, w in enumerate(v.widths))
    return PopulationFit(
        conditions=panel.conditions,
        mu=tuple(float(x) for x in mu),
        sigma=tuple(float(s) for s in sigma),
        se_mu=tuple(float(s) for s in se[:c]),
        se_sigma=tuple(float(s * e) for s, e in zip(sigma, se[c : 2 * c], strict=True)),
        mean_n_per_mm=tuple(means),
        se_mean_n_per_mm=tuple(se_means),
        mean_low_n_per_mm=tuple(lows),
        mean_high_n_per_mm=tuple(highs),
        median_n_per_mm=tuple(float(_exp_or_inf(x)) for x in mu),
        rho=rho if c == 2 else math.nan,
        se_rho=float((1 - rho**2) * se[2 * c]) if c == 2 else math.nan,
        width=math.nan if m.width_per_condition else v.widths[0],
        se_width=math.nan if m.width_per_condition else se_widths[0],
        ratio=ratio,
        se_ratio=se_ratio,
        ratio_low=low,
        ratio_high=high,
        ratio_median=ratio_median,
        log_likelihood=loglik,
        converged=True,
        n_reports=panel.n_reports,
        n_subjects=panel.n_subjects,
        width_per_condition=v.widths,
        se_width_per_condition=se_widths,
        **_lapses(m, v, se[m.lapse_start :]),
        lapse_model=m.lapse,
        slope_prior=NO_PRIOR if m.prior is None else m.prior.describe(),
        width_model="per_condition" if m.width_per_condition else "shared",
    )


def _lapses(model: _Model, v: _Values, se: np.ndarray) -> dict[str, Any]:
    """``lapse``, ``guess`` and their errors as ``PopulationFit`` reports them."""
    if model.lapse == "symmetric":
        lapse = float(v.lapse[0])
        return {"lapse": lapse, "se_lapse": float(se[0]), "guess": lapse / 2,
                "se_guess": float(se[0]) / 2}  # fmt: skip
    if model.lapse == "guess_and_lapse":
        return {"lapse": v.ceiling_miss, "se_lapse": float(se[1]), "guess": v.floor,
                "se_guess": float(se[0])}  # fmt: skip
    return {"lapse": 0.0, "se_lapse": math.nan, "guess": 0.0, "se_guess": math.nan}


def _failed(panel: _Panel) -> PopulationFit:
    """A fit without a finite optimum: every estimate NaN, per condition where it is one."""
    nan = (math.nan,) * panel.ncond
    m = panel.model
    given: dict[str, Any] = {
        "conditions": panel.conditions,
        "converged": False,
        "n_reports": panel.n_reports,
        "n_subjects": panel.n_subjects,
        "lapse_model": m.lapse,
        "slope_prior": NO_PRIOR if m.prior is None else m.prior.describe(),
        "width_model": "per_condition" if m.width_per_condition else "shared",
    }
    estimates: dict[str, Any] = {
        f.name: nan if f.type.startswith("tuple") else math.nan
        for f in dataclasses.fields(PopulationFit)
        if f.name not in given and f.name != "interval_method"
    }
    return PopulationFit(**given, **estimates)
