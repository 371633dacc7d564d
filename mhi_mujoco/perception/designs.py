"""Psychophysical designs: how a threshold experiment chooses its stimuli and estimates.

Each design presents stimuli to simulated observers and estimates one threshold per
subject and condition from their reports. The observers are yes/no observers with a
cumulative normal psychometric function in ln stiffness and a symmetric lapse:

    P(report | k) = λ/2 + (1 − λ)·Φ((ln k − ln τ) / w)

τ the subject's 50 % point in the condition [N/mm], w its width [ln stiffness] (w = 0: a
hard threshold), λ the lapse share (a lapsed trial is a coin toss). Every design treats
its conditions identically and independently, each with ``trials_per_subject / C``
presentations, so that with equal thresholds in two conditions their estimates are
exchangeable (the null hypothesis of the replication study holds exactly).

The designs (``DESIGNS``):

- ``random_order``: the paper's. Every stiffness of the grid once per pass, all of a
  subject's presentations in one random order; n trials per condition make
  ``round(n / G)`` passes (at least one) of ``n // passes`` stiffnesses spanning the
  grid's range (the grid itself when that is G: 60 trials per subject on the paper's
  30 stiffnesses are the paper's protocol, 120 show the grid twice). The threshold is
  the paper's first-report rule on each pass (``thresholds.threshold_index``: the
  stiffness below the first one reported walking up the grid, the top when none was),
  averaged over the passes. When the lowest was reported the threshold is entered one
  grid step below the grid in ln k (k₀²/k₁, 0.264 N/mm on the paper's grid;
  ``thresholds.below_grid``'s linear step, 0.259 there, reaches 0 on a coarse grid, and
  the test takes logs).
- ``method_of_limits``: ascending and descending series on the grid, alternating, the
  first direction random, each starting at a random stiffness in the lowest (ascending)
  or highest (descending) third of the grid. An ascending series stops at the first
  report, a descending one at the first stiffness not reported (a series whose first
  stiffness is already past the threshold, reported when ascending or not reported when
  descending, turns round and runs the other way); the transition point is
  the geometric middle of the last two stiffnesses (the grid is extended by one step in
  ln k at each end for a series that runs off it). A series the budget cuts short is
  dropped. Threshold: the geometric mean of the transition points.
- ``constant_stimuli``: ``DesignSettings.constant_stimuli_levels`` stiffnesses
  log-spaced over the grid's range, each repeated ``n // levels`` times, the threshold by
  Spearman–Kärber in ln k (the proportions padded with 0 one spacing below the lowest
  stimulus and 1 one spacing above the highest; with equal repeats and equal spacing the
  estimate is the same with or without monotone pooling, since pooling keeps the sum of
  the proportions).
- ``staircase``: transformed 1-up-2-down (Levitt, J. Acoust. Soc. Am. 49, 1971) in ln k:
  after two reports in a row the stiffness steps down, after a trial not reported it
  steps up, clamped to the grid's range. It converges on the 70.7 % point, not the 50 %
  one: with the same width in both conditions the ratio of the two is unchanged. Start:
  a random stiffness in the top third of the range (in ln k); step: 1/8 of the range in
  ln k, halved after the second reversal. Threshold: the geometric mean of the stimuli
  at the last (up to ``staircase_reversals``, an even number of) reversals after the
  first two; with fewer, the geometric mean of the second half of the stimuli.
- ``quest_plus``: QUEST+ (Watson, J. Vision 17(3):10, 2017): a Bayesian adaptive design
  over a grid of (ln τ, w, λ) with a flat prior, each trial at the grid stiffness that
  minimises the expected entropy of the posterior after the response
  (``quest_plus_choose``), the posterior updated by Bayes' rule (``quest_plus_update``).
  Threshold: exp of the posterior mean of ln τ.

Everything is vectorised over subjects × conditions; the sequential designs loop over
trials only.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import special

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.perception.thresholds import threshold_index

DESIGNS = ("random_order", "method_of_limits", "constant_stimuli", "staircase", "quest_plus")
# 1-up-2-down converges where P² = 1/2 (Levitt 1971).
STAIRCASE_TARGET = math.sqrt(0.5)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Observers:
    """Simulated subjects' psychometric functions (module docstring).

    Attributes:
      threshold: each subject's 50 % point per condition, (S, C) [N/mm], > 0.
      width_ln: the width w, (S,) or a scalar [ln stiffness], >= 0.
      lapse: the lapse share λ, in [0, 1).
    """

    threshold: np.ndarray
    width_ln: np.ndarray | float
    lapse: float = 0.0

    def __post_init__(self) -> None:
        tau = np.asarray(self.threshold, dtype=float)
        if tau.ndim != 2 or tau.size == 0 or not np.all(np.isfinite(tau) & (tau > 0)):
            raise ScenarioError(
                f"threshold: shape {tau.shape}: must be a non-empty (subjects, conditions) "
                "array of finite values > 0 [N/mm]"
            )
        w = np.asarray(self.width_ln, dtype=float)
        if w.ndim > 1 or (w.ndim == 1 and w.shape[0] != tau.shape[0]):
            raise ScenarioError(
                f"width_ln: shape {w.shape}: must be a scalar or one value per subject "
                f"({tau.shape[0]})"
            )
        if not np.all(np.isfinite(w) & (w >= 0)):
            raise ScenarioError("width_ln: must be finite and >= 0 [ln stiffness]")
        if not 0.0 <= self.lapse < 1.0:
            raise ScenarioError(f"lapse = {self.lapse!r}: must be in [0, 1)")

    @property
    def shape(self) -> tuple[int, int]:
        """(subjects, conditions)."""
        subjects, conditions = np.shape(self.threshold)
        return subjects, conditions

    def probability(self, stiffness_n_per_mm: np.ndarray) -> np.ndarray:
        """P(report) at stimuli of shape (S, C, ...) [N/mm] (or broadcastable to it)."""
        k = np.asarray(stiffness_n_per_mm, dtype=float)
        extra = (1,) * max(k.ndim - 2, 0)
        ln_tau = np.log(np.asarray(self.threshold, dtype=float)).reshape(self.shape + extra)
        w = np.broadcast_to(np.asarray(self.width_ln, dtype=float), (self.shape[0],))
        w = w.reshape((-1, 1, *extra))
        z = np.log(k) - ln_tau
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = np.where(w > 0, special.ndtr(z / np.where(w > 0, w, 1.0)), (z > 0) * 1.0)
        return self.lapse / 2 + (1 - self.lapse) * phi

    def respond(self, stiffness_n_per_mm: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One seeded report per stimulus, (S, C, ...) bool."""
        p = self.probability(stiffness_n_per_mm)
        return rng.random(p.shape) < p

    def point(self, probability: float) -> np.ndarray:
        """Each subject's stiffness of report probability ``probability``, (S, C) [N/mm]."""
        z = special.ndtri((probability - self.lapse / 2) / (1 - self.lapse))
        w = np.broadcast_to(np.asarray(self.width_ln, dtype=float), (self.shape[0],))
        return np.asarray(self.threshold) * np.exp(z * w)[:, None]


