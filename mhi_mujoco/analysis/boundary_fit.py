"""A stability boundary read from per-stiffness votes, with its uncertainty: Wilson's
interval for each stiffness's unstable share, and the 50 % crossing of a logistic fit in
log K with its profile-likelihood interval (:func:`logistic_boundary`)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import numpy as np
import scipy.optimize
import scipy.special
import scipy.stats

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import as_array, require_all

Fit = Literal["logistic", "separated", "below_grid", "above_grid", "undefined"]


def wilson_interval(n_unstable: Any, n: Any, confidence: float = 0.95) -> tuple[Any, Any]:
    """Wilson's score interval for a binomial share k/n (Wilson, "Probable inference,
    the law of succession, and statistical inference", JASA 22, 1927).

    The bounds are the p with (k/n − p)² = z²·p(1 − p)/n, z the normal quantile of
    (1 + confidence)/2:

        (k/n + z²/2n ± z·√(k/n·(1 − k/n)/n + z²/4n²)) / (1 + z²/n).

    Unlike the normal (Wald) interval it stays inside [0, 1] and is not empty at k = 0
    or k = n, the usual case with a few seeds.

    Args:
      n_unstable: k, unstable verdicts, 0 ≤ k ≤ n.
      n: verdicts; where 0, the interval is [0, 1] (no information).
      confidence: in (0, 1).

    Returns:
      (low, high), numpy arrays broadcast over k and n.
    """
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must be in (0, 1)")
    k = as_array("unstable verdicts", n_unstable, ">= 0")
    total = as_array("verdicts", n, ">= 0")
    require_all("unstable verdicts", k, np.asarray(k <= total), "at most the verdicts")
    z = scipy.stats.norm.ppf(0.5 + confidence / 2)
    safe = np.where(total > 0, total, 1.0)
    share = k / safe
    denominator = 1 + z**2 / safe
    centre = (share + z**2 / (2 * safe)) / denominator
    half = z / denominator * np.sqrt(share * (1 - share) / safe + z**2 / (4 * safe**2))
    low = np.where(total > 0, np.clip(centre - half, 0.0, 1.0), 0.0)
    high = np.where(total > 0, np.clip(centre + half, 0.0, 1.0), 1.0)
    return low, high


@dataclasses.dataclass(frozen=True, kw_only=True)
class BoundaryFit:
    """A boundary read from per-stiffness votes (:func:`logistic_boundary`).

    Attributes:
      boundary: the stiffness of P(unstable) = 1/2, in the stiffness values' unit; None
        when ``fit`` is ``below_grid``, ``above_grid`` or ``undefined``.
      low, high: its interval (the profile-likelihood interval, or the bracket when
        separated); None where open (no bound on that side within the search range).
      fit: ``logistic`` (maximum likelihood), ``separated`` (every vote below a
        stiffness stable, every one above unstable: the boundary is the bracket's
        geometric mean), ``below_grid`` (every vote unstable: below the smallest
        stiffness, ``high``), ``above_grid`` (every vote stable: above the largest,
        ``low``), or ``undefined`` (no votes, or P(unstable) does not rise with K).
      slope: β of logit P = β·(ln K − ln boundary), for ``logistic`` (None otherwise).
    """

    boundary: float | None
    low: float | None
    high: float | None
    fit: Fit
    slope: float | None = None


def _log_likelihood(x, n, y, centre, slope) -> np.ndarray:
    """Σ_j ln Binomial(y_j | n_j, σ(β(x_j − μ))), (M,) over μ and β (M,), dropping the
    binomial coefficients (they cancel in every ratio)."""
    eta = slope[:, None] * (x[None, :] - centre[:, None])  # (M, J)
    # ln σ(η) = −ln(1 + e^(−η)) and ln(1 − σ(η)) = −ln(1 + e^η), without overflow
    return -(y * np.logaddexp(0.0, -eta) + (n - y) * np.logaddexp(0.0, eta)).sum(axis=1)


def _best_slope(x, n, y, centre, slope_range, iterations=48) -> np.ndarray:
    """argmax_β ℓ(μ, β) per μ (M,), β in ``slope_range``: ℓ is concave in β at fixed μ,
    so its score Σ (y − nσ)(x − μ) falls with β; bisected in ln β."""
    offset = x[None, :] - centre[:, None]  # (M, J)
    low = np.full(centre.shape, math.log(slope_range[0]))
    high = np.full(centre.shape, math.log(slope_range[1]))
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        p = scipy.special.expit(np.exp(mid)[:, None] * offset)
        rising = ((y - n * p) * offset).sum(axis=1) > 0
        low, high = np.where(rising, mid, low), np.where(rising, high, mid)
    return np.exp(0.5 * (low + high))


def _best_slope_at(x, n, y, centre: float, slope_range) -> float:
    """:func:`_best_slope` at one μ, by Brent's method on the score (faster alone)."""
    offset = x - centre

    def score(log_slope: float) -> float:
        return float(((y - n * scipy.special.expit(math.exp(log_slope) * offset)) * offset).sum())

    low, high = math.log(slope_range[0]), math.log(slope_range[1])
    if score(high) >= 0:
        return slope_range[1]
    if score(low) <= 0:
        return slope_range[0]
    return math.exp(scipy.optimize.brentq(score, low, high, xtol=1e-12))


