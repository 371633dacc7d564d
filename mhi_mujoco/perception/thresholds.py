"""Stiffness thresholds from annoyance reports, and the statistics of the comparison.

The rule (the paper's "stiffness threshold which did not cause annoying effects") is a
choice (``THRESHOLD_RULES``, ``protocol.threshold_rule``), since the paper's sentence
reads two ways once a subject's reports are not monotonic:

- ``first_report`` (the default, the paper's procedure as a method of limits reads it):
  walk the stiffness grid upwards; the threshold is the largest stiffness below the first
  one reported annoying;
- ``largest_unreported`` (the sentence read literally): the largest stiffness of the grid
  that was not reported annoying, wherever the reports above or below it fell.

The two agree on monotonic reports. Edge cases are reported, not hidden:

- ``annoyed_at_lowest``: the rule's threshold lies below the grid (``first_report``: already
  the smallest stiffness was annoying; ``largest_unreported``: every one was): it lies
  below the grid and is entered as one grid step below its lowest value (0 for a grid of
  one value), flagged;
- ``never_annoyed``: nothing was annoying: the threshold is censored at the top of the
  grid (the largest stiffness), flagged;
- ``non_monotonic``: some stiffness above the first annoying one was not annoying; the
  rule decides which counts;
- ``failed_trial`` (set by the experiment): one of the subject's trials in the condition
  diverged, so there is no threshold (NaN, left out of the mean and the paired test).

The rule's numbers at the edges are imputed (below the grid) or censored (above it), so
their mean is biased. What the reports do say is an interval per subject
(``threshold_interval``): the tolerance lies between the last stiffness tolerated and the
first one reported. ``fit_tolerances`` fits a normal (or log-normal) to those intervals by
maximum likelihood, the standard treatment of interval-censored data (Turnbull, J. R.
Stat. Soc. B 38, 1976; Lindsey, Statistics in Medicine 17, 1998); the paired difference
gets the same treatment through ``difference_interval``. ``wilcoxon_signed_rank`` is
scipy's test.

That interval holds the tolerance only for a hard-threshold observer. With random reports
(a psychometric panel) the first report comes early, and a subject's true 50 % point
mostly lies above [k_first−1, k_first) (``results.json``:
``noise_free.true_midpoints.*.against_first_report_interval``), so this fit inherits the
rule's bias. ``population`` fits a model to every report instead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal, NamedTuple

import numpy as np
from scipy import differentiate, stats

ANNOYED_AT_LOWEST = "annoyed_at_lowest"
NEVER_ANNOYED = "never_annoyed"
NON_MONOTONIC = "non_monotonic"
FAILED_TRIAL = "failed_trial"  # a trial of the subject failed: no threshold (NaN)

Distribution = Literal["normal", "lognormal"]
_DISTRIBUTIONS = ("normal", "lognormal")

# The interval-censored fit reported as ``mle`` (and aimed at by the calibration); the
# other one is reported beside it as ``mle_normal``. The log-normal is primary: a
# tolerance is a positive stiffness (the normal fitted to the raw condition puts about a
# tenth of the panel below 0 N/mm), and the panel's spread is multiplicative (a
# vibrotactile sensitivity spread in dB, see panel.py), which a log-normal threshold is.
# The normal stays beside it because the paper's mean ± s.e.m. and the paired difference
# are on that footing.
PRIMARY_DISTRIBUTION: Distribution = "lognormal"
OTHER_DISTRIBUTION: Distribution = "normal"


class Threshold(NamedTuple):
    value: float  # [N/mm]
    cases: tuple[str, ...]  # the edge cases that applied (see the module docstring)


ThresholdRule = Literal["first_report", "largest_unreported"]
THRESHOLD_RULES: tuple[ThresholdRule, ...] = ("first_report", "largest_unreported")
DEFAULT_THRESHOLD_RULE: ThresholdRule = "first_report"


def threshold_index(annoyed: np.ndarray, rule: str = DEFAULT_THRESHOLD_RULE) -> np.ndarray:
    """The grid index of the threshold along the last axis of ``annoyed`` (any leading
    shape): −1 where it lies below the grid, the last index where nothing was annoying.

    ``first_report``: one below the first annoying index; ``largest_unreported``: the
    last index not annoying (module docstring).
    """
    a = np.asarray(annoyed, dtype=bool)
    n = a.shape[-1]
    if rule == "first_report":
        return np.where(a.any(axis=-1), np.argmax(a, axis=-1) - 1, n - 1)
    if rule == "largest_unreported":
        return n - 1 - np.argmax(~a[..., ::-1], axis=-1) - a.all(axis=-1) * n
    raise ValueError(f"threshold rule {rule!r}: must be one of {', '.join(THRESHOLD_RULES)}")


def below_grid(stiffness: np.ndarray) -> float:
    """The value entered for a threshold below the grid: one step below its lowest
    stiffness (0 for a grid of one value, never negative)."""
    k = np.asarray(stiffness, dtype=float)
    return max(float(k[0] - (k[1] - k[0])) if k.size > 1 else 0.0, 0.0)


def stiffness_threshold(
    stiffness: Sequence[float] | np.ndarray,
    annoyed: Sequence[bool] | np.ndarray,
    rule: str = DEFAULT_THRESHOLD_RULE,
) -> Threshold:
    """The threshold of one subject in one condition.

    Args:
      stiffness: the grid, strictly increasing [N/mm].
      annoyed: the report at each stiffness of the grid.
      rule: which reading of the paper's rule (``THRESHOLD_RULES``).
    """
    k = np.asarray(stiffness, dtype=float)
    a = np.asarray(annoyed, dtype=bool)
    if k.shape != a.shape or k.size == 0:
        raise ValueError("stiffness and annoyed must be non-empty and of equal length")
    if np.any(np.diff(k) <= 0):
        raise ValueError("the stiffness grid must be strictly increasing")
    index = int(threshold_index(a, rule))
    if not a.any():
        return Threshold(float(k[-1]), (NEVER_ANNOYED,))
    first = int(np.argmax(a))
    cases = (NON_MONOTONIC,) if not a[first:].all() else ()
    if index < 0:
        return Threshold(below_grid(k), (ANNOYED_AT_LOWEST, *cases))
    return Threshold(float(k[index]), cases)


def mean_sem(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean, standard error of the mean and count of the finite values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, 0
    sem = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else math.nan
    return float(v.mean()), sem, int(v.size)


def spread(values: Sequence[float]) -> tuple[float, float]:
    """Median and sample standard deviation (ddof 1) of the finite values [their unit]."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    median = float(np.median(v)) if v.size else math.nan
    sd = float(v.std(ddof=1)) if v.size > 1 else math.nan
    return median, sd


