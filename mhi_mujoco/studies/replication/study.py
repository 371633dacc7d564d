"""A planner for a human replication of Table 2: power of each design at matched budgets.

The study runs the base experiment once (``experiment``, ``paper_table2`` by default,
through ``experiment.protocol.run_experiment``) and turns its synthetic panel into a
population of yes/no observers (``perception.designs.Observers``):

- each subject's felt measure per condition is the power law measure = a·k^α fitted by
  ``noise_free.power_law`` over the grid, and its raw 50 % point τ_raw the law solved for
  the subject's level (``noise_free.true_midpoints``);
- the psychometric function's spread in the measure (half the 25–75 % rise, in ln
  measure, divided by the standard normal's 75 % point; for ``"normal"`` the exact σ,
  for ``"weibull"`` a match of the quartiles, 0 for ``"step"``) becomes a width in ln k
  by dividing by the subject's raw exponent α: w = σ_ln_measure / α;
- simulated subjects draw ln τ_raw from a normal with the base panel's mean and standard
  deviation of ln τ_raw, and w from the base panel's widths (with replacement); the
  smoother's threshold is ``effect``·τ_raw for every subject (``effect`` = 1: none), with
  the same width, so that the ratio of the population's mean thresholds, of any fixed
  quantile of the subjects' functions too, is exactly ``effect``. ``effect_sd_ln`` > 0
  gives each subject its own effect, ``effect``·exp(ε), ε ~ N(0, effect_sd_ln²) (the
  subjects then differ in how much the smoother helps them, as people would, where the
  testbed's subjects differ by almost nothing); the true ratio of the population means
  is then ``effect``·exp(effect_sd_ln²/2), while the test's null (a median effect of 1)
  still holds at ``effect`` = 1.

Each design (``designs``) is then simulated ``experiments`` times per trial budget
(``trials_per_subject``: the total over both conditions, half to each) with
``max(subjects)`` subjects; an experiment of s subjects is a disjoint group of s of them,
so a smaller study has ``max(subjects) // s`` times as many simulated experiments. Every
effect shares the raw condition's simulation (common random numbers; each effect's power
is still a share of independent experiments). The test per simulated experiment is the
paired one-sided t-test on the per-subject log thresholds, smoother − raw, rejecting at
p < ``alpha``; power = the share that reject, ``power_se`` = sqrt(p(1 − p)/n). The
estimated ratio of an experiment is the mean smoother threshold over the mean raw one
(as Table 2's 0.863/0.525); ``ratio_bias`` is its mean over the experiments minus the true
ratio ``true_ratio`` (``effect``, times exp(effect_sd_ln²/2)), ``ratio_sd`` its standard
deviation.

The power law is used for stimuli the testbed did not simulate (the staircase's, and any
off the grid): ``power_law_check`` simulates a few trials at off-grid stiffnesses
(``check_stiffness_n_per_mm``) for the first ``check_subjects`` subjects through
``experiment.protocol.measure_trials`` and compares their felt measure with the law's
prediction, beside the law's own residuals on the grid.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import stats

from mhi_mujoco.core.config import convert
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file
from mhi_mujoco.perception.annoyance import report_quantile
from mhi_mujoco.perception.designs import DESIGNS, DesignSettings, Observers, simulate_design
from mhi_mujoco.perception.noise_free import power_law, true_midpoints
from mhi_mujoco.studies.experiment.protocol import (
    PAPER_TABLE_2,
    ExperimentCfg,
    ExperimentResult,
    Trial,
    detector_measure,
    load_experiment,
    measure_trials,
    plan_trials,
    run_experiment,
    trial_scenario,
)

PAPER_EFFECT = PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0]  # 0.863 / 0.525


@dataclasses.dataclass(frozen=True, kw_only=True)
class ReplicationCfg:
    """A replication study (module docstring).

    Attributes:
      name, description: the study's.
      experiment: the base experiment (a bundled name or a file).
      experiment_set: ``--set`` strings applied to it (``protocol.subjects=4``).
      designs: the designs compared (``perception.designs.DESIGNS``).
      subjects: study sizes, each >= 2.
      trials_per_subject: budgets, over both conditions, each even and >= 4.
      effects: true ratios smoother/raw, > 0 (1: no effect, the false-positive rate).
      experiments: simulated experiments of ``max(subjects)`` subjects per design and
        budget, >= 1.
      alpha: the test's level, in (0, 0.5).
      power_target: the power the smallest study must reach, in (0, 1).
      lapse: the simulated subjects' lapse share λ, in [0, 1).
      effect_sd_ln: the subjects' spread of their own effect [ln units], >= 0.
      seed: every draw's root seed.
      chunk_experiments: experiments simulated at once (memory), >= 1.
      check_stiffness_n_per_mm: off-grid stiffnesses of the power law's check [N/mm].
      check_subjects: subjects of the check (the first ones), >= 0.
      settings: the designs' constants (``[settings]``).
    """

    name: str = "replication"
    description: str = ""
    experiment: str = "paper_table2"
    experiment_set: tuple[str, ...] = ()
    designs: tuple[str, ...] = DESIGNS
    subjects: tuple[int, ...] = (5, 10, 20, 40)
    trials_per_subject: tuple[int, ...] = (60, 120)
    effects: tuple[float, ...] = (1.0, 1.3, PAPER_EFFECT)
    experiments: int = 500
    alpha: float = 0.05
    power_target: float = 0.8
    lapse: float = 0.0
    effect_sd_ln: float = 0.0
    seed: int = 0
    chunk_experiments: int = 100
    check_stiffness_n_per_mm: tuple[float, ...] = (0.32, 0.77, 1.23)
    check_subjects: int = 2
    settings: DesignSettings = dataclasses.field(default_factory=DesignSettings)

    def __post_init__(self) -> None:
        _require_list("designs", self.designs)
        for design in self.designs:
            if design not in DESIGNS:
                raise ScenarioError(f"designs: {design!r}: must be one of {', '.join(DESIGNS)}")
        if len(set(self.designs)) != len(self.designs):
            raise ScenarioError(f"designs = {list(self.designs)!r}: must be distinct")
        _require_list("subjects", self.subjects)
        for s in self.subjects:
            if s < 2:
                raise ScenarioError(f"subjects: {s!r}: must be >= 2")
        _require_list("trials_per_subject", self.trials_per_subject)
        for t in self.trials_per_subject:
            if t < 4 or t % 2:
                raise ScenarioError(
                    f"trials_per_subject: {t!r}: must be even (half per condition) and >= 4"
                )
        _require_list("effects", self.effects)
        for e in self.effects:
            if not (math.isfinite(e) and e > 0):
                raise ScenarioError(f"effects: {e!r}: must be > 0 (1: no effect)")
        self._check_scalars()

    def _check_scalars(self) -> None:
        checks = (
            ("experiments", self.experiments >= 1, ">= 1"),
            ("alpha", 0 < self.alpha < 0.5, "in (0, 0.5)"),
            ("power_target", 0 < self.power_target < 1, "in (0, 1)"),
            ("lapse", 0 <= self.lapse < 1, "in [0, 1)"),
            ("effect_sd_ln", 0 <= self.effect_sd_ln < 5, "in [0, 5)"),
            ("seed", self.seed >= 0, ">= 0"),
            ("chunk_experiments", self.chunk_experiments >= 1, ">= 1"),
            ("check_subjects", self.check_subjects >= 0, ">= 0"),
        )
        for field, ok, allowed in checks:
            if not ok:
                raise ScenarioError(f"{field} = {getattr(self, field)!r}: must be {allowed}")
        for k in self.check_stiffness_n_per_mm:
            if not (math.isfinite(k) and k > 0):
                raise ScenarioError(f"check_stiffness_n_per_mm: {k!r}: must be > 0 [N/mm]")


def _require_list(field: str, values: tuple) -> None:
    if not values:
        raise ScenarioError(f"{field} = []: must hold at least one value")


_HINTS = {
    "description": str,
    "experiment": str,
    "experiment_set": tuple[str, ...],
    "designs": tuple[str, ...],
    "subjects": tuple[int, ...],
    "trials_per_subject": tuple[int, ...],
    "effects": tuple[float, ...],
    "experiments": int,
    "alpha": float,
    "power_target": float,
    "lapse": float,
    "effect_sd_ln": float,
    "seed": int,
    "chunk_experiments": int,
    "check_stiffness_n_per_mm": tuple[float, ...],
    "check_subjects": int,
    "settings": DesignSettings,
}
STUDY_KEYS = tuple(_HINTS)


def load_replication(name_or_path: str, overrides: Sequence[str] = ()) -> ReplicationCfg:
    """Read and check a replication study file, ``--set`` overrides of its keys applied.

    Raises:
      ScenarioError: an unknown key (the message lists the valid ones), a wrong type or a
        value out of range, in one line.
    """
    path, data = read_file(name_or_path, "replication", overrides)
    kwargs: dict[str, Any] = {"name": path.stem}
    for key, value in data.items():
        if key not in _HINTS:
            raise ScenarioError(
                f"unknown key {key!r} in the replication study; valid keys: {', '.join(STUDY_KEYS)}"
            )
        kwargs[key] = convert(_HINTS[key], value, key)
    experiment = kwargs.get("experiment", "paper_table2")
    local = path.resolve().parent / experiment
    if local.is_file():
        kwargs["experiment"] = str(local)
    return ReplicationCfg(**kwargs)


def base_experiment(cfg: ReplicationCfg) -> ExperimentCfg:
    """The base experiment, checked (before anything runs).

    Raises:
      ScenarioError: a bad experiment or ``experiment_set``, or one without a raw
        condition.
    """
    base = load_experiment(cfg.experiment, cfg.experiment_set)
    if "raw" not in base.protocol.conditions:
        raise ScenarioError(
            f"experiment = {cfg.experiment!r}: protocol.conditions = "
            f"{list(base.protocol.conditions)!r} has no raw condition to take τ_raw from"
        )
    return base


def base_trials(base: ExperimentCfg, cfg: ReplicationCfg) -> int:
    """Trials simulated: the base experiment's and the check's."""
    checks = min(cfg.check_subjects, base.protocol.subjects) * len(base.protocol.conditions)
    return len(plan_trials(base)[1]) + checks * len(cfg.check_stiffness_n_per_mm)


@dataclasses.dataclass(frozen=True)
class BasePopulation:
    """The base panel as observers: per subject (S,) and condition (C) of the base run.

    Attributes:
      conditions: the base experiment's conditions.
      log_a, exponent: the power law's ln a and α per subject and condition, (S, C).
      tau_raw_n_per_mm: each subject's raw 50 % point (NaN: undetermined), (S,).
      width_ln: each subject's width in ln k (NaN: undetermined), (S,).
      sigma_ln_measure: the psychometric function's spread in ln measure.
      mu_ln, sigma_ln: mean and standard deviation of ln τ_raw over the subjects.
      testbed_ratio: the testbed's own ratio of the mean true 50 % points, smoother over
        raw (``noise_free.true_midpoints``; None without both), for comparison with the
        effects simulated.
    """

    conditions: tuple[str, ...]
    log_a: np.ndarray
    exponent: np.ndarray
    tau_raw_n_per_mm: np.ndarray
    width_ln: np.ndarray
    sigma_ln_measure: float
    mu_ln: float
    sigma_ln: float
    testbed_ratio: float | None = None


def measure_table(
    trials: Sequence[Trial], measure: np.ndarray, condition: str, shape: tuple[int, int]
) -> np.ndarray:
    """One condition's measure per trial as a (subjects, stiffnesses) table, NaN where
    there is no trial."""
    table = np.full(shape, np.nan)
    for trial, value in zip(trials, measure, strict=True):
        if trial.condition == condition:
            table[trial.subject, trial.stiffness_index] = value
    return table


def spread_ln_measure(shape: str, width_db: float) -> float:
    """The psychometric function's σ in ln measure: half its 25–75 % rise in ln measure
    over the standard normal's 75 % point (exact for ``"normal"``; 0 for ``"step"``)."""
    q = report_quantile(np.array([0.25, 0.75]), shape, width_db)
    return float(np.log(q[1] / q[0]) / 2 / stats.norm.ppf(0.75))


