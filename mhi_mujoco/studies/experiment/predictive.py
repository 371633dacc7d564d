"""What one run of an experiment is one draw of: its headline numbers over re-drawn panels.

A run is one panel: its subjects (their hands and touches), their sensitivities and
their report draws. Its rule ratio, its means and s.e.m.s, the interval-censored and the
population model's ratios and the ratio of the true 50 % points are each one sample of
what the same protocol gives another panel. ``panel_predictive`` re-draws the panel
``protocol.panels`` times from what the run stored, and re-analyses each by the run's own
analysis (``protocol.analyse``: calibrated on raw as the run is, by the same threshold
rule):

- **subjects**: drawn with replacement from the run's subjects, each with every one of
  its stored trials (its touches in every condition: the simulation is not repeated, so
  the touches are the run's, resampled by subject);
- **sensitivities**: new, from the panel's spread (``panel.sensitivity_spread_db``);
- **report draws**: new, one uniform per trial (the psychometric function's noise).

Each quantity gets its median, its 5 % and 95 % points, the run's own value and where
it falls (a mid-rank percentile), and where the paper's value falls, with the
Monte-Carlo error of the median (bootstrap over panels) and of the percentiles
(binomial). The felt ratio, which depends on the touches only, and the other detectors'
ratios get the same treatment: every statistic that is one draw is given with the spread
of its draws.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mhi_mujoco.perception.noise_free import felt_ratio, true_midpoints
from mhi_mujoco.perception.panel import sensitivity_of
from mhi_mujoco.perception.population import fit_population
from mhi_mujoco.perception.thresholds import (
    PRIMARY_DISTRIBUTION,
    fit_tolerances,
    mean_sem,
    threshold_interval,
)
from mhi_mujoco.studies.experiment.analysis import (
    ExperimentResult,
    analyse,
    detector_measure,
    population_conditions,
    report_table,
)
from mhi_mujoco.studies.experiment.config import PAPER_TABLE_2
from mhi_mujoco.studies.experiment.protocol import TrialMeasures

PAPER_RATIO = PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0]
# The quantities given as distributions, what each is, and the paper's value of it.
QUANTITIES: dict[str, tuple[str, float | None]] = {
    "ratio": ("ratio of the mean thresholds, smoother / raw, by the threshold rule", PAPER_RATIO),
    "raw_mean": ("mean raw threshold, the rule [N/mm] (calibrated)", PAPER_TABLE_2["raw"][0]),
    "smoother_mean": ("mean smoothed threshold, the rule [N/mm]", PAPER_TABLE_2["smoother"][0]),
    "raw_sem": ("s.e.m. of the raw thresholds [N/mm]", PAPER_TABLE_2["raw"][1]),
    "smoother_sem": ("s.e.m. of the smoothed thresholds [N/mm]", PAPER_TABLE_2["smoother"][1]),
    "ratio_mle": (
        f"ratio of the interval-censored MLE means ({PRIMARY_DISTRIBUTION})",
        PAPER_RATIO,
    ),
    "population_ratio": ("ratio of the population model's mean tolerances", PAPER_RATIO),
    "true_ratio": ("ratio of the subjects' true 50 % points (means)", PAPER_RATIO),
    "felt_ratio": ("felt vibration raw / smoother per trial, the median", None),
}
HOW = (
    "panels re-drawn from the run: subjects with replacement (each with its stored "
    "trials, its touches), new sensitivities, new report draws; each re-calibrated on raw "
    "and re-analysed as the run is"
)
_BOOTSTRAP = 400  # resamples of the panels for the median's Monte-Carlo error


def redraw_panel(
    result: ExperimentResult, panel: int, by_subject: dict[int, list[int]] | None = None
) -> ExperimentResult:
    """Panel number ``panel`` re-drawn from ``result`` (module docstring), analysed.
    ``by_subject``: each subject's trial indices (``trials_by_subject``), computed once
    for many panels."""
    cfg = result.cfg
    seed = cfg.protocol.seed
    rng = np.random.default_rng([seed, 31, panel])
    count = len(result.subjects)
    source = rng.integers(0, count, count)
    z = rng.standard_normal(count)
    spread = cfg.panel.sensitivity_spread_db
    subjects = [
        dataclasses.replace(result.subjects[s], index=j, sensitivity=sensitivity_of(z[j], spread))
        for j, s in enumerate(source)
    ]
    by_subject = trials_by_subject(result) if by_subject is None else by_subject
    order = [i for s in source for i in by_subject.get(int(s), [])]
    position: dict[int, list[int]] = {}  # a stored trial's new places (drawn twice: two)
    for new, old in enumerate(order):
        position.setdefault(old, []).append(new)
    subject_of = np.repeat(np.arange(count), [len(by_subject.get(int(s), [])) for s in source])
    draws = rng.random(len(order))
    trials = [
        dataclasses.replace(result.trials[old], subject=int(j), report_draw=float(u))
        for old, j, u in zip(order, subject_of, draws, strict=True)
    ]
    measures = _resampled(result.measures, order, position)
    return analyse(cfg, trials, measures, subjects=subjects, other_mle=False)


def trials_by_subject(result: ExperimentResult) -> dict[int, list[int]]:
    """Each subject's trial indices in ``result``, in trial order."""
    by_subject: dict[int, list[int]] = {}
    for i, trial in enumerate(result.trials):
        by_subject.setdefault(trial.subject, []).append(i)
    return by_subject