def logistic_boundary(
    stiffness: Any, n: Any, n_unstable: Any, confidence: float = 0.95
) -> BoundaryFit:
    """The stability boundary from votes: the 50 % crossing of a logistic P(unstable).

    P(unstable | K) = σ(β·(ln K − ln K₅₀)) is fitted by maximum likelihood over all the
    votes (binomial per stiffness), and K₅₀'s interval is the profile-likelihood one:
    the K₅₀ whose profile log-likelihood max_β ℓ lies within χ²₁(confidence)/2 of the
    maximum (Venzon & Moolgavkar, "A method for computing profile-likelihood-based
    confidence intervals", Applied Statistics 37, 1988). β is kept in
    [10⁻³/range, 50/gap] (range and gap of ln K on the grid): at 50/gap two neighbours
    are 1 − e⁻⁵⁰ apart, as separated as a likelihood can tell.

    Complete separation (every vote below some stiffness stable, every one above it
    unstable, the usual case with few seeds): the likelihood's supremum is reached as
    β → ∞ for any K₅₀ between the two, so the profile is flat across the bracket. The
    interval is then that bracket and the estimate its geometric mean (``separated``).

    Args:
      stiffness: the stiffness values, > 0 (any one unit; the result is in it), (J,).
      n: verdicts at each, (J,); values with none are ignored.
      n_unstable: unstable verdicts at each, (J,).
      confidence: of the interval, in (0, 1).

    Returns:
      The :class:`BoundaryFit`.
    """
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must be in (0, 1)")
    values, n, y = _pooled_votes(stiffness, n, n_unstable)
    settled = _settled_without_fit(values, n, y)
    if settled is not None:
        return settled
    return _maximum_likelihood_fit(values, n, y, confidence)


