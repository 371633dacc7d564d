"""Approximate Bayesian computation on a table of draws: the pure maths.

Rejection by the closest quantile of scaled distances, Epanechnikov weights and the
local-linear regression adjustment of Beaumont, Zhang and Balding (2002, Genetics 162,
2025-2035), on parameters mapped to the real line first (a logit on a bounded prior's
range, after Hamilton et al. 2005) so that an adjusted value stays inside the prior's
support, and the Monte-Carlo error of any statistic of the draws by bootstrap, either
over the draws or over clusters of them (the simulations they share).

Shapes: ``n`` draws, ``p`` parameters, ``q`` summaries; arrays carry the draw axis first.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

# 1.4826 MAD is the standard deviation of a normal sample: the robust scale of ABC.
_MAD_TO_SD = 1.4826
# Keeps a logit finite at a prior's ends [relative to its range].
_EDGE = 1e-6


def mad(values: np.ndarray) -> np.ndarray:
    """Median absolute deviation per column, scaled to a normal's s.d., (q,)."""
    v = np.asarray(values, dtype=float)
    return _MAD_TO_SD * np.median(np.abs(v - np.median(v, axis=0)), axis=0)


def scaled_distances(summaries: np.ndarray, observed: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Euclidean distance of each draw's summaries to the observed ones, each summary
    divided by its scale, (n,)."""
    s = np.asarray(summaries, dtype=float)  # (n, q)
    return np.sqrt(np.sum(((s - observed) / scales) ** 2, axis=1))


def accept_closest(distances: np.ndarray, quantile: float) -> tuple[np.ndarray, float]:
    """The draws within the closest ``quantile`` share (at least one), and the bandwidth:
    the distance of the first draw left out (so that every accepted draw has a positive
    Epanechnikov weight)."""
    d = np.asarray(distances, dtype=float)
    k = min(len(d), max(1, math.ceil(quantile * len(d) - 1e-9)))
    order = np.argsort(d, kind="stable")
    accepted = order[:k]
    if k < len(d) and d[order[k]] > d[order[k - 1]]:
        bandwidth = float(d[order[k]])
    else:
        bandwidth = float(d[order[k - 1]]) * (1 + 1e-9) or 1e-300
    return accepted, bandwidth


def epanechnikov(distances: np.ndarray, bandwidth: float) -> np.ndarray:
    """Epanechnikov kernel weights 1 - (d/h)^2, zero beyond the bandwidth, (n,)."""
    u = np.asarray(distances, dtype=float) / bandwidth
    return np.clip(1.0 - u**2, 0.0, None)


def regression_adjust(
    theta: np.ndarray, summaries: np.ndarray, observed: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Beaumont et al.'s local-linear adjustment: fit theta = a + (s - s_obs) beta by
    weighted least squares and return theta - (s - s_obs) beta, (n, p), with beta (q, p).

    The draws should be the accepted ones; at least q + 2 of them with positive weight.
    """
    t = np.asarray(theta, dtype=float).reshape(len(weights), -1)  # (n, p)
    x = np.asarray(summaries, dtype=float) - observed  # (n, q)
    design = np.hstack([np.ones((len(x), 1)), x])  # (n, 1 + q)
    root = np.sqrt(np.asarray(weights, dtype=float))[:, None]
    coef, *_ = np.linalg.lstsq(design * root, t * root, rcond=None)
    beta = coef[1:]  # (q, p)
    return t - x @ beta, beta


def can_adjust(weights: np.ndarray, summaries: int) -> bool:
    """Enough accepted draws with positive weight for the regression (q + 2)."""
    return int(np.sum(np.asarray(weights) > 0)) >= summaries + 2


def to_line(values: np.ndarray, low: float, high: float, log: bool) -> np.ndarray:
    """A bounded prior's values mapped to the real line: a logit on [low, high] (of the
    logarithm for a log-uniform prior); a point prior's values unchanged."""
    v = np.log(values) if log else np.asarray(values, dtype=float)
    a, b = (math.log(low), math.log(high)) if log else (low, high)
    if not b > a:
        return v
    p = np.clip((v - a) / (b - a), _EDGE, 1 - _EDGE)
    return np.log(p / (1 - p))


def from_line(values: np.ndarray, low: float, high: float, log: bool) -> np.ndarray:
    """The inverse of ``to_line``."""
    a, b = (math.log(low), math.log(high)) if log else (low, high)
    v = np.asarray(values, dtype=float)
    if b > a:
        v = a + (b - a) / (1 + np.exp(-v))
    return np.exp(v) if log else v


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: Sequence[float]) -> np.ndarray:
    """Quantiles ``q`` (in [0, 1]) of a weighted sample, interpolated between the
    midpoints of the weights' cumulative sum (numpy's "weibull"-free midpoint rule)."""
    v = np.asarray(values, dtype=float)
    w = np.asarray(weights, dtype=float)
    keep = w > 0
    v, w = v[keep], w[keep]
    if v.size == 0:
        return np.full(len(q), np.nan)
    order = np.argsort(v, kind="stable")
    v, w = v[order], w[order]
    cum = (np.cumsum(w) - 0.5 * w) / w.sum()
    return np.interp(q, cum, v)