def _resampled(
    measures: TrialMeasures, order: Sequence[int], position: dict[int, list[int]]
) -> TrialMeasures:
    """The stored measures of the trials ``order`` (new trial i is stored trial order[i])."""
    index = np.asarray(order, dtype=int)
    failures = [
        dataclasses.replace(f, trial=new)
        for f in measures.failures
        for new in position.get(f.trial, [])
    ]
    return dataclasses.replace(
        measures,
        detected={k: v[index] for k, v in measures.detected.items()},
        force_max_n=measures.force_max_n[index],
        force_n={},
        failures=sorted(failures, key=lambda f: f.trial),
    )


def headline(result: ExperimentResult) -> dict[str, float]:
    """The quantities of ``QUANTITIES`` (and each other detector's rule ratio,
    ``ratio_<name>``) of one analysed panel; NaN where it has none."""
    values: dict[str, float] = {}
    grid = result.cfg.protocol.stiffness_grid()
    means, mles = {}, {}
    for condition, rows in result.thresholds.items():
        mean, sem, _ = mean_sem([r.value for r in rows])
        values[f"{condition}_mean"], values[f"{condition}_sem"] = mean, sem
        means[condition] = mean
        fit = fit_tolerances(
            [threshold_interval(r, grid) for r in rows], PRIMARY_DISTRIBUTION, standard_error=False
        )
        mles[condition] = fit.mean
    if not {"raw", "smoother"} <= set(means):
        return values
    values["ratio"] = _divide(means["smoother"], means["raw"])
    values["ratio_mle"] = _divide(mles["smoother"], mles["raw"])
    conditions = population_conditions(result.cfg.protocol.conditions)
    table = report_table(result.trials, result.reports, conditions, len(result.subjects), len(grid))
    values["population_ratio"] = fit_population(table, grid, conditions=conditions).ratio
    measure = detector_measure(result.measures, result.cfg.annoyance.measure)
    sensitivity = np.array([s.sensitivity for s in result.subjects])
    truth = true_midpoints(result.trials, measure, result.level_n, sensitivity, grid, conditions)
    values["true_ratio"] = math.nan if truth.get("ratio") is None else truth["ratio"]
    felt = felt_ratio(result.trials, measure, len(result.subjects), len(grid))
    values["felt_ratio"] = math.nan if felt["median"] is None else felt["median"]
    for name, other in result.other_detectors.items():
        values[f"ratio_{name}"] = math.nan if other["ratio"] is None else other["ratio"]
    return values


def _divide(a: float, b: float) -> float:
    return a / b if math.isfinite(a) and math.isfinite(b) and b else math.nan


