"""The fitted population model (``PopulationFit``) and how a fit's parameters become it:
the per-condition means, the ratio, their standard errors and intervals.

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
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.stats

from mhi_mujoco.core.validation import finite_or_none
from mhi_mujoco.perception.population_params import NO_PRIOR, _Model, _unpack, _Values

if TYPE_CHECKING:
    from mhi_mujoco.perception.population_reports import _Panel

INTERVAL_METHOD = "Wald on ln(ratio), t quantile with subjects - 1 degrees of freedom"
CONFIDENCE = 0.95

MODEL = (
    "per-subject log-tolerances bivariate normal across subjects (correlated conditions); "
    "P(report) = lapse/2 + (1 - lapse) * Phi((ln k - t) / width); marginal likelihood of "
    "every report"
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PopulationFit:
    """The population model fitted by maximum marginal likelihood (``fit_population``).

    Per-condition tuples follow ``conditions``. Standard errors come from the observed
    information (``population``'s module docstring), the means' and the ratio's through
    the delta method; ``mean_low/high_n_per_mm`` and ``ratio_low/high`` are 95 % intervals
    by ``interval_method`` (on the log scale). Every number is NaN when ``converged`` is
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
