"""A prior study's draws: planned (two Latin hypercubes, the simulations the draws
share, each draw's experiment loaded and checked) and run (each simulation once, every
draw of it re-analysed into one row of ``prior.csv``).

Sharing simulations. An unknown that only the analysis reads (the weighting curve, which
is applied to each trial's stored force series, ``experiment.protocol.reweighted``; the panel's
sensitivity spread, its psychometric function; the calibration) needs no new simulation.
The simulation-level unknowns are drawn ``simulations`` times (a Latin hypercube, so that a
discrete prior's shares are kept exactly), the analysis-level ones ``draws`` times (a
second Latin hypercube, independent of the first), and draw i re-analyses simulation
i mod ``simulations``. Each draw is thus a joint draw from the prior, with the
simulation-level unknowns represented by ``simulations`` points: the study reports how
much of the predictive spread lies between simulations and how its interval settles
with the number of draws, so that a reader can see whether either is too few.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.stats import qmc

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.outputs.progress import SessionTimes, overall
from mhi_mujoco.perception.noise_free import felt_ratio, true_midpoints
from mhi_mujoco.perception.thresholds import ANNOYED_AT_LOWEST, NEVER_ANNOYED, mean_sem
from mhi_mujoco.studies.executors import Executor
from mhi_mujoco.studies.experiment.protocol import (
    ExperimentCfg,
    analyse,
    detector_measure,
    fit_population_of,
    load_experiment,
    measure_trials,
    plan_trials,
    reweighted,
    stored_force,
    trial_scenario,
)
from mhi_mujoco.studies.prior.file import TOUCH_SPREAD_KEY, Prior, PriorStudyCfg
from mhi_mujoco.studies.sweep.file import plain_data

# The ranges a touch spread (``TOUCH_SPREAD_KEY``) shrinks towards their midpoints.
# The arm's stiffness, drawn log-uniformly, shrinks in its log.
TOUCH_RANGES = (
    "panel.hand_mass_kg",
    "panel.arm_stiffness_n_per_m",
    "panel.arm_damping_n_s_per_m",
    "panel.approach_speed_m_per_s",
    "panel.press_force_n",
    "panel.slide_speed_m_per_s",
)
_LOG_RANGES = frozenset({"panel.arm_stiffness_n_per_m"})


def unit_samples(count: int, dimensions: int, sampling: str, seed: Sequence[int]) -> np.ndarray:
    """``count`` points in [0, 1)^dimensions: a Latin hypercube or independent uniforms,
    (count, dimensions)."""
    rng = np.random.default_rng(list(seed))
    if dimensions == 0:
        return np.zeros((count, 0))
    if sampling == "latin_hypercube":
        return qmc.LatinHypercube(d=dimensions, rng=rng).random(count)
    return rng.random((count, dimensions))


@dataclasses.dataclass(frozen=True)
class Draw:
    """One joint draw: its simulation, what each prior gave, and its experiment."""

    index: int
    simulation: int
    values: dict[str, Any]  # prior name -> drawn value (a choice: its label)
    cfg: ExperimentCfg


def _base_value(data: dict[str, Any], key: str) -> Any:
    entry: Any = data
    for part in key.split("."):
        entry = entry[part]
    return entry


def _pairs(prior: Prior, u: float, base: dict[str, Any]) -> tuple[list[tuple[str, Any]], Any]:
    """The overrides a prior's draw ``u`` gives, and the value to report."""
    value = prior.value(u)
    if prior.distribution == "choice":
        index = int(value)  # a choice's value is its index
        return [(k, plain_data(v)) for k, v in prior.options[index]], prior.labels[index]
    if prior.scale:
        current = _base_value(base, prior.key)
        scaled = (
            [x * value for x in current] if isinstance(current, list | tuple) else current * value
        )
        return [(prior.key, scaled)], value
    return [(prior.key, value)], value


def shrink_range(
    interval: Sequence[float], factor: float, log: bool = False
) -> tuple[float, float]:
    """A range shrunk towards its midpoint by ``factor`` (0: the midpoint twice; 1: as
    it is); ``log``: towards its geometric midpoint, in the logarithm."""
    a, b = (math.log(x) for x in interval) if log else (float(x) for x in interval)
    mid = 0.5 * (a + b)
    low, high = mid + factor * (a - mid), mid + factor * (b - mid)
    return (math.exp(low), math.exp(high)) if log else (low, high)