def panel_predictive(
    result: ExperimentResult,
    panels: int | None = None,
    progress: bool = False,
    on_panel: Callable[[int, int], None] | None = None,
) -> dict[str, Any] | None:
    """``results.json``'s ``panel_predictive``: each headline's distribution over
    ``panels`` re-drawn panels (``protocol.panels`` by default; None for 0).

    Per quantity: ``median``, ``p5``, ``p95``, ``n_panels`` (the panels that had it;
    ``n_without`` those that had not, e.g. a fit without a maximum),
    ``run`` (the run's own value), ``run_percentile``, ``paper`` and ``paper_percentile``
    (mid-rank percentiles in the distribution, with ``*_se`` their binomial Monte-Carlo
    errors), ``median_se`` (bootstrap over panels) and ``what``.
    """
    count = result.cfg.protocol.panels if panels is None else panels
    if count <= 0:
        return None
    own = headline(result)
    rows = []
    bar = _bar(count, progress)
    by_subject = trials_by_subject(result)
    for panel in range(count):
        rows.append(headline(redraw_panel(result, panel, by_subject)))
        if bar is not None:
            bar.update()
        if on_panel is not None:
            on_panel(panel + 1, count)
    if bar is not None:
        bar.close()
    rng = np.random.default_rng([result.cfg.protocol.seed, 37])
    quantities: dict[str, Any] = {}
    for key in own:
        what, paper = QUANTITIES.get(key) or _other(key)
        draws = np.array([r.get(key, math.nan) for r in rows], dtype=float)
        quantities[key] = distribution(draws, own[key], paper, rng) | {"what": what}
    return {"n_panels": count, "how": HOW, "quantities": quantities}


def _other(key: str) -> tuple[str, float | None]:
    """What a quantity outside ``QUANTITIES`` is, and the paper's value of it: another
    detector's rule ratio (the paper's ratio), or a third condition's mean or s.e.m.
    (the paper has none)."""
    if key.startswith("ratio_"):
        name = key.removeprefix("ratio_")
        return f"ratio of the mean thresholds with the {name} detector", PAPER_RATIO
    condition, _, stat = key.rpartition("_")
    return f"{'mean' if stat == 'mean' else 's.e.m.'} of the {condition} thresholds [N/mm]", None


def distribution(
    draws: np.ndarray, run: float, paper: float | None, rng: np.random.Generator
) -> dict[str, Any]:
    """The summary of one quantity's draws (see ``panel_predictive``)."""
    missing = int(np.count_nonzero(~np.isfinite(draws)))
    draws = draws[np.isfinite(draws)]
    n = int(draws.size)
    if n == 0:
        empty = dict.fromkeys(("median", "median_se", "p5", "p95"))
        return (
            empty
            | {"n_panels": 0, "n_without": missing, "run": _num(run), "paper": paper}
            | (_placed("run", math.nan, draws) | _placed("paper", math.nan, draws))
        )
    p5, median, p95 = np.percentile(draws, [5, 50, 95])
    boot = np.median(rng.choice(draws, (_BOOTSTRAP, n)), axis=1)
    out = {
        "median": float(median),
        "median_se": float(boot.std(ddof=1)),
        "p5": float(p5),
        "p95": float(p95),
        "n_panels": n,
        # panels without the quantity (a fit with no maximum): the rest are conditional
        # on having it
        "n_without": missing,
        "run": _num(run),
    }
    out |= _placed("run", run, draws)
    out["paper"] = paper
    out |= _placed("paper", paper, draws)
    return out


def _placed(name: str, value: float | None, draws: np.ndarray) -> dict[str, float | None]:
    """``<name>_percentile``: the mid-rank percentile of ``value`` among ``draws``, and
    its binomial Monte-Carlo error ``<name>_percentile_se``."""
    if value is None or not math.isfinite(value):
        return {f"{name}_percentile": None, f"{name}_percentile_se": None}
    share = (np.count_nonzero(draws < value) + 0.5 * np.count_nonzero(draws == value)) / draws.size
    se = math.sqrt(max(share * (1 - share), 0.25 / draws.size) / draws.size)
    return {f"{name}_percentile": 100 * share, f"{name}_percentile_se": 100 * se}


def _num(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _bar(total: int, progress: bool):
    if not progress or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="re-drawn panels", unit="panel", leave=False)