@dataclasses.dataclass(frozen=True, kw_only=True)
class DesignSettings:
    """The designs' own constants.

    Attributes:
      constant_stimuli_levels: stimuli of ``constant_stimuli``, >= 2.
      staircase_reversals: reversals averaged by ``staircase`` (the last ones), >= 2.
      quest_threshold_count: ln τ values of the QUEST+ grid, >= 2.
      quest_threshold_margin_ln: how far it reaches past the grid's ends [ln stiffness].
      quest_widths_ln: the w values of the QUEST+ grid [ln stiffness], > 0.
      quest_lapses: the λ values of the QUEST+ grid, in [0, 1).
    """

    constant_stimuli_levels: int = 6
    staircase_reversals: int = 6
    quest_threshold_count: int = 25
    quest_threshold_margin_ln: float = 0.3
    quest_widths_ln: tuple[float, ...] = (0.06, 0.12, 0.24, 0.48)
    quest_lapses: tuple[float, ...] = (0.0, 0.04)

    def __post_init__(self) -> None:
        for name, low in (
            ("constant_stimuli_levels", 2),
            ("staircase_reversals", 2),
            ("quest_threshold_count", 2),
        ):
            if getattr(self, name) < low:
                raise ScenarioError(f"{name} = {getattr(self, name)!r}: must be >= {low}")
        if not self.quest_threshold_margin_ln >= 0:
            raise ScenarioError(
                f"quest_threshold_margin_ln = {self.quest_threshold_margin_ln!r}: must be >= 0"
            )
        if not self.quest_widths_ln or min(self.quest_widths_ln) <= 0:
            raise ScenarioError(
                f"quest_widths_ln = {list(self.quest_widths_ln)!r}: must be values > 0"
            )
        if not self.quest_lapses or not all(0 <= x < 1 for x in self.quest_lapses):
            raise ScenarioError(
                f"quest_lapses = {list(self.quest_lapses)!r}: must be values in [0, 1)"
            )