def touch_spread_pairs(
    factor: float, pairs: Sequence[tuple[str, Any]], base: dict[str, Any]
) -> list[tuple[str, Any]]:
    """``pairs`` with each of the panel's hand and touch ranges (``TOUCH_RANGES``, as the
    other priors left them, else the base experiment's) shrunk by ``factor``."""
    current = dict(pairs)
    for key in TOUCH_RANGES:
        interval = current.get(key, _base_value(base, key))
        current[key] = list(shrink_range(interval, factor, key in _LOG_RANGES))
    return list(current.items())


def plan_prior_study(
    study: PriorStudyCfg, overrides: Sequence[str] = ()
) -> tuple[list[ExperimentCfg], list[Draw]]:
    """The simulated experiments and every draw, each loaded and checked before anything
    runs.

    Args:
      study: the study.
      overrides: ``--set`` strings applied to every experiment (before each draw's own).

    Returns:
      One configuration per simulation, and the draws (draw i re-analyses simulation
      i mod ``study.simulations``).
    """
    from mhi_mujoco.studies.experiment.protocol import resolved_dict

    sim_priors = [p for p in study.priors if p.level == "simulation"]
    analysis_priors = [p for p in study.priors if p.level == "analysis"]
    u_sim = unit_samples(study.simulations, len(sim_priors), study.sampling, (study.seed, 1))
    u_an = unit_samples(study.draws, len(analysis_priors), study.sampling, (study.seed, 2))

    def load(pairs: list[tuple[str, Any]], what: str) -> ExperimentCfg:
        experiment = dict(pairs).get("experiment", study.experiment)
        rest = [(k, v) for k, v in pairs if k != "experiment"]
        try:
            return load_experiment(str(experiment), overrides, rest, "[[prior]] ")
        except ScenarioError as error:
            raise ScenarioError(f"{what}: {error}") from None

    # A scaled prior scales the value of the experiment the draw's protocol chose.
    protocol = next((p for p in sim_priors if p.key == "experiment"), None)
    sims: list[tuple[list[tuple[str, Any]], dict[str, Any]]] = []
    for j in range(study.simulations):
        pairs: list[tuple[str, Any]] = []
        values: dict[str, Any] = {}
        if protocol is not None:
            chosen, label = _pairs(protocol, u_sim[j, sim_priors.index(protocol)], {})
            pairs += chosen
            values[protocol.name] = label
        base = resolved_dict(load(pairs, f"simulation {j}"))
        base_data = {
            "panel": base["panel"],
            "annoyance": base["annoyance"],
            "scenario": base["scenario"],
            "protocol": base["protocol"],
        }
        spread = None
        for d, prior in enumerate(sim_priors):
            if prior is protocol:
                continue
            chosen, label = _pairs(prior, u_sim[j, d], base_data)
            if prior.key == TOUCH_SPREAD_KEY:
                spread = label  # applied once every other range is drawn
            else:
                pairs += chosen
            values[prior.name] = label
        if spread is not None:
            pairs = touch_spread_pairs(spread, pairs, base_data)
        sims.append((pairs, values))
    sim_cfgs = [load(pairs, f"simulation {j}") for j, (pairs, _) in enumerate(sims)]
    for cfg in sim_cfgs:
        if not {"raw", "smoother"} <= set(cfg.protocol.conditions):
            raise ScenarioError(
                f"protocol.conditions = {list(cfg.protocol.conditions)!r} ({cfg.name}): a prior "
                "study predicts the smoother / raw ratio; the conditions must include raw "
                "and smoother"
            )

    draws = []
    for i in range(study.draws):
        j = i % study.simulations
        pairs, values = list(sims[j][0]), dict(sims[j][1])
        base = resolved_dict(sim_cfgs[j])
        for d, prior in enumerate(analysis_priors):
            chosen, label = _pairs(prior, u_an[i, d], base)
            pairs += chosen
            values[prior.name] = label
        draws.append(Draw(i, j, values, load(pairs, f"draw {i}")))
    return sim_cfgs, draws


def simulated_trials(sim_cfgs: Sequence[ExperimentCfg]) -> int:
    """Trials the study simulates."""
    return sum(
        c.protocol.subjects * c.protocol.stiffness_count * len(c.protocol.conditions)
        for c in sim_cfgs
    )


@dataclasses.dataclass(frozen=True)
class PriorStudyResult:
    study: PriorStudyCfg
    draws: list[Draw]
    rows: list[dict[str, Any]]  # one per draw (prior.csv)
    simulations: int
    simulated_trials: int
    wall_time_s: float  # simulating and analysing, all of it