@dataclasses.dataclass(frozen=True)
class AbcFit:
    """One ABC fit: accepted draws, their weights and their (adjusted) parameters.

    Attributes:
      accepted: indices of the accepted draws, closest first, (k,).
      bandwidth: the Epanechnikov kernel's bandwidth [scaled distance].
      weights: their Epanechnikov weights, (k,).
      theta: their parameters as drawn, (k, p).
      adjusted: their regression-adjusted parameters, (k, p); ``theta`` where there were
        too few draws for the regression (``regressed`` False).
      regressed: whether the adjustment was made.
    """

    accepted: np.ndarray
    bandwidth: float
    weights: np.ndarray
    theta: np.ndarray
    adjusted: np.ndarray
    regressed: bool


def abc_fit(
    theta: np.ndarray,
    summaries: np.ndarray,
    observed: np.ndarray,
    scales: np.ndarray,
    quantile: float,
    bounds: Sequence[tuple[float, float, bool]],
) -> AbcFit:
    """Rejection at the closest ``quantile``, Epanechnikov weights, and the local-linear
    adjustment on the real line of each parameter.

    Args:
      theta: the draws' parameters, (n, p).
      summaries: their summaries, (n, q).
      observed: the observed summaries, (q,).
      scales: each summary's scale in the distance, (q,).
      quantile: share of the draws accepted, in (0, 1].
      bounds: (low, high, log) of each parameter's prior, p of them.
    """
    theta = np.asarray(theta, dtype=float).reshape(len(summaries), -1)
    distances = scaled_distances(summaries, observed, scales)
    accepted, bandwidth = accept_closest(distances, quantile)
    weights = epanechnikov(distances[accepted], bandwidth)
    drawn = theta[accepted]
    regressed = can_adjust(weights, np.shape(summaries)[1]) and drawn.shape[1] > 0
    if not regressed:
        return AbcFit(accepted, bandwidth, weights, drawn, drawn, False)
    line = np.column_stack(
        [to_line(drawn[:, i], *bounds[i]) for i in range(drawn.shape[1])]
    )  # (k, p)
    moved, _ = regression_adjust(line, np.asarray(summaries)[accepted], observed, weights)
    adjusted = np.column_stack([from_line(moved[:, i], *bounds[i]) for i in range(drawn.shape[1])])
    return AbcFit(accepted, bandwidth, weights, drawn, adjusted, True)


def resample(rng: np.random.Generator, groups: np.ndarray | None, n: int) -> np.ndarray:
    """Indices of one bootstrap resample: n draws with replacement, or (``groups``, (n,))
    as many clusters as there are, with replacement, each with all its draws."""
    if groups is None:
        return rng.integers(0, n, n)
    labels = np.unique(groups)
    picked = rng.choice(labels, size=len(labels), replace=True)
    return np.concatenate([np.flatnonzero(groups == g) for g in picked])


def bootstrap_se(
    statistic: Callable[[np.ndarray], np.ndarray | float],
    n: int,
    *,
    groups: np.ndarray | None = None,
    resamples: int = 200,
    seed: int = 0,
) -> np.ndarray:
    """Monte-Carlo standard error of ``statistic(indices)`` by bootstrap: the standard
    deviation of the statistic over ``resamples`` resamples of the draws (or of their
    clusters, ``groups``), NaNs left out. Same shape as the statistic."""
    if groups is not None and len(np.unique(groups)) < 2:
        return np.full(np.shape(statistic(np.arange(n))), np.nan)  # one cluster: no error
    rng = np.random.default_rng([int(seed), 11])
    values = np.array(
        [np.asarray(statistic(resample(rng, groups, n)), dtype=float) for _ in range(resamples)]
    )
    finite = np.isfinite(values)
    count = finite.sum(axis=0)
    filled = np.where(finite, values, 0.0)
    mean = filled.sum(axis=0) / np.maximum(count, 1)
    square = np.where(finite, (values - mean) ** 2, 0.0).sum(axis=0)
    return np.where(count > 1, np.sqrt(square / np.maximum(count - 1, 1)), np.nan)