@dataclasses.dataclass(frozen=True)
class DesignData:
    """Every presentation of a simulated experiment, long format, and the estimates.

    Attributes:
      design: the design's name.
      subject: (N,) subject index; rows ordered by subject, then presentation.
      condition: (N,) condition index.
      stiffness_n_per_mm: (N,) the stimulus [N/mm].
      report: (N,) 1 reported, 0 not.
      thresholds: (S, C) the design's threshold estimate per subject and condition
        [N/mm] (``staircase``: of the 70.7 % point).
    """

    design: str
    subject: np.ndarray
    condition: np.ndarray
    stiffness_n_per_mm: np.ndarray
    report: np.ndarray
    thresholds: np.ndarray


def simulate_design(
    design: str,
    observers: Observers,
    grid_n_per_mm: np.ndarray,
    trials_per_subject: int,
    rng: np.random.Generator,
    settings: DesignSettings | None = None,
) -> DesignData:
    """Run ``design`` on every subject and condition of ``observers``.

    Args:
      design: one of ``DESIGNS``.
      observers: the subjects, (S, C).
      grid_n_per_mm: the stiffness grid, strictly increasing [N/mm]; the designs that
        present grid stiffnesses present these, the others stay within its range.
      trials_per_subject: presentations per subject over all C conditions, a multiple of
        C (``random_order`` and ``constant_stimuli`` may leave a remainder unused).
      rng: the source of every random choice and report.
      settings: the designs' constants (None: the defaults).

    Raises:
      ScenarioError: an unknown design, a bad grid or too few trials for the design.
    """
    if design not in DESIGNS:
        raise ScenarioError(f"design = {design!r}: must be one of {', '.join(DESIGNS)}")
    grid = np.asarray(grid_n_per_mm, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0) or grid[0] <= 0:
        raise ScenarioError(
            f"grid_n_per_mm = {grid.tolist()!r}: must be >= 2 increasing stiffnesses > 0"
        )
    _nsubjects, nconditions = observers.shape
    if trials_per_subject % nconditions or trials_per_subject < 2 * nconditions:
        raise ScenarioError(
            f"trials_per_subject = {trials_per_subject!r}: must be a multiple of the "
            f"{nconditions} conditions, >= {2 * nconditions}"
        )
    per_condition = trials_per_subject // nconditions
    settings = settings if settings is not None else DesignSettings()
    run = {
        "random_order": _random_order,
        "method_of_limits": _method_of_limits,
        "constant_stimuli": _constant_stimuli,
        "staircase": _staircase,
        "quest_plus": _quest_plus,
    }[design]
    stimuli, reports, thresholds = run(observers, grid, per_condition, rng, settings)
    return _long_format(design, stimuli, reports, thresholds, rng, shuffle=design == "random_order")