def _rule(rows: list) -> tuple[float, float, int, int]:
    """Mean, s.e.m. and the counts censored below and above of one condition's rule
    thresholds."""
    mean, sem, _ = mean_sem([r.value for r in rows])
    below = sum(ANNOYED_AT_LOWEST in r.cases for r in rows)
    above = sum(NEVER_ANNOYED in r.cases for r in rows)
    return mean, sem, below, above


def draw_row(draw: Draw, result) -> dict[str, Any]:
    """One line of ``prior.csv``: what the draw was and what its experiment gave."""
    cfg = result.cfg
    grid = cfg.protocol.stiffness_grid()
    row: dict[str, Any] = {
        "draw": draw.index,
        "simulation": draw.simulation,
        "experiment": cfg.name,
        **draw.values,
    }
    raw = _rule(result.thresholds["raw"])
    smoother = _rule(result.thresholds["smoother"])
    row |= {
        "raw_mean": raw[0],
        "raw_sem": raw[1],
        "smoother_mean": smoother[0],
        "smoother_sem": smoother[1],
        "ratio": smoother[0] / raw[0] if raw[0] else math.nan,
        "raw_censored_below": raw[2],
        "smoother_censored_above": smoother[3],
        "level_n": result.level_n,
    }
    population = fit_population_of(result)
    row |= {
        "population_ratio": population.ratio,
        "population_ratio_low": population.ratio_low,
        "population_ratio_high": population.ratio_high,
        "population_raw_mean": population.mean_n_per_mm[0],
        "population_smoother_mean": population.mean_n_per_mm[1],
        "population_lapse": population.lapse,
    }
    measure = detector_measure(result.measures, cfg.annoyance.measure)
    felt = felt_ratio(result.trials, measure, len(result.subjects), len(grid))
    sensitivity = np.array([s.sensitivity for s in result.subjects])
    truth = true_midpoints(
        result.trials, measure, result.level_n, sensitivity, grid, ("raw", "smoother")
    )
    row["felt_ratio"] = felt["median"] if felt["median"] is not None else math.nan
    row["true_ratio"] = truth["ratio"] if truth["ratio"] is not None else math.nan
    row["failed_trials"] = len(result.measures.failures)
    return row


def run_prior_study(
    study: PriorStudyCfg,
    overrides: Sequence[str] = (),
    *,
    nthread: int = 0,
    progress: bool = False,
    on_step: Callable[[str], None] | None = None,
    executor: Executor | None = None,
    times: SessionTimes | None = None,
) -> PriorStudyResult:
    """Simulate each simulation once, analyse every draw of it, and collect the rows,
    under one overall bar of the study's trials (``outputs.progress``; its counts added
    to ``times``).

    The force series of one simulation are held while its draws are analysed (about
    15 MB for 1,200 trials of 3 s), then dropped.
    """
    started = time.perf_counter()
    sim_cfgs, draws = plan_prior_study(study, overrides)
    rows: dict[int, dict[str, Any]] = {}
    total = simulated_trials(sim_cfgs)
    with overall(total, study.name, progress=progress, times=times) as bar:

        def say(line: str) -> None:
            if on_step is not None:
                with bar.aside():
                    on_step(line)

        for j, sim_cfg in enumerate(sim_cfgs):
            say(f"simulation {j + 1} of {len(sim_cfgs)}: {sim_cfg.name}")
            subjects, trials = plan_trials(sim_cfg)
            by_index = {s.index: s for s in subjects}
            scenarios = [trial_scenario(sim_cfg, by_index[t.subject], t) for t in trials]
            measures = measure_trials(
                sim_cfg,
                scenarios,
                nthread=nthread,
                progress=progress,
                keep_force=range(len(trials)),
                executor=executor,
                on_chunk=bar.counter(),
            )
            force = stored_force(measures)  # once: every draw of the simulation re-weights it
            for draw in draws[j :: study.simulations]:
                measured = reweighted(measures, draw.cfg.annoyance, force)
                result = analyse(draw.cfg, trials, measured, other_detectors=False)
                rows[draw.index] = draw_row(draw, result)
            say(f"  {len(rows)} of {len(draws)} draws analysed")
    ordered = [rows[i] for i in range(len(draws))]
    return PriorStudyResult(
        study,
        draws,
        ordered,
        len(sim_cfgs),
        simulated_trials(sim_cfgs),
        time.perf_counter() - started,
    )