def base_population(result: ExperimentResult) -> BasePopulation:
    """The observers' parameters from a base experiment's run (module docstring).

    Raises:
      ScenarioError: fewer than two subjects with a raw threshold and width.
    """
    cfg = result.cfg
    grid = cfg.protocol.stiffness_grid()
    conditions = tuple(cfg.protocol.conditions)
    measure = detector_measure(result.measures, cfg.annoyance.measure)
    nsubjects = len(result.subjects)
    sensitivity = np.array([s.sensitivity for s in result.subjects])
    laws = np.full((nsubjects, len(conditions), 2), np.nan)
    for c, condition in enumerate(conditions):
        table = measure_table(result.trials, measure, condition, (nsubjects, len(grid)))
        for s in range(nsubjects):
            laws[s, c] = power_law(grid, table[s])
    mid = true_midpoints(result.trials, measure, result.level_n, sensitivity, grid, conditions)
    tau = np.array([np.nan if p is None else p for p in mid["conditions"]["raw"]["per_subject"]])
    sigma = spread_ln_measure(cfg.panel.psychometric, cfg.panel.psychometric_width_db)
    alpha_raw = laws[:, conditions.index("raw"), 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        width = np.where(alpha_raw > 0, sigma / alpha_raw, np.nan)
    ok = np.isfinite(tau) & np.isfinite(width)
    if np.count_nonzero(ok) < 2:
        raise ScenarioError(
            f"experiment {cfg.name!r}: {np.count_nonzero(ok)} subjects with a raw power law "
            "and threshold; the population needs at least 2"
        )
    ln_tau = np.log(tau[ok])
    return BasePopulation(
        conditions=conditions,
        log_a=laws[..., 0],
        exponent=laws[..., 1],
        tau_raw_n_per_mm=tau,
        width_ln=width,
        sigma_ln_measure=sigma,
        mu_ln=float(ln_tau.mean()),
        sigma_ln=float(ln_tau.std(ddof=1)),
        testbed_ratio=mid["ratio"],
    )


def power_law_check(
    result: ExperimentResult,
    population: BasePopulation,
    cfg: ReplicationCfg,
    nthread: int = 0,
) -> list[dict[str, Any]]:
    """The power law's prediction against direct simulation at off-grid stiffnesses.

    Each checked trial is the base experiment's trial of the same subject and condition
    at the nearest grid stiffness (the same touch: its seed) with only the stiffness
    changed. Rows: subject, condition, stiffness, the simulated and predicted measure
    [N], ``relative_error`` = simulated/predicted − 1, and ``grid_residual_rms``: the
    law's own RMS relative residual over the subject's grid trials in that condition.
    """
    base = result.cfg
    grid = base.protocol.stiffness_grid()
    by_cell = {(t.subject, t.condition, t.stiffness_index): t for t in result.trials}
    subjects = result.subjects[: cfg.check_subjects]
    cells, scenarios = [], []
    for subject in subjects:
        for condition in population.conditions:
            for k in cfg.check_stiffness_n_per_mm:
                near = int(np.argmin(np.abs(grid - k)))
                trial = dataclasses.replace(
                    by_cell[(subject.index, condition, near)], stiffness_n_per_mm=float(k)
                )
                cells.append((subject.index, condition, float(k)))
                scenarios.append(trial_scenario(base, subject, trial))
    if not scenarios:
        return []
    measures = measure_trials(base, scenarios, nthread=nthread)
    simulated = detector_measure(measures, base.annoyance.measure)
    measure = detector_measure(result.measures, base.annoyance.measure)
    shape = (len(result.subjects), len(grid))
    tables = {c: measure_table(result.trials, measure, c, shape) for c in population.conditions}
    rows = []
    for (s, condition, k), value in zip(cells, simulated, strict=True):
        c = population.conditions.index(condition)
        log_a, alpha = population.log_a[s, c], population.exponent[s, c]
        predicted = math.exp(log_a + alpha * math.log(k))
        fitted = np.exp(log_a + alpha * np.log(grid))
        with np.errstate(divide="ignore", invalid="ignore"):
            residual = tables[condition][s] / fitted - 1
        rows.append(
            {
                "subject": s,
                "condition": condition,
                "stiffness_n_per_mm": k,
                "simulated_n": float(value),
                "predicted_n": predicted,
                "relative_error": float(value / predicted - 1),
                "grid_residual_rms": float(np.sqrt(np.nanmean(residual**2))),
            }
        )
    return rows


def draw_observers(
    population: BasePopulation, cfg: ReplicationCfg, count: int, rng: np.random.Generator
) -> Observers:
    """``count`` simulated subjects, columns raw then the smoother at each effect."""
    ln_tau = rng.normal(population.mu_ln, population.sigma_ln, count)
    widths = population.width_ln[np.isfinite(population.width_ln)]
    width = rng.choice(widths, count)
    own = np.exp(rng.normal(0.0, cfg.effect_sd_ln, count))  # each subject's own factor
    factors = np.ones((count, 1 + len(cfg.effects)))
    factors[:, 1:] = np.asarray(cfg.effects) * own[:, None]
    return Observers(threshold=np.exp(ln_tau)[:, None] * factors, width_ln=width, lapse=cfg.lapse)


def simulate_thresholds(
    design: str,
    population: BasePopulation,
    cfg: ReplicationCfg,
    grid: np.ndarray,
    trials: int,
) -> np.ndarray:
    """The design's threshold estimates, (experiments, max subjects, 1 + effects): column
    0 raw, column 1 + j the smoother at ``effects[j]``. The observers of chunk i are the
    same for every design and budget (common random numbers)."""
    smax, ncol = max(cfg.subjects), 1 + len(cfg.effects)
    out = []
    for chunk, start in enumerate(range(0, cfg.experiments, cfg.chunk_experiments)):
        count = min(cfg.chunk_experiments, cfg.experiments - start)
        observers = draw_observers(
            population, cfg, count * smax, np.random.default_rng([cfg.seed, 1, chunk])
        )
        rng = np.random.default_rng([cfg.seed, 2, DESIGNS.index(design), trials, chunk])
        data = simulate_design(design, observers, grid, trials // 2 * ncol, rng, cfg.settings)
        out.append(data.thresholds.reshape(count, smax, ncol))
    return np.concatenate(out)


def one_sided_paired_t(differences: np.ndarray, alpha: float) -> np.ndarray:
    """Whether the paired one-sided t-test rejects 'mean ≤ 0', per experiment.

    Args:
      differences: (n, subjects, ...) per-subject differences (log thresholds).
      alpha: the level.

    Returns:
      (n, ...) bool; a sample without spread rejects exactly when its mean is > 0.
    """
    s = differences.shape[1]
    mean = differences.mean(axis=1)
    sd = differences.std(axis=1, ddof=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = mean / (sd / math.sqrt(s))
    p = stats.t.sf(t, s - 1)
    return np.where(sd > 0, p < alpha, mean > 0)


def power_rows(
    design: str, estimates: np.ndarray, cfg: ReplicationCfg, trials: int
) -> list[dict[str, Any]]:
    """Power and ratio per study size and effect from ``simulate_thresholds``."""
    nexp, smax, _ = estimates.shape
    rows = []
    for s in sorted(cfg.subjects):
        groups = smax // s
        x = estimates[:, : groups * s].reshape(nexp * groups, s, -1)
        log_x = np.log(x)
        d = log_x[..., 1:] - log_x[..., :1]  # (n, s, E)
        reject = one_sided_paired_t(d, cfg.alpha)  # (n, E)
        reverse = one_sided_paired_t(-d, cfg.alpha)  # the other side: smoother < raw
        mean_d = d.mean(axis=1)  # (n, E)
        ratio = x[..., 1:].mean(axis=1) / x[..., :1].mean(axis=1)  # (n, E)
        n = x.shape[0]
        for j, effect in enumerate(cfg.effects):
            p = float(reject[:, j].mean())
            true_ratio = effect * math.exp(cfg.effect_sd_ln**2 / 2)
            rows.append(
                {
                    "design": design,
                    "subjects": s,
                    "trials_per_subject": trials,
                    "effect": float(effect),
                    "true_ratio": true_ratio,
                    "power": p,
                    "power_se": math.sqrt(p * (1 - p) / n),
                    "ratio_mean": float(ratio[:, j].mean()),
                    "ratio_bias": float(ratio[:, j].mean() - true_ratio),
                    "ratio_sd": float(ratio[:, j].std(ddof=1)) if n > 1 else math.nan,
                    "n_experiments": n,
                    "reverse_rate": float(reverse[:, j].mean()),
                    "mean_ln_difference": float(mean_d[:, j].mean()),
                    "mean_ln_difference_se": float(mean_d[:, j].std(ddof=1) / math.sqrt(n))
                    if n > 1
                    else math.nan,
                }
            )
    return rows


def false_positive_checks(rows: Sequence[dict], alpha: float) -> list[dict[str, Any]]:
    """The rows at no effect: their rate against α within 3 Monte-Carlo s.e. of α
    (sqrt(α(1 − α)/n)); beside it, what tells a design that biases one condition from a
    test that is merely conservative (the t-test on few subjects' discrete thresholds):
    the rate of the opposite one-sided test (``reverse_rate``, the same as ``rate`` for
    exchangeable conditions) and the mean ln difference smoother − raw in s.e. (``bias_z``,
    0 for exchangeable conditions)."""
    out = []
    for row in rows:
        if row["effect"] != 1.0:
            continue
        se = math.sqrt(alpha * (1 - alpha) / row["n_experiments"])
        out.append(
            {
                **{k: row[k] for k in ("design", "subjects", "trials_per_subject")},
                "rate": row["power"],
                "se": se,
                "z": (row["power"] - alpha) / se,
                "within_3se": abs(row["power"] - alpha) <= 3 * se,
                "reverse_rate": row["reverse_rate"],
                "bias_z": _z(row["mean_ln_difference"], row["mean_ln_difference_se"]),
            }
        )
    return out


def smallest_studies(rows: Sequence[dict], cfg: ReplicationCfg) -> list[dict[str, Any]]:
    """Per design and effect ≠ 1: the study of fewest trials in all (subjects ×
    trials_per_subject; then fewest subjects) whose power reaches ``power_target``
    (None where none of the planned ones does; ``smallest_planned`` where it is the
    smallest planned study, so that a smaller one may reach it too)."""
    out = []
    for design in cfg.designs:
        for effect in cfg.effects:
            if effect == 1.0:
                continue
            ok = [
                r
                for r in rows
                if r["design"] == design
                and r["effect"] == effect
                and r["power"] >= cfg.power_target
            ]
            best = min(
                ok,
                key=lambda r: (r["subjects"] * r["trials_per_subject"], r["subjects"]),
                default=None,
            )
            out.append(
                {
                    "design": design,
                    "effect": float(effect),
                    "subjects": None if best is None else best["subjects"],
                    "trials_per_subject": None if best is None else best["trials_per_subject"],
                    "power": None if best is None else best["power"],
                    "power_se": None if best is None else best["power_se"],
                    # the smallest planned study already reaches it: a smaller one may too
                    "smallest_planned": best is not None
                    and best["subjects"] == min(cfg.subjects)
                    and best["trials_per_subject"] == min(cfg.trials_per_subject),
                }
            )
    return out


def run_replication(
    cfg: ReplicationCfg,
    *,
    nthread: int = 0,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The whole study: the base experiment, the observers, the check and every design.

    Returns:
      The summary (plain data, ``replication.json``) and the power rows (``power.csv``).
    """
    say = progress if progress is not None else (lambda _: None)
    started = time.perf_counter()
    base = base_experiment(cfg)
    result = run_experiment(base, nthread=nthread)
    elapsed = time.perf_counter() - started
    say(f"  base experiment {base.name}: {len(result.trials)} trials in {elapsed:.0f} s")
    population = base_population(result)
    check = power_law_check(result, population, cfg, nthread)
    errors = [abs(r["relative_error"]) for r in check if math.isfinite(r["relative_error"])]
    worst = max(errors, default=math.nan)
    say(f"  power-law check: {len(check)} off-grid trials, max |relative error| {worst:.3f}")
    grid = base.protocol.stiffness_grid()
    rows: list[dict[str, Any]] = []
    timings = {}
    for design in cfg.designs:
        t0 = time.perf_counter()
        for trials in cfg.trials_per_subject:
            estimates = simulate_thresholds(design, population, cfg, grid, trials)
            rows.extend(power_rows(design, estimates, cfg, trials))
        timings[design] = time.perf_counter() - t0
        say(
            f"  {design}: {len(cfg.trials_per_subject)} budgets x {cfg.experiments} "
            f"experiments in {timings[design]:.1f} s"
        )
    summary = _summary(cfg, base, population, check, rows, timings)
    summary["wall_time_s"] = time.perf_counter() - started
    return summary, rows


def _summary(cfg, base, population, check, rows, timings) -> dict[str, Any]:
    errors = [abs(r["relative_error"]) for r in check if math.isfinite(r["relative_error"])]
    widths = population.width_ln[np.isfinite(population.width_ln)]
    return {
        "name": cfg.name,
        "experiment": base.name,
        "experiment_set": list(cfg.experiment_set),
        "test": "paired one-sided t-test on per-subject ln thresholds, smoother - raw",
        "alpha": cfg.alpha,
        "power_target": cfg.power_target,
        "paper_effect": PAPER_EFFECT,
        "population": {
            "mu_ln": population.mu_ln,
            "sigma_ln": population.sigma_ln,
            "mean_tau_raw_n_per_mm": float(np.nanmean(population.tau_raw_n_per_mm)),
            "width_ln_median": float(np.median(widths)),
            "width_ln_range": [float(widths.min()), float(widths.max())],
            "sigma_ln_measure": population.sigma_ln_measure,
            "exponent_median": {
                c: float(np.nanmedian(population.exponent[:, i]))
                for i, c in enumerate(population.conditions)
            },
            "lapse": cfg.lapse,
            "effect_sd_ln": cfg.effect_sd_ln,
            "testbed_true_midpoint_ratio": population.testbed_ratio,
        },
        "power_law_check": {
            "points": check,
            "max_abs_relative_error": max(errors, default=None),
        },
        "false_positive": false_positive_checks(rows, cfg.alpha),
        "smallest_study": smallest_studies(rows, cfg),
        "design_time_s": timings,
    }


def _z(value: float, se: float) -> float:
    """``value`` in standard errors; NaN where the error is 0 (every experiment alike)."""
    return value / se if se > 0 else math.nan