def _long_format(
    design: str,
    stimuli: np.ndarray,
    reports: np.ndarray,
    thresholds: np.ndarray,
    rng: np.random.Generator,
    shuffle: bool,
) -> DesignData:
    """(S, C, n) presentations as rows by subject: the conditions interleaved trial by
    trial, or (``shuffle``) every subject's presentations in a random order."""
    nsubjects, nconditions, n = stimuli.shape
    k = stimuli.transpose(0, 2, 1).reshape(nsubjects, n * nconditions)
    r = reports.transpose(0, 2, 1).reshape(nsubjects, n * nconditions)
    c = np.broadcast_to(np.arange(nconditions, dtype=np.int32), (nsubjects, n, nconditions))
    c = c.reshape(nsubjects, n * nconditions)
    if shuffle:
        order = np.argsort(rng.random(k.shape), axis=1)
        k, r, c = (np.take_along_axis(a, order, axis=1) for a in (k, r, c))
    subject = np.repeat(np.arange(nsubjects, dtype=np.int32), n * nconditions)
    return DesignData(
        design=design,
        subject=subject,
        condition=np.ascontiguousarray(c).ravel(),
        stiffness_n_per_mm=np.ascontiguousarray(k, dtype=float).ravel(),
        report=np.ascontiguousarray(r).ravel().astype(np.int8),
        thresholds=thresholds,
    )