def threshold_interval(
    threshold: Threshold, stiffness: Sequence[float] | np.ndarray
) -> tuple[float, float]:
    """The interval [lower, upper) that holds the subject's true tolerance [N/mm].

    The rule's threshold is the largest stiffness below the first one reported annoying,
    so the tolerance lies between that stiffness and the next one of the grid:
    ``[k[first - 1], k[first])``. At the edges: annoyed already at the lowest stiffness,
    ``[0, k[0])`` (a tolerance is not negative); never annoyed, ``[k[-1], inf)``; no
    threshold (a failed trial), ``(nan, nan)``.

    Args:
      threshold: what ``stiffness_threshold`` returned for the subject.
      stiffness: the grid it was computed on, strictly increasing [N/mm].
    """
    k = np.asarray(stiffness, dtype=float)
    if FAILED_TRIAL in threshold.cases or not math.isfinite(threshold.value):
        return math.nan, math.nan
    if ANNOYED_AT_LOWEST in threshold.cases:
        return 0.0, float(k[0])
    if NEVER_ANNOYED in threshold.cases:
        return float(k[-1]), math.inf
    (index,) = np.flatnonzero(np.isclose(k, threshold.value, rtol=0.0, atol=1e-9))
    # ``largest_unreported`` can put a threshold at the top with a report below it.
    return float(k[index]), float(k[index + 1]) if index + 1 < k.size else math.inf