def _pooled_votes(
    stiffness: Any, n: Any, n_unstable: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The votes checked and pooled per distinct stiffness: the values ascending (J,),
    and the verdicts and unstable verdicts at each (J,), stiffness without verdicts
    left out."""
    stiffness = as_array("stiffness", stiffness, "> 0").ravel()
    n = as_array("verdicts", n, ">= 0").ravel()
    y = as_array("unstable verdicts", n_unstable, ">= 0").ravel()
    if not (stiffness.shape == n.shape == y.shape):
        raise ScenarioError(
            f"stiffness, n and n_unstable differ in length: {stiffness.size}, {n.size}, {y.size}"
        )
    require_all("unstable verdicts", y, np.asarray(y <= n), "at most the verdicts")
    keep = n > 0
    values, where = np.unique(stiffness[keep], return_inverse=True)
    n = np.bincount(where, n[keep], minlength=values.size)
    y = np.bincount(where, y[keep], minlength=values.size)
    return values, n, y


def _settled_without_fit(values: np.ndarray, n: np.ndarray, y: np.ndarray) -> BoundaryFit | None:
    """The boundary of pooled votes that need no fit: none (``undefined``), unanimous
    (``above_grid``, ``below_grid``) or completely separated (``separated``, the
    bracket's geometric mean); None for any other votes."""
    if not values.size:
        return BoundaryFit(boundary=None, low=None, high=None, fit="undefined")
    if not y.any():
        return BoundaryFit(boundary=None, low=float(values[-1]), high=None, fit="above_grid")
    if (y == n).all():
        return BoundaryFit(boundary=None, low=None, high=float(values[0]), fit="below_grid")
    first = int(np.argmax(y > 0))
    if first > 0 and not y[:first].any() and (y[first:] == n[first:]).all():
        low, high = float(values[first - 1]), float(values[first])
        return BoundaryFit(boundary=math.sqrt(low * high), low=low, high=high, fit="separated")
    return None


def _maximum_likelihood_fit(
    values: np.ndarray, n: np.ndarray, y: np.ndarray, confidence: float
) -> BoundaryFit:
    """The logistic fit of pooled votes neither unanimous nor separated: μ = ln K₅₀ of
    largest profile likelihood, and the interval where the profile stays within
    χ²₁(confidence)/2 of its peak (Venzon & Moolgavkar 1988, as :func:`logistic_boundary`);
    ``undefined`` where the best β is the smallest allowed (P does not rise with K)."""
    x = np.log(values)
    span = max(float(x[-1] - x[0]), math.log(2.0))
    gap = float(np.diff(x).min()) if x.size > 1 else math.log(2.0)
    slopes = (1e-3 / span, 50.0 / gap)
    centre, grid, values_on_grid = _profile_peak(x, n, y, slopes, span)
    peak = _profile_at(x, n, y, centre, slopes)
    slope = _best_slope_at(x, n, y, centre, slopes)
    if slope <= slopes[0] * 1.01:  # P(unstable) does not rise with K
        return BoundaryFit(boundary=None, low=None, high=None, fit="undefined")
    threshold = peak - scipy.stats.chi2.ppf(confidence, 1) / 2
    below = np.flatnonzero((values_on_grid < threshold) & (grid < centre))
    above = np.flatnonzero((values_on_grid < threshold) & (grid > centre))
    low = (
        _profile_crossing(x, n, y, slopes, threshold, (grid[below[-1]], centre), 1e-9 * span)
        if below.size
        else None
    )
    high = (
        _profile_crossing(x, n, y, slopes, threshold, (centre, grid[above[0]]), 1e-9 * span)
        if above.size
        else None
    )
    return BoundaryFit(boundary=math.exp(centre), low=low, high=high, fit="logistic", slope=slope)


def _profile(x, n, y, centre, slope_range) -> np.ndarray:
    """The profile log-likelihood max_β ℓ(μ, β) at each μ of ``centre`` (M,), β in
    ``slope_range``."""
    return _log_likelihood(x, n, y, centre, _best_slope(x, n, y, centre, slope_range))


def _profile_at(x, n, y, centre: float, slope_range) -> float:
    """:func:`_profile` at one μ, its β by :func:`_best_slope_at`."""
    slope = _best_slope_at(x, n, y, centre, slope_range)
    return float(_log_likelihood(x, n, y, np.array([centre]), np.array([slope]))[0])


def _profile_peak(x, n, y, slope_range, span: float) -> tuple[float, np.ndarray, np.ndarray]:
    """The μ of largest profile likelihood: the best of 241 points over ln K's range
    widened by ``span`` on each side, refined by a bounded search between its two
    neighbours (kept only where it does better). Returns μ, the grid (241,) and the
    profile on it (241,)."""
    grid = np.linspace(x[0] - span, x[-1] + span, 241)
    values_on_grid = _profile(x, n, y, grid, slope_range)
    top = int(np.argmax(values_on_grid))
    bounds = (grid[max(top - 1, 0)], grid[min(top + 1, grid.size - 1)])
    best = scipy.optimize.minimize_scalar(
        lambda c: -_profile_at(x, n, y, c, slope_range), bounds=bounds, method="bounded",
        options={"xatol": 1e-9 * span},
    )  # fmt: skip
    centre = float(best.x) if -best.fun >= values_on_grid[top] else float(grid[top])
    return centre, grid, values_on_grid


def _profile_crossing(x, n, y, slope_range, threshold: float, bracket, xtol: float) -> float:
    """The K (not ln K) where the profile falls to ``threshold`` within ``bracket`` (an
    interval of μ = ln K across which it does), by Brent's method."""

    def excess(c: float) -> float:
        return _profile_at(x, n, y, c, slope_range) - threshold

    return math.exp(scipy.optimize.brentq(excess, *bracket, xtol=xtol))


# --- the boundary from the growth rate ---------------------------------------------------

# The growth rate of the linear loop is a straight line in K near its boundary (the 1-DoF
# loop's −(b − K·T/2)/2m; the full model's is straight to 0.05 % over 0.5–1.3 × its
# boundary, :mod:`mhi_mujoco.analysis.linearized`): the fit takes the trials of the
# stiffness values within GROWTH_SPAN of the crossing of the per-stiffness medians.
GROWTH_SPAN = 2.0

GrowthFit = Literal["growth_root", "bracket", "below_grid", "above_grid", "undefined"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class GrowthRoot:
    """The boundary where the growth rate crosses zero (:func:`growth_root`).

    Attributes:
      boundary: the root K₀ of the fitted line, in the stiffness values' unit; the
        bracket's geometric mean for ``bracket``; None otherwise.
      low, high: its interval (Fieller's, or the bracket); None where open.
      fit: ``growth_root`` (the line's root), ``bracket`` (too few trials in the linear
        regime for a line, a line whose slope the scatter cannot tell from 0, or a root
        beyond GROWTH_SPAN of the bracket: the bracket), ``below_grid`` (every stiffness grows,
        ``high`` the smallest), ``above_grid`` (every one decays, ``low`` the largest),
        ``undefined`` (no growth rates).
      slope: the line's slope [1/s per stiffness unit] (``growth_root`` only).
      n_fit: the trials the line was fitted to.
    """

    boundary: float | None
    low: float | None
    high: float | None
    fit: GrowthFit
    slope: float | None = None
    n_fit: int = 0


def stiffness_grows(sides: Any, growth: Any) -> bool:
    """Whether the trials of one stiffness are on the growing side of the boundary: any
    of them decided growing (a verdict below a boundary has not been seen to call growth:
    no trial of 8 seeds 3 % under it at three grips, ``tests/test_stability.py``, while a
    cycle saturated within the hold may read as decaying above it); else, any decided
    decaying, not; none decided, by the sign of the mean of their finite growth rates.

    Args:
      sides: each trial's side, (N,): 1 growing, 0 decaying, NaN undecided.
      growth: each trial's growth rate [1/s] (±inf, NaN allowed), (N,).
    """
    side = np.asarray(sides, dtype=float)
    if (side == 1.0).any():
        return True
    if (side == 0.0).any():
        return False
    rates = np.asarray(growth, dtype=float)
    finite = rates[np.isfinite(rates)]
    return bool(finite.size) and float(finite.mean()) >= 0.0


def growth_root(
    stiffness: Any,
    growth: Any,
    linear: Any,
    confidence: float = 0.95,
    sides: Any = None,
    spread: Any = None,
) -> GrowthRoot:
    """The stability boundary from the trials' growth rates: the root of a straight line
    of growth rate against stiffness, with its interval from the seed-to-seed scatter.

    1. Per stiffness, whether its trials grow (:func:`stiffness_grows` of ``sides``, by
       default the sign of their mean growth rate; a diverged trial's rate is +∞); the
       crossing is
       bracketed by the first stiffness that grows and the one below it
       (``below_grid`` / ``above_grid`` where none is).
    2. The line g = α + β K is fitted by least squares to the trials in the linear
       regime (``linear``: the contact held throughout the settled window; a trial
       that bounces reads the growth of a clipped, saturating cycle) at stiffness
       values within GROWTH_SPAN of the bracket's geometric mean, each weighted by
       1/σᵢ² where its own growth rate's spread σᵢ is given (a ring near the encoders'
       quantum reads its rate with a wide interval), else alike. K₀ = −α/β.
    3. Its interval is Fieller's (Fieller, "Some problems in interval estimation",
       J. R. Stat. Soc. B 16, 1954); where it is open (β not significantly > 0) or the
       root lies beyond GROWTH_SPAN of the bracket, the bracket is returned instead
       (``bracket``), and so where the line does not rise with K. Fieller's interval is
       the K with
       (α + β K)² ≤ t² s² (1/W + (K − K̄)²/S_KK), with the weighted sums W = Σwᵢ,
       K̄ = Σwᵢkᵢ/W, S_KK = Σwᵢ(kᵢ − K̄)², t Student's of n − 2 degrees of freedom and
       s² = Σwᵢrᵢ²/(n − 2) the residual scatter (the seeds' spread about the line, so
       that the weights set only the trials' shares).

    Args:
      stiffness: each trial's stiffness, > 0 (any one unit; the result is in it), (N,).
      growth: each trial's growth rate [1/s], +inf for a diverged trial, (N,).
      linear: whether each trial stayed in the linear regime, (N,) bool.
      confidence: of the interval, in (0, 1).
      sides: each trial's side for the bracket, (N,): 1 growing, 0 decaying, NaN
        undecided (None: every trial undecided, each stiffness's side the sign of its
        mean growth rate), e.g. from its verdict where its growth rate reads noise.
      spread: each trial's growth rate's standard error [1/s], (N,) (None, or NaN for
        a trial: the others' median, or all alike).
    """
    if not 0.0 < confidence < 1.0:
        raise ScenarioError(f"confidence = {confidence!r}: must be in (0, 1)")
    k = as_array("stiffness", stiffness, "> 0").ravel()
    g = np.asarray(growth, dtype=float).ravel()
    lin = np.asarray(linear, dtype=bool).ravel()
    side = np.full(g.shape, np.nan) if sides is None else np.asarray(sides, dtype=float).ravel()
    if not (k.shape == g.shape == lin.shape == side.shape):
        raise ScenarioError(
            f"stiffness, growth, linear and grows differ in length: {k.size}, {g.size}, "
            f"{lin.size}, {side.size}"
        )
    if not k.size:
        return GrowthRoot(boundary=None, low=None, high=None, fit="undefined")
    if np.isnan(g).any():
        raise ScenarioError("growth: NaN; leave out the trials without a growth rate")
    side = np.where(np.isposinf(g), 1.0, side)  # a diverged trial grows
    crossing = _crossing(k, g, side)
    if isinstance(crossing, GrowthRoot):
        return crossing
    below, above = crossing
    centre = math.sqrt(below * above)
    use = lin & np.isfinite(g) & (k >= centre / GROWTH_SPAN) & (k <= centre * GROWTH_SPAN)
    bracket = GrowthRoot(
        boundary=centre, low=below, high=above, fit="bracket", n_fit=int(use.sum())
    )
    if use.sum() < 3 or np.unique(k[use]).size < 2:
        return bracket
    line = _line_root(k[use], g[use], _weights(spread, k.size)[use], confidence, bracket)
    near = (
        line.boundary is not None and centre / GROWTH_SPAN <= line.boundary <= centre * GROWTH_SPAN
    )
    if line.fit != "growth_root" or line.low is None or line.high is None or not near:
        # The line does not pin its root (a slope the scatter cannot tell from 0, or none
        # rising), or puts it far from where the trials change side: the bracket is what
        # is known.
        return dataclasses.replace(bracket, n_fit=line.n_fit)
    return line


def _crossing(k: np.ndarray, g: np.ndarray, side: np.ndarray) -> tuple[float, float] | GrowthRoot:
    """Where the trials change side (:func:`growth_root`'s step 1): the stiffness below
    the first that grows and that one, or the row's result where none or the first does."""
    values = np.unique(k)
    growing = np.array([stiffness_grows(side[k == v], g[k == v]) for v in values])
    if not growing.any():
        return GrowthRoot(boundary=None, low=float(values[-1]), high=None, fit="above_grid")
    first = int(np.argmax(growing))
    if first == 0:
        return GrowthRoot(boundary=None, low=None, high=float(values[0]), fit="below_grid")
    return float(values[first - 1]), float(values[first])


def _line_root(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, confidence: float, bracket: GrowthRoot
) -> GrowthRoot:
    """The weighted line's root with Fieller's interval (:func:`growth_root`'s steps 2
    and 3), or ``bracket`` where the stiffness values do not spread."""
    n = x.size
    total = float(w.sum())
    mean_x, mean_y = float((w * x).sum() / total), float((w * y).sum() / total)
    sxx = float((w * (x - mean_x) ** 2).sum())
    if sxx <= 0.0:
        return bracket
    slope = float((w * (x - mean_x) * (y - mean_y)).sum() / sxx)
    intercept = mean_y - slope * mean_x
    if slope <= 0.0:
        return GrowthRoot(boundary=None, low=None, high=None, fit="undefined", n_fit=n)
    residual = y - (intercept + slope * x)
    variance = float((w * residual**2).sum() / (n - 2)) if n > 2 else 0.0
    t = float(scipy.stats.t.ppf(0.5 + confidence / 2, max(n - 2, 1)))
    low, high = _fieller(intercept, slope, mean_x, sxx, total, variance, t)
    return GrowthRoot(
        boundary=-intercept / slope, low=low, high=high, fit="growth_root", slope=slope, n_fit=n
    )


def _weights(spread: Any, n: int) -> np.ndarray:
    """1/σᵢ² per trial (relative), a missing σ taken as the others' median; all 1 where
    none is given."""
    if spread is None:
        return np.ones(n)
    sigma = np.asarray(spread, dtype=float).ravel()
    if sigma.shape != (n,):
        raise ScenarioError(f"spread: {sigma.size} values for {n} trials")
    known = np.isfinite(sigma) & (sigma > 0)
    if not known.any():
        return np.ones(n)
    sigma = np.where(known, sigma, np.median(sigma[known]))
    return 1.0 / sigma**2


def _fieller(
    intercept: float,
    slope: float,
    mean_x: float,
    sxx: float,
    total: float,
    variance: float,
    t: float,
) -> tuple[float | None, float | None]:
    """Fieller's interval for the root of α + β K: the K where
    (α + β K)² − t² s² (1/W + (K − K̄)²/S_KK) ≤ 0, a quadratic a K² + b K + c ≤ 0.
    Bounded when β is significantly > 0 (a > 0); otherwise open (None, None)."""
    q = t * t * variance
    a = slope * slope - q / sxx
    b = 2.0 * (intercept * slope + q * mean_x / sxx)
    c = intercept * intercept - q * (1.0 / total + mean_x * mean_x / sxx)
    if a <= 0.0:
        return None, None
    # ≥ 0 with a > 0 (the root itself satisfies the inequality): only rounding makes it
    # negative, when there is no scatter.
    half = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
    return float((-b - half) / (2 * a)), float((-b + half) / (2 * a))