def _random_order(observers, grid, n, rng, settings):
    passes = max(1, min(round(n / grid.size), n // 2))  # at least two stiffnesses a pass
    points = n // passes
    stimuli_1 = grid if points == grid.size else np.linspace(grid[0], grid[-1], points)
    nsubjects, nconditions = observers.shape
    stimuli = np.broadcast_to(stimuli_1, (nsubjects, nconditions, passes, points))
    reports = observers.respond(stimuli, rng)  # (S, C, passes, points)
    index = threshold_index(reports, "first_report")
    below = stimuli_1[0] ** 2 / stimuli_1[1]  # one step below in ln k: > 0 for the log test
    values = np.where(index >= 0, stimuli_1[np.maximum(index, 0)], below)
    shape = (nsubjects, nconditions, passes * points)
    return stimuli.reshape(shape), reports.reshape(shape), values.mean(axis=2)


def _extended_ln(grid: np.ndarray) -> np.ndarray:
    """ln of the grid with one more step (in ln k) at each end, (G + 2,)."""
    x = np.log(grid)
    return np.concatenate([[2 * x[0] - x[1]], x, [2 * x[-1] - x[-2]]])


def _method_of_limits(observers, grid, n, rng, settings):
    nsubjects, nconditions = observers.shape
    size, third = grid.size, max(1, math.ceil(grid.size / 3))
    ext = _extended_ln(grid)
    shape = (nsubjects, nconditions)

    def start(ascending: np.ndarray) -> np.ndarray:
        offset = rng.integers(0, third, size=shape)
        return np.where(ascending, offset, size - 1 - offset)

    planned = rng.random(shape) < 0.5  # the series' direction as planned
    ascending, first = planned.copy(), np.ones(shape, dtype=bool)
    pos = start(ascending)
    total, count = np.zeros(shape), np.zeros(shape, dtype=int)
    stimuli = np.empty((*shape, n))
    reports = np.empty((*shape, n), dtype=bool)
    for t in range(n):
        stimuli[..., t] = grid[pos]
        r = observers.respond(grid[pos], rng)
        reports[..., t] = r
        # A series whose start is already past the threshold turns round.
        ascending = np.where(first & (ascending == r), ~ascending, ascending)
        # The next stimulus, and where a series ends, its transition (indices into ext,
        # whose index i + 1 is the grid's i).
        step = np.where(ascending, np.where(r, 0, 1), np.where(r, -1, 0))
        following = pos + step
        done = (step == 0) | (following < 0) | (following >= size)
        low = np.where(r, pos - 1, pos)  # in either direction
        transition = 0.5 * (ext[low + 1] + ext[low + 2])
        total += np.where(done, transition, 0.0)
        count += done
        planned = np.where(done, ~planned, planned)
        ascending = np.where(done, planned, ascending)
        first = done
        pos = np.where(done, start(ascending), following)
    with np.errstate(invalid="ignore"):
        thresholds = np.exp(total / count)
    if np.any(count == 0):
        raise ScenarioError(
            f"trials_per_subject: {n} per condition complete no method_of_limits series "
            f"on a grid of {size}; give at least {size} per condition"
        )
    return stimuli, reports, thresholds


def _constant_stimuli(observers, grid, n, rng, settings):
    levels = settings.constant_stimuli_levels
    repeats = n // levels
    if repeats < 1:
        raise ScenarioError(
            f"trials_per_subject: {n} per condition is fewer than the "
            f"constant_stimuli_levels = {levels}"
        )
    x = np.linspace(math.log(grid[0]), math.log(grid[-1]), levels)
    nsubjects, nconditions = observers.shape
    stimuli = np.broadcast_to(
        np.repeat(np.exp(x), repeats), (nsubjects, nconditions, levels * repeats)
    )
    reports = observers.respond(stimuli, rng)
    p = reports.reshape(nsubjects, nconditions, levels, repeats).mean(axis=3)
    thresholds = np.exp(spearman_karber(x, p))
    return stimuli, reports, thresholds


def spearman_karber(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The Spearman–Kärber mean of equally spaced stimuli ``x`` (K,) from the report
    proportions ``p`` (..., K): p padded with 0 one spacing below x and 1 one above,
    Σ (p[i+1] − p[i])·(x[i] + x[i+1])/2."""
    dx = x[1] - x[0]
    xs = np.concatenate([[x[0] - dx], x, [x[-1] + dx]])
    pad = np.broadcast_to(np.array(0.0), (*p.shape[:-1], 1))
    ps = np.concatenate([pad, p, pad + 1.0], axis=-1)
    return np.sum(np.diff(ps, axis=-1) * 0.5 * (xs[1:] + xs[:-1]), axis=-1)


def _staircase(observers, grid, n, rng, settings):
    nsubjects, nconditions = observers.shape
    shape = (nsubjects, nconditions)
    low, high = math.log(grid[0]), math.log(grid[-1])
    x = high - rng.random(shape) * (high - low) / 3
    step0 = (high - low) / 8
    keep = settings.staircase_reversals
    ring = np.zeros((*shape, keep))
    reversals = np.zeros(shape, dtype=int)
    run = np.zeros(shape, dtype=int)  # reports in a row
    last = np.zeros(shape, dtype=int)  # the last move: +1 up, -1 down, 0 none yet
    stimuli = np.empty((*shape, n))
    reports = np.empty((*shape, n), dtype=bool)
    for t in range(n):
        stimuli[..., t] = np.exp(x)
        r = observers.respond(np.exp(x), rng)
        reports[..., t] = r
        run = np.where(r, run + 1, 0)
        move = np.where(~r, 1, np.where(run >= 2, -1, 0))
        run = np.where(move == -1, 0, run)
        turned = (move != 0) & (last != 0) & (move != last)
        slot = (reversals % keep)[..., None]
        kept = np.take_along_axis(ring, slot, axis=-1)
        np.put_along_axis(ring, slot, np.where(turned[..., None], x[..., None], kept), axis=-1)
        reversals += turned
        last = np.where(move != 0, move, last)
        step = np.where(reversals >= 2, step0 / 2, step0)
        x = np.clip(x + move * step, low, high)
    return stimuli, reports, np.exp(_reversal_mean(ring, reversals, np.log(stimuli)))


def _reversal_mean(ring: np.ndarray, reversals: np.ndarray, ln_stimuli: np.ndarray) -> np.ndarray:
    """The mean of the last (even number of, up to the ring's size) reversals after the
    first two, from a ring buffer; where there are fewer than two, the mean of the second
    half of the stimuli."""
    keep = ring.shape[-1]
    usable = np.minimum(reversals - 2, keep)
    usable = usable - usable % 2
    # Slots of the last `usable` reversals: (reversals - 1 - j) % keep, j < usable.
    j = np.arange(keep)
    slots = (reversals[..., None] - 1 - j) % keep
    chosen = np.take_along_axis(ring, slots, axis=-1)
    used = j < usable[..., None]
    with np.errstate(invalid="ignore"):
        mean = np.sum(np.where(used, chosen, 0.0), axis=-1) / usable
    half = ln_stimuli[..., ln_stimuli.shape[-1] // 2 :].mean(axis=-1)
    return np.where(usable >= 2, mean, half)


def quest_plus_parameters(grid: np.ndarray, settings: DesignSettings) -> np.ndarray:
    """The QUEST+ parameter grid: every (ln τ, w, λ), (P, 3); ln τ spans the grid's
    range in ln k widened by the margin at both ends."""
    margin = settings.quest_threshold_margin_ln
    ln_tau = np.linspace(
        math.log(grid[0]) - margin, math.log(grid[-1]) + margin, settings.quest_threshold_count
    )
    mesh = np.meshgrid(
        ln_tau, np.array(settings.quest_widths_ln), np.array(settings.quest_lapses), indexing="ij"
    )
    return np.stack([m.ravel() for m in mesh], axis=1)


def quest_plus_likelihood(ln_stimuli: np.ndarray, parameters: np.ndarray) -> np.ndarray:
    """P(report | stimulus, parameters), (X, P), of the observers' function."""
    ln_tau, w, lapse = parameters.T
    phi = special.ndtr((ln_stimuli[:, None] - ln_tau) / w)
    return lapse / 2 + (1 - lapse) * phi


def quest_plus_choose(
    posterior: np.ndarray, likelihood: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The stimulus of least expected posterior entropy, per row of ``posterior``.

    H after response r at stimulus x: with q = post·L_r(x)/p_r(x),
    −Σ q ln q = ln p_r − (Σ post·L_r·ln post + Σ post·L_r·ln L_r)/p_r, so that the
    expectation Σ_r p_r·H_r needs only matrix products of the posterior with tables.

    Args:
      posterior: (M, P), rows summing to 1.
      likelihood: (X, P), P(report).

    Returns:
      The chosen stimulus index (M,) (the first of equal minima) and the expected
      entropy (M, X) [nats].
    """
    yes, no = likelihood, 1.0 - likelihood
    tables = np.concatenate([yes, special.xlogy(yes, yes), special.xlogy(no, no)], axis=0).T
    products = posterior @ tables  # (M, 3X)
    nx = likelihood.shape[0]
    p_yes, b_yes, b_no = products[:, :nx], products[:, nx : 2 * nx], products[:, 2 * nx :]
    post_log_post = special.xlogy(posterior, posterior)
    a_yes = post_log_post @ yes.T
    a_no = post_log_post.sum(axis=1, keepdims=True) - a_yes
    p_no = 1.0 - p_yes
    entropy = special.xlogy(p_yes, p_yes) - a_yes - b_yes + special.xlogy(p_no, p_no) - a_no - b_no
    return np.argmin(entropy, axis=1), entropy


def quest_plus_update(
    posterior: np.ndarray, likelihood: np.ndarray, index: np.ndarray, report: np.ndarray
) -> np.ndarray:
    """Bayes' rule for each row's response ``report`` (M,) at stimulus ``index`` (M,)."""
    reported = np.asarray(report, dtype=bool)[:, None]
    lik = likelihood[index]  # (M, P)
    post = posterior * np.where(reported, lik, 1.0 - lik)
    post /= post.sum(axis=1, keepdims=True)
    return post


def _quest_plus(observers, grid, n, rng, settings):
    nsubjects, nconditions = observers.shape
    m = nsubjects * nconditions
    parameters = quest_plus_parameters(grid, settings)
    likelihood = quest_plus_likelihood(np.log(grid), parameters)
    posterior = np.full((m, parameters.shape[0]), 1.0 / parameters.shape[0])
    stimuli = np.empty((m, n))
    reports = np.empty((m, n), dtype=bool)
    for t in range(n):
        index, _ = quest_plus_choose(posterior, likelihood)
        k = grid[index].reshape(nsubjects, nconditions)
        r = observers.respond(k, rng).ravel()
        stimuli[:, t], reports[:, t] = grid[index], r
        posterior = quest_plus_update(posterior, likelihood, index, r)
    ln_tau = posterior @ parameters[:, 0]
    shape = (nsubjects, nconditions)
    return (
        stimuli.reshape((*shape, n)),
        reports.reshape((*shape, n)),
        np.exp(ln_tau).reshape(shape),
    )