def difference_interval(
    first: tuple[float, float], second: tuple[float, float]
) -> tuple[float, float]:
    """The interval of ``second - first`` when each lies in its own interval [lower, upper).

    For a subject's smoother − raw difference: ``(lo_s − hi_r, hi_s − lo_r)``; an infinite
    bound stays infinite, a NaN one (no threshold) makes both NaN.
    """
    (lo_1, hi_1), (lo_2, hi_2) = first, second
    if any(math.isnan(b) for b in (lo_1, hi_1, lo_2, hi_2)):
        return math.nan, math.nan
    return lo_2 - hi_1, hi_2 - lo_1


@dataclasses.dataclass(frozen=True, kw_only=True)
class IntervalFit:
    """A distribution fitted by maximum likelihood to interval-censored values.

    ``mean``, ``sd`` and ``median`` are those of the fitted distribution (for the
    log-normal: exp(μ + σ²/2), its mean·sqrt(exp(σ²) − 1) and exp(μ) of the fitted log-space
    μ, σ) in the unit of the data; ``se_mean`` is the standard error of ``mean`` from the
    observed information (see ``fit_interval_censored``). NaN where the likelihood has no
    maximum (see ``fit_interval_censored``).
    """

    distribution: Distribution
    mean: float
    sd: float
    median: float
    se_mean: float
    n: int  # intervals used (the finite ones)
    log_likelihood: float  # at the optimum, for comparing distributions on the same data
    se_method: str = "observed information: inverse numerical Hessian of the log-likelihood"


def fit_interval_censored(
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    distribution: Distribution = "normal",
    *,
    standard_error: bool = True,
) -> IntervalFit:
    """Maximum-likelihood fit of a normal or log-normal to values known to lie in intervals.

    Each value lies in ``[lower, upper)``; ``lower = -inf`` (or, for the log-normal, ``0``:
    its support's edge) is left-censoring, ``upper = inf`` right-censoring. Pairs with a NaN
    bound are left out, and so are pairs (−inf, inf), which say nothing (a subject never
    annoyed in either condition has such a difference). The fit is ``scipy.stats.norm.fit`` on
    ``scipy.stats.CensoredData.interval_censored`` (the log-normal: the same on the
    logarithms of the bounds, which has the same likelihood since the logarithm is monotone;
    its scale is e^μ, its location 0). The standard error of the mean comes from the
    observed information: the numerical Hessian (``scipy.differentiate.hessian``) of the
    negative log-likelihood at the optimum, in (μ, log σ), inverted; for the log-normal's
    mean through the delta method.

    The likelihood has no maximum (``has_maximum``) when the intervals' closures share a
    point (all right-censored, all in one grid cell or two neighbouring ones: σ → 0 or
    μ → ∞ keeps improving it), or when every interval is half-infinite (σ → ∞); then every
    number but ``n`` is NaN.

    Args:
      lower, upper: the bounds of each value's interval, of equal length [any unit].
      distribution: ``"normal"`` or ``"lognormal"`` (which needs ``lower >= 0``).
      standard_error: compute ``se_mean`` (NaN without it: the Hessian is most of the
        cost, and a calibration that only needs the mean skips it).
    """
    if distribution not in _DISTRIBUTIONS:
        raise ValueError(f"distribution = {distribution!r}: not one of {sorted(_DISTRIBUTIONS)}")
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.shape != hi.shape or np.any(lo >= hi):
        raise ValueError("lower and upper must be of equal length, with lower < upper")
    # A NaN bound: no value; (-inf, inf): a value about which nothing is known, whose
    # likelihood is 1 whatever the parameters. Neither counts.
    keep = ~(np.isnan(lo) | np.isnan(hi) | (np.isneginf(lo) & np.isposinf(hi)))
    lo, hi = lo[keep], hi[keep]
    if distribution == "lognormal":
        if np.any(lo < 0):
            raise ValueError("a log-normal needs lower bounds >= 0")
        with np.errstate(divide="ignore"):  # log(0) = -inf: left-censored
            lo, hi = np.log(lo), np.log(hi)
    n = int(lo.size)
    if not has_maximum(lo, hi):
        return IntervalFit(
            distribution=distribution,
            mean=math.nan,
            sd=math.nan,
            median=math.nan,
            se_mean=math.nan,
            n=n,
            log_likelihood=math.nan,
        )
    mu, sigma = stats.norm.fit(stats.CensoredData.interval_censored(lo, hi))
    optimum = np.array([mu, math.log(sigma)])
    covariance = (
        _covariance(lambda t: _negative_log_likelihood(t, lo, hi), optimum)
        if standard_error
        else np.full((2, 2), np.nan)
    )
    log_likelihood = -float(_negative_log_likelihood(optimum, lo, hi))
    if distribution == "normal":
        mean, sd, median = mu, sigma, mu
        gradient = np.array([1.0, 0.0])  # d mean / d (μ, log σ)
    else:
        mean = math.exp(mu + sigma**2 / 2)
        sd, median = mean * math.sqrt(math.expm1(sigma**2)), math.exp(mu)
        gradient = np.array([mean, mean * sigma**2])
    return IntervalFit(
        distribution=distribution,
        mean=float(mean),
        sd=float(sd),
        median=float(median),
        se_mean=float(np.sqrt(gradient @ covariance @ gradient)),
        n=n,
        log_likelihood=log_likelihood,
    )


def fit_tolerances(
    intervals: Sequence[tuple[float, float]],
    distribution: Distribution = "normal",
    *,
    standard_error: bool = True,
) -> IntervalFit:
    """The panel's tolerance distribution from its subjects' ``threshold_interval`` s [N/mm].

    A subject annoyed already at the lowest stiffness, ``[0, k[0])``, is left-censored:
    "below k[0]". For the normal its lower bound becomes −inf, so that the normal's mass
    below 0 counts towards that outcome and the probabilities of all outcomes sum to one
    (with 0 the mass below 0 would be lost and the fit pushed away from it); for the
    log-normal 0 is already the edge of the support.
    """
    lower, upper = (np.array([iv[i] for iv in intervals], dtype=float) for i in (0, 1))
    if distribution == "normal":
        lower = np.where(lower == 0.0, -np.inf, lower)
    return fit_interval_censored(lower, upper, distribution, standard_error=standard_error)


def _negative_log_likelihood(theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """−log L of a normal (μ = theta[0], σ = e^theta[1]) for values in [lo, hi).

    ``theta`` is (2, ...) for vectorised evaluation; the result has the shape ``...``.
    """
    mu, sigma = theta[0][..., None], np.exp(theta[1])[..., None]
    z_lo, z_hi = (lo - mu) / sigma, (hi - mu) / sigma
    # In the upper tail the difference of survival functions keeps its digits.
    p = np.where(
        z_lo > 0,
        stats.norm.sf(z_lo) - stats.norm.sf(z_hi),
        stats.norm.cdf(z_hi) - stats.norm.cdf(z_lo),
    )
    return -np.log(p).sum(axis=-1)


def has_maximum(lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether a normal's likelihood of values in [lower, upper) has a maximum at σ > 0.

    It has none when the intervals' closures share a point c (μ = c, σ → 0 does best:
    every interval holding c in its interior gets probability 1, one ending at c 1/2), or
    when none has finite width (left- and right-censored ones only: σ → ∞ gives each 1/2,
    more than any finite σ with μ in the gap between them).
    """
    if lower.size == 0 or lower.max() <= upper.min():
        return False
    return bool(np.any(np.isfinite(lower) & np.isfinite(upper)))


def _covariance(nll, optimum: np.ndarray) -> np.ndarray:
    """The inverse of the observed information at ``optimum`` = (μ, log σ), (2, 2).

    The Hessian of the negative log-likelihood ``nll`` by scipy's adaptive finite
    differences, taken in (μ/σ, log σ) so that one starting step (0.05: a twentieth of σ in
    μ, 5% in σ) suits data in any unit; NaN where it is not positive definite.
    """
    scale = np.array([math.exp(optimum[1]), 1.0])

    def scaled(t: np.ndarray) -> np.ndarray:  # t is (2, ...), like nll's argument
        shape = (2,) + (1,) * (t.ndim - 1)
        return nll(optimum.reshape(shape) + scale.reshape(shape) * t)

    hessian = np.asarray(differentiate.hessian(scaled, np.zeros(2), initial_step=0.05).ddf)
    if not np.all(np.isfinite(hessian)) or np.any(np.linalg.eigvalsh(hessian) <= 0):
        return np.full((2, 2), np.nan)
    return np.linalg.inv(hessian) * np.outer(scale, scale)


class SignedRank(NamedTuple):
    statistic: float  # W+, the sum of the ranks of the positive differences
    p_value: float  # two-sided (see wilcoxon_signed_rank for how)
    n: int  # non-zero differences used
    zeros: int  # differences of exactly zero, dropped (Wilcoxon's convention)


# Up to this many non-zero differences with tied magnitudes, scipy's permutation test
# enumerates every sign assignment (2^13 = 8192 < its default 9999 resamples), as its own
# ``method="auto"`` does; beyond, 2^n Python-level resamples would take minutes.
_LARGEST_PERMUTATION_N = 13


def wilcoxon_signed_rank(differences: Sequence[float]) -> SignedRank:
    """Two-sided Wilcoxon signed-rank test of paired differences, by ``scipy.stats.wilcoxon``.

    NaNs and zero differences are dropped first (Wilcoxon's convention, scipy's
    ``zero_method="wilcox"``), and the differences are rounded to 12 decimals so that float
    noise in differences of grid values cannot split a tie (scipy's documentation warns
    of exactly this). Tied magnitudes get average ranks. The p-value:

    - no ties: scipy's exact null distribution of W+ (``method="exact"``);
    - ties, n <= 13: scipy's permutation test over all 2^n sign assignments of the
      average ranks: exact given the ties;
    - ties, n > 13: still ``method="exact"``: scipy then uses the null distribution of
      untied ranks, rounding a non-integral W+ towards the larger p (scipy gh-19872). Not
      exact given the ties; but when every difference has one sign it is exactly the
      tied count, 2/2^n, where scipy's ``method="auto"`` choice here, the normal
      approximation, is 45 times that for the paper's 20 subjects (8.7e-5 against
      1.9e-6).

    Needs scipy >= 1.15 (``method="exact"`` honoured with ties; a permutation method).
    """
    d = np.asarray(differences, dtype=float)
    d = np.round(d[np.isfinite(d)], 12)
    zeros = int(np.count_nonzero(d == 0))
    d = d[d != 0]
    n = int(d.size)
    if n == 0:
        return SignedRank(0.0, 1.0, 0, zeros)
    magnitude = np.abs(d)
    w_plus = float(stats.rankdata(magnitude)[d > 0].sum())
    ties = np.unique(magnitude).size < n
    method = (
        stats.PermutationMethod(n_resamples=2**n)
        if ties and n <= _LARGEST_PERMUTATION_N
        else "exact"
    )
    p = stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided", method=method).pvalue
    return SignedRank(w_plus, float(min(1.0, p)), n, zeros)
