"""The paper's perceptual experiment (its Table 2), as a batched simulation.

Protocol (section 4 of the paper): 30 wall stiffnesses evenly spaced from 0.3 to
1.5 N/mm, each shown for 3 s with and without smoothing, in random order, to 20 subjects
who report any annoying effect; a subject's threshold is the largest stiffness that did
not annoy. Here the subjects are a synthetic panel (``panel``), the report comes from a
vibrotactile detector (``annoyance``) whose one constant is fitted on the raw condition,
and all trials run as one ``mujoco.batch`` batch (or a few large chunks).

Each trial: the subject's hand starts 1 cm from an oblique wall, touches it, presses to
its own force and walks along the wall for the rest of the 3 s, so that the platform
moves under the contact. A subject's raw and smoothed trials at one stiffness share the
seed: the same touch, rendered two ways.

The calibration aims the raw condition's mean of rule thresholds at the paper's 0.525 N/mm
(the estimand the paper's number is; ``annoyance.calibrate_estimator``). The reports are
then read by the paper's rule (``thresholds``), by an interval-censored fit, and by the
population psychometric model fitted to every report (``fit_population_of``,
``population``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file, set_key
from mhi_mujoco.core.validation import (
    Choice,
    Positive,
    Range,
    check_fields,
    finite_or_none,
    require_range,
)
from mhi_mujoco.estimators.registry import require_registered
from mhi_mujoco.loop.engine import build_loop
from mhi_mujoco.loop.scenario import Scenario, build_config, scenario_from_dict
from mhi_mujoco.outputs.checkpoint import read_chunk, write_chunk
from mhi_mujoco.perception.annoyance import (
    AnnoyanceCfg,
    felt_vibration,
    report_probability,
    report_quantile,
)
from mhi_mujoco.perception.detectors import DETECTORS, DetectorInput, detect
from mhi_mujoco.perception.panel import PanelCfg, Subject, draw_panel
from mhi_mujoco.perception.population import PopulationFit, fit_population
from mhi_mujoco.perception.thresholds import (
    FAILED_TRIAL,
    PRIMARY_DISTRIBUTION,
    THRESHOLD_RULES,
    Threshold,
    below_grid,
    fit_tolerances,
    mean_sem,
    stiffness_threshold,
    threshold_index,
    threshold_interval,
)
from mhi_mujoco.physics.failures import Failure
from mhi_mujoco.physics.model import scenario_model
from mhi_mujoco.studies.executors import Executor, LocalExecutor

# Table 2 of the paper: mean ± standard error over 20 subjects [N/mm].
PAPER_TABLE_2 = {"raw": (0.525, 0.008), "smoother": (0.863, 0.010)}


@dataclasses.dataclass(frozen=True, kw_only=True)
class ProtocolCfg:
    """What is shown to whom.

    Attributes:
      stiffness_min_n_per_mm, stiffness_max_n_per_mm, stiffness_count: the evenly
        spaced stiffness grid [N/mm].
      trial_s: duration of one presentation [s].
      conditions: the estimators compared (any registered ones; the detector is fitted
        on ``raw`` only).
      subjects: size of the panel.
      seed: seeds the panel, the presentation orders and every trial.
      recorded_subjects: subjects whose trials go into the recording.
      chunk_trials: trials per batch (the whole experiment in one batch by default).
      threshold_rule: how a subject's reports make its threshold
        (``thresholds.THRESHOLD_RULES``): ``first_report``, the paper's procedure (the
        stiffness below the first annoying one) or ``largest_unreported``, its sentence
        read literally; the calibration aims the chosen rule's mean.
      panels: panels re-drawn for the predictive distribution of every headline number
        (``predictive``; 0: none).
    """

    stiffness_min_n_per_mm: Annotated[float, Range(1e-3, 100)] = 0.3
    stiffness_max_n_per_mm: float = 1.5
    stiffness_count: int = 30
    trial_s: Annotated[float, Positive(), Range(1e-3, 600.0)] = 3.0
    conditions: tuple[str, ...] = ("raw", "smoother")
    subjects: int = 20
    seed: int = 0
    recorded_subjects: int = 2
    chunk_trials: int = 1200
    threshold_rule: Annotated[str, Choice(THRESHOLD_RULES)] = "first_report"
    panels: Annotated[int, Range(0, 100_000)] = 200

    def __post_init__(self) -> None:
        check_fields(self, "protocol.")
        require_range(
            "protocol.stiffness_max_n_per_mm",
            self.stiffness_max_n_per_mm,
            self.stiffness_min_n_per_mm,
            100,
        )
        if self.stiffness_count < 1:
            raise ScenarioError(
                f"protocol.stiffness_count = {self.stiffness_count}: the stiffness grid is "
                "empty; give at least 1 value"
            )
        if self.stiffness_count > 1 and self.stiffness_max_n_per_mm == self.stiffness_min_n_per_mm:
            raise ScenarioError(
                "protocol.stiffness_max_n_per_mm must exceed the minimum when stiffness_count > 1"
            )
        if not self.conditions:
            raise ScenarioError("protocol.conditions = []: give at least one estimator")
        for name in self.conditions:
            require_registered("protocol.conditions", name)
        if len(set(self.conditions)) != len(self.conditions):
            raise ScenarioError("protocol.conditions: each estimator may appear once")
        if not 1 <= self.subjects <= 10_000:
            raise ScenarioError(
                f"protocol.subjects = {self.subjects}: need at least 1 subject (at most 10000)"
            )
        if self.stiffness_count > 10_000:
            raise ScenarioError(f"protocol.stiffness_count = {self.stiffness_count}: at most 10000")
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"protocol.seed = {self.seed}: must be in [0, 2**63)")
        if not 0 <= self.recorded_subjects <= self.subjects:
            raise ScenarioError(
                f"protocol.recorded_subjects = {self.recorded_subjects}: "
                f"must be in [0, {self.subjects}]"
            )
        if not 1 <= self.chunk_trials <= 100_000:
            raise ScenarioError(
                f"protocol.chunk_trials = {self.chunk_trials}: must be in [1, 100000]"
            )

    def stiffness_grid(self) -> np.ndarray:
        """The stiffness values, ascending [N/mm]."""
        return np.linspace(
            self.stiffness_min_n_per_mm, self.stiffness_max_n_per_mm, self.stiffness_count
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExperimentCfg:
    """An experiment file: its protocol, panel, detector and the trials' base scenario
    (``source``: the file it was read from, not a TOML key)."""

    name: str = "experiment"
    description: str = ""
    protocol: ProtocolCfg = dataclasses.field(default_factory=ProtocolCfg)
    panel: PanelCfg = dataclasses.field(default_factory=PanelCfg)
    annoyance: AnnoyanceCfg = dataclasses.field(default_factory=AnnoyanceCfg)
    scenario: Scenario = dataclasses.field(default_factory=Scenario)
    source: Path | None = dataclasses.field(default=None, compare=False)


def load_experiment(
    name_or_path: str,
    overrides: Sequence[str] = (),
    pairs: Sequence[tuple[str, Any]] = (),
    where: str = "",
) -> ExperimentCfg:
    """Read and validate an experiment file.

    Args:
      name_or_path: a bundled experiment's name or a file.
      overrides: ``--set`` strings, as for scenarios (``protocol.subjects=3``).
      pairs: more overrides as (dotted key, plain value), applied after them.
      where: what gave ``pairs``, for the messages.
    """
    path, data = read_file(name_or_path, "experiment", overrides)
    for key, value in pairs:
        set_key(data, key.split("."), copy.deepcopy(value), f"{where}{key}")
    if "source" in data:
        raise ScenarioError(f"{path}: unknown key 'source' (it is not an experiment key)")
    data.setdefault("name", path.stem)
    scenario_data = data.pop("scenario", {})
    if not isinstance(scenario_data, dict):
        raise ScenarioError(f"scenario = {scenario_data!r}: must be a table")
    scenario_data = {"name": data["name"], **scenario_data}
    try:
        scenario = scenario_from_dict(scenario_data, source_dir=path.resolve().parent)
    except ScenarioError as error:
        raise ScenarioError(f"in [scenario]: {error}") from None
    cfg = build_config(ExperimentCfg, data)
    # Rules across tables, checked here so that a bad file fails before the first trial.
    if cfg.annoyance.level_n == 0.0 and "raw" not in cfg.protocol.conditions:
        raise ScenarioError(
            f"annoyance.level_n = 0 asks for a fit on the raw condition, but "
            f"protocol.conditions = {list(cfg.protocol.conditions)!r} has no raw; add raw "
            "or give annoyance.level_n"
        )
    return dataclasses.replace(cfg, scenario=scenario, source=path.resolve())


@dataclasses.dataclass(frozen=True)
class Trial:
    """One presentation."""

    subject: int
    condition: str
    stiffness_index: int
    stiffness_n_per_mm: float
    order: int  # 1-based position in the subject's presentation sequence
    seed: int
    report_draw: float = 0.5  # the uniform draw u of the report: reported when u < p


def report_draw(seed: int, subject: int, condition: str, stiffness_index: int) -> float:
    """The report's uniform draw for one (subject, condition, stiffness): independent
    across conditions (the subject decides afresh), and the same whichever other
    conditions the protocol has."""
    key = [int(seed), 19, subject, zlib.crc32(condition.encode()), stiffness_index]
    return float(np.random.default_rng(key).random())


def plan_trials(cfg: ExperimentCfg) -> tuple[list[Subject], list[Trial]]:
    """The panel and every trial, ordered by subject, then presentation order."""
    protocol = cfg.protocol
    subjects = draw_panel(cfg.panel, protocol.subjects, protocol.seed)
    grid = protocol.stiffness_grid()
    trials = []
    for subject in subjects:
        cells = [(c, j) for c in protocol.conditions for j in range(len(grid))]
        rng = np.random.default_rng([protocol.seed, 11, subject.index])
        for order, cell in enumerate(rng.permutation(len(cells)), start=1):
            condition, j = cells[cell]
            # One seed per (subject, stiffness): the same touch in every condition.
            seed = int(
                np.random.default_rng([protocol.seed, 13, subject.index, j]).integers(0, 2**62)
            )
            draw = report_draw(protocol.seed, subject.index, condition, j)
            trials.append(Trial(subject.index, condition, j, float(grid[j]), order, seed, draw))
    return subjects, trials


def trial_scenario(cfg: ExperimentCfg, subject: Subject, trial: Trial) -> Scenario:
    """The scenario of one trial: the base scenario with the subject and the stimulus."""
    base = cfg.scenario
    operator = dataclasses.replace(
        base.operator,
        hand_mass_kg=subject.hand_mass_kg,
        arm_stiffness_n_per_m=subject.arm_stiffness_n_per_m,
        arm_damping_n_s_per_m=subject.arm_damping_n_s_per_m,
        approach_speed_m_per_s=subject.approach_speed_m_per_s,
        press_force_n=subject.press_force_n,
        slide_speed_m_per_s=subject.slide_speed_m_per_s,
        variability=cfg.panel.trial_variability,
    )
    return dataclasses.replace(
        base,
        name=f"s{subject.index:02d}_{trial.condition}_k{trial.stiffness_index:02d}",
        duration_s=cfg.protocol.trial_s,
        seed=trial.seed,
        estimator=dataclasses.replace(base.estimator, name=trial.condition),
        wall=dataclasses.replace(base.wall, stiffness_n_per_mm=trial.stiffness_n_per_mm),
        operator=operator,
    )


def measured_detectors(cfg: ExperimentCfg) -> tuple[str, ...]:
    """The detectors an experiment's chunks measure: every built-in (the others are
    compared with the chosen one), and the chosen one if it is a plug-in."""
    builtin = DETECTORS.builtin()
    chosen = cfg.annoyance.measure
    return builtin if chosen in builtin else (*builtin, chosen)


@dataclasses.dataclass(frozen=True)
class ChunkPayload:
    """One chunk of an experiment, as a chunk function receives it (picklable)."""

    cfg: ExperimentCfg
    scenarios: tuple[Scenario, ...]
    start: int  # index of the chunk's first trial in the experiment
    keep: frozenset[int]  # trials whose force series are kept
    period: float
    progress: bool
    measure_floor: bool


def experiment_chunk(payload: ChunkPayload, nthread: int, shared: dict | None = None) -> dict:
    """The chunk function of an experiment (see ``executors``): simulate one chunk and
    reduce it to its per-trial measures."""
    p = payload
    model = None if shared is None else shared.get("model")
    return _run_chunk(
        p.cfg, p.scenarios, p.start, set(p.keep), p.period, nthread, p.progress,
        p.measure_floor, model,
    )  # fmt: skip


def _run_chunk(
    cfg: ExperimentCfg,
    scenarios: Sequence[Scenario],
    start: int,
    keep: set[int],
    period: float,
    nthread: int,
    progress: bool,
    measure_floor: bool,
    model=None,
) -> dict:
    """Simulate one chunk and reduce it to its per-trial measures.

    The batch holds the chunk's trials grouped by condition (so that each estimator
    sees a consecutive slice of the batch, with no per-tick gathering); the measures come
    back in the chunk's own order.
    """
    key = {c: i for i, c in enumerate(cfg.protocol.conditions)}
    order = np.argsort([key[s.estimator.name] for s in scenarios], kind="stable")
    loop = build_loop([scenarios[i] for i in order], nthread=nthread, model=model)
    started = time.perf_counter()
    trace = loop.run(progress=progress, keep=("force",))
    assert trace.force is not None  # kept
    wall = time.perf_counter() - started
    floor = loop.run_floor() if measure_floor else 0.0
    inverse = np.argsort(order)
    force_n = np.linalg.norm(trace.force, axis=2)[inverse]
    force = trace.force[inverse]
    failures = [
        dataclasses.replace(f, trial=int(order[f.trial]) + start)
        for f in sorted(trace.failures, key=lambda f: order[f.trial])
    ]
    failed = np.zeros(len(force_n), dtype=bool)
    failed[[int(order[f.trial]) for f in trace.failures]] = True
    detected = {
        name: detect(
            name,
            DetectorInput(force_n, force, period, cfg.annoyance, cfg.annoyance.parsed_params(name)),
            failed,
        )
        for name in measured_detectors(cfg)
    }
    return {
        "detected": detected,
        "max": force_n.max(axis=1),
        "kept": {
            t: force_n[t - start].astype(np.float32)
            for t in keep & set(range(start, start + len(force_n)))
        },
        "failures": failures,
        "wall_s": wall,
        "floor_s": floor,
    }


def _save_chunk(folder: Path, number: int, done: dict) -> None:
    """Keep a finished chunk in the checkpoint (``outputs.checkpoint``)."""
    arrays = {f"detected_{k}": v for k, v in done["detected"].items()} | {"max": done["max"]}
    arrays |= {f"kept_{t}": v for t, v in done["kept"].items()}
    meta = {
        "failures": [f.to_dict() for f in done["failures"]],
        "wall_s": done["wall_s"],
        "floor_s": done["floor_s"],
    }
    write_chunk(folder, number, meta, arrays)


def _load_chunk(folder: Path, number: int) -> dict | None:
    """A chunk :func:`_save_chunk` kept, or None."""
    stored = read_chunk(folder, number)
    if stored is None:
        return None
    meta, arrays = stored
    done: dict[str, Any] = {"max": arrays["max"]}
    done["detected"] = {
        k.removeprefix("detected_"): v for k, v in arrays.items() if k.startswith("detected_")
    }
    done["kept"] = {
        int(k.removeprefix("kept_")): v for k, v in arrays.items() if k.startswith("kept_")
    }
    done["failures"] = [Failure(**f) for f in meta["failures"]]
    done["wall_s"], done["floor_s"] = meta["wall_s"], meta["floor_s"]
    return done


@dataclasses.dataclass(frozen=True)
class TrialMeasures:
    """Per-trial measures of a whole experiment, (ntrials,) each.

    Attributes:
      detected: each measured detector's measure, by name (``measured_detectors``).
      force_max_n: the largest force of each trial [N].
    """

    detected: dict[str, np.ndarray]
    force_max_n: np.ndarray
    force_n: dict[int, np.ndarray]  # |F| per tick (T,), float32, of the recorded trials only
    period_s: float
    wall_time_s: float
    floor_wall_time_s: float | None
    failures: list[Failure]  # trials that diverged (their measures are NaN)

    @property
    def felt_vibration_n(self) -> np.ndarray:
        """The ``felt`` detector's measure [N, 250 Hz-equivalent]."""
        return self.detected["felt"]

    @property
    def vibration_rms_n(self) -> np.ndarray:
        """The ``flat_band_20_500hz`` detector's measure [N rms]."""
        return self.detected["flat_band_20_500hz"]

    @property
    def vibration_above_100hz_rms_n(self) -> np.ndarray:
        """The ``above_100hz`` detector's measure [N rms]."""
        return self.detected["above_100hz"]

    @property
    def force_jump_max_n(self) -> np.ndarray:
        """The ``force_step`` detector's measure [N]."""
        return self.detected["force_step"]


def measure_trials(
    cfg: ExperimentCfg,
    scenarios: Sequence[Scenario],
    *,
    nthread: int = 0,
    progress: bool = False,
    measure_floor: bool = False,
    on_chunk=None,
    keep_force: Sequence[int] = (),
    checkpoint: Path | None = None,
    executor: Executor | None = None,
) -> TrialMeasures:
    """Simulate every trial, in chunks, reducing each chunk to per-trial measures.

    Memory is bounded by the chunk, not the experiment: a chunk's traces are dropped once
    reduced, and only the force series of the trials in ``keep_force`` are kept (for the
    recording). With a ``checkpoint`` folder, each finished chunk is saved there
    (``outputs.checkpoint``: an ``.npz`` written atomically) as it arrives, and a chunk
    already saved is loaded instead of run, so an interrupted experiment continues where
    it stopped, to the same numbers.

    Args:
      cfg: the experiment.
      scenarios: one per trial.
      nthread: batch threads of the local executor (0: all cores).
      progress: progress bars on stderr (local executor only).
      measure_floor: also time the same batches stepped with frozen controls.
      on_chunk: called with (trials done, trials in all) after each chunk.
      keep_force: trials whose force series are kept.
      checkpoint: folder for the finished chunks, or None.
      executor: where the chunks run (None: here, with ``nthread`` threads); the numbers
        do not depend on it.
    """
    executor = executor if executor is not None else LocalExecutor(nthread=nthread)
    chunk = cfg.protocol.chunk_trials
    period = cfg.scenario.timing.haptic_period_s
    keep = set(keep_force)
    starts = list(range(0, len(scenarios), chunk))
    done: dict[int, dict] = {}

    todo = []
    for number in range(len(starts)):
        kept = None if checkpoint is None else _load_chunk(checkpoint, number)
        if kept is not None:
            done[number] = kept
        else:
            todo.append(number)
    payloads = [
        ChunkPayload(
            cfg=cfg,
            scenarios=tuple(scenarios[starts[n] : starts[n] + chunk]),
            start=starts[n],
            keep=frozenset(keep & set(range(starts[n], starts[n] + chunk))),
            period=period,
            progress=progress and executor.name == "local",
            measure_floor=measure_floor,
        )
        for n in todo
    ]

    def finished(index: int, result: dict) -> None:
        number = todo[index]
        if checkpoint is not None:
            _save_chunk(checkpoint, number, result)
        done[number] = result
        if on_chunk is not None:
            count = sum(len(done[n]["max"]) for n in done)
            on_chunk(count, len(scenarios))

    if done and on_chunk is not None:
        on_chunk(sum(len(d["max"]) for d in done.values()), len(scenarios))
    model = scenario_model(cfg.scenario)
    executor.run(experiment_chunk, payloads, finished, shared={"model": model})

    return _joined(cfg, [done[n] for n in range(len(starts))], period, measure_floor)


def _joined(cfg: ExperimentCfg, ordered: list[dict], period: float, floor: bool) -> TrialMeasures:
    """The chunks' measures, in trial order, as one :class:`TrialMeasures`."""
    names = measured_detectors(cfg)
    detected = {k: np.concatenate([d["detected"][k] for d in ordered]) for k in names}
    kept: dict[int, np.ndarray] = {}
    for d in ordered:
        kept.update(d["kept"])
    return TrialMeasures(
        detected=detected,
        force_max_n=np.concatenate([d["max"] for d in ordered]),
        force_n=kept,
        period_s=period,
        wall_time_s=sum(d["wall_s"] for d in ordered),
        floor_wall_time_s=sum(d["floor_s"] for d in ordered) if floor else None,
        failures=[f for d in ordered for f in d["failures"]],
    )


def subject_thresholds(
    trials: Sequence[Trial],
    reports: np.ndarray,
    grid: np.ndarray,
    condition: str,
    nsubjects: int,
    rule: str = "first_report",
) -> list:
    """Threshold of every subject in one condition, from the per-trial reports, by
    ``rule`` (``protocol.threshold_rule``).

    ``reports`` holds 1 (annoyed), 0 (not) or -1 (the trial failed: no report). A subject
    with a failed trial in the condition has no threshold there (NaN, case
    ``failed_trial``): the failed stiffness might have been the first annoying one.
    """
    table = np.zeros((nsubjects, len(grid)), dtype=np.int8)
    for trial, report in zip(trials, reports, strict=True):
        if trial.condition == condition:
            table[trial.subject, trial.stiffness_index] = report
    return [
        Threshold(math.nan, (FAILED_TRIAL,))
        if (row < 0).any()
        else stiffness_threshold(grid, row > 0, rule)
        for row in table
    ]


def report_quantiles(cfg: ExperimentCfg, trials: Sequence[Trial]) -> np.ndarray:
    """Per trial, the measure relative to the subject's level above which its draw makes a
    report (``annoyance.report_quantile``; 1 for every trial under the ``step`` function)."""
    draws = np.array([t.report_draw for t in trials])
    return report_quantile(draws, cfg.panel.psychometric, cfg.panel.psychometric_width_db)


def _reports(
    measure: np.ndarray,
    level: float,
    sensitivity: np.ndarray,
    failures: Sequence[Failure],
    quantile: np.ndarray | None = None,
) -> np.ndarray:
    """1 (annoyed) or 0 per trial, and -1 for the trials that failed.

    A trial is reported when its measure exceeds the subject's level (``level`` times its
    ``sensitivity``) times its ``quantile`` (see ``report_quantiles``; None: the step
    function, 1 everywhere).
    """
    q = 1.0 if quantile is None else quantile
    reports = (measure > level * sensitivity * q).astype(np.int8)
    reports[[f.trial for f in failures]] = -1
    return reports


def raw_mean_threshold(
    trials: Sequence[Trial],
    reports: np.ndarray,
    grid: np.ndarray,
    nsubjects: int,
    estimator: str,
    rule: str = "first_report",
) -> float:
    """The raw condition's mean threshold by ``estimator``: ``"rule"`` (the mean of the
    paper's rule, the edges imputed) or ``"mle"`` (the interval-censored maximum
    likelihood mean, ``PRIMARY_DISTRIBUTION``; where its likelihood has no maximum, the
    rule's mean stands in). NaN (``rule``) where no subject has a threshold."""
    rows = subject_thresholds(trials, reports, grid, "raw", nsubjects, rule)
    return _mean_threshold(rows, grid, estimator)


def _mean_threshold(rows: Sequence[Threshold], grid: np.ndarray, estimator: str) -> float:
    values = [r.value for r in rows]
    rule = float(np.nanmean(values)) if np.isfinite(values).any() else math.nan
    if estimator == "rule" or not math.isfinite(rule):
        return rule
    intervals = [threshold_interval(r, grid) for r in rows]
    fit = fit_tolerances(intervals, PRIMARY_DISTRIBUTION, standard_error=False)
    return fit.mean if math.isfinite(fit.mean) else rule


def fit_level(
    trials: Sequence[Trial],
    measure: np.ndarray,
    sensitivity: np.ndarray,
    grid: np.ndarray,
    nsubjects: int,
    target_n_per_mm: float,
    failures: Sequence[Failure] = (),
    *,
    quantile: np.ndarray | None = None,
    estimator: str = "rule",
    tie: str = "lowest",
    rule: str = "first_report",
) -> float:
    """The annoyance level whose raw-condition mean threshold is nearest the target.

    Only raw trials are looked at. Thresholds rise in steps with the level, so the
    candidates are the levels at which some raw trial changes its report (its measure
    over its subject's sensitivity and report quantile); among equally near ones the
    smallest is kept, and of the plateau of levels that give its raw mean (they differ in
    raw reports that do not move it) ``tie`` picks one (``plateau_level``): the raw
    condition cannot tell them apart, but the prediction for the others depends on it.
    The mean is ``raw_mean_threshold``'s by ``estimator``. For ``"rule"`` every candidate
    is tried (subjects annoyed already at the lowest stiffness count as the rule enters
    them, one grid step below it). For ``"mle"``, whose every evaluation is a fit, a
    bisection finds where the mean crosses the target, and the nearest of the three
    candidates either side of the crossing is taken. Each subject's interval can only
    move up as the level rises, but the fitted mean need not follow everywhere (a
    log-normal's mean exp(μ + σ²/2) can fall when a low interval moves up and narrows
    the spread), so another crossing
    elsewhere may be as near: the fit is near the target, not necessarily the nearest.
    """
    q = np.ones(len(trials)) if quantile is None else np.asarray(quantile, dtype=float)
    critical = _critical_levels(trials, measure, sensitivity, q)
    candidates = np.concatenate([[critical[0] * 0.5], critical * (1 + 1e-9)])
    known: dict[tuple, float] = {}  # the mean by the subjects' thresholds: a fit is slow
    if estimator == "rule":  # every candidate at once (``rule_means``)
        per_trial = measure / (sensitivity * q)
        means = rule_means(trials, per_trial, failures, grid, candidates, rule, nsubjects)
        finite = np.where(np.isfinite(means), means, math.inf)
        by_level = dict(zip(candidates.tolist(), finite.tolist(), strict=True))

    def mean(level: float) -> float:
        if estimator == "rule":
            return by_level[float(level)]
        reports = _reports(measure, level, sensitivity, failures, q)
        rows = subject_thresholds(trials, reports, grid, "raw", nsubjects, rule)
        key = tuple(rows)
        if key not in known:
            value = _mean_threshold(rows, grid, estimator)
            known[key] = value if math.isfinite(value) else math.inf
        return known[key]

    if estimator == "rule":
        indices = range(len(candidates))
    else:
        low = _first_reaching(mean, candidates, target_n_per_mm)
        indices = range(max(low - 3, 0), min(low + 4, len(candidates)))
    best, best_gap = indices[0], math.inf
    for index in indices:
        gap = abs(mean(candidates[index]) - target_n_per_mm)
        if gap < best_gap - 1e-12:
            best, best_gap = index, gap
    # The plateau: the levels whose raw mean is the same (the raw reports cannot tell
    # them apart), from candidate ``first`` to ``last``; which of them is taken is ``tie``.
    first, last = best, best
    while first > 0 and mean(candidates[first - 1]) == mean(candidates[best]):
        first -= 1
    while last + 1 < len(candidates) and mean(candidates[last + 1]) == mean(candidates[best]):
        last += 1
    return plateau_level(critical, first, last, tie)


def rule_means(
    trials: Sequence[Trial],
    critical: np.ndarray,
    failures: Sequence[Failure],
    grid: np.ndarray,
    levels: np.ndarray,
    rule: str,
    nsubjects: int | None = None,
) -> np.ndarray:
    """The raw condition's mean rule threshold at each of ``levels`` at once: what
    ``raw_mean_threshold(..., "rule")`` gives for the reports at each level.

    ``critical``: per trial, the level below which it is reported (its measure over its
    subject's sensitivity and report quantile). A subject with a failed raw trial has no
    threshold; a cell the protocol did not show is not reported; NaN where no subject has
    a threshold. ``nsubjects``: the panel's size (None: the largest subject index + 1; a
    subject without raw trials is never annoyed, at the top of the grid).
    """
    subjects = 1 + max(t.subject for t in trials) if nsubjects is None else nsubjects
    table = np.full((subjects, len(grid)), -np.inf)  # never reported
    failed = np.zeros(subjects, dtype=bool)
    failed_trials = {f.trial for f in failures}
    for i, trial in enumerate(trials):
        if trial.condition == "raw":
            table[trial.subject, trial.stiffness_index] = critical[i]
            failed[trial.subject] |= i in failed_trials
    table = np.where(np.isnan(table), -np.inf, table)
    step = max(1, 4_000_000 // table.size)  # candidates per block: a few MB at a time
    means = np.full(len(levels), np.nan)
    for start in range(0, len(levels), step):
        block = np.asarray(levels[start : start + step], dtype=float)
        index = threshold_index(table[None] > block[:, None, None], rule)
        values = np.where(index >= 0, grid[index.clip(0)], below_grid(grid))
        values = values[:, ~failed]
        if values.shape[1]:
            means[start : start + step] = values.mean(axis=1)
    return means


def _critical_levels(
    trials: Sequence[Trial], measure: np.ndarray, sensitivity: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """The levels at which some raw trial changes its report, sorted, positive.

    Raises:
      ScenarioError: no raw condition, or no raw trial with anything to feel.
    """
    raw = np.array([t.condition == "raw" for t in trials])
    raw &= np.isfinite(measure)  # failed trials have no measure
    if not raw.any():
        raise ScenarioError(
            "annoyance.level_n = 0 asks for a fit on the raw condition, "
            "but protocol.conditions has no raw; give annoyance.level_n"
        )
    critical = np.unique(measure[raw] / (sensitivity[raw] * q[raw]))
    critical = critical[np.isfinite(critical) & (critical > 0)]
    if critical.size == 0:
        raise ScenarioError(
            "annoyance.level_n = 0 asks for a fit on the raw condition, but no raw trial "
            "had anything to feel (no steady contact); give annoyance.level_n"
        )
    return critical


def _first_reaching(mean, candidates: np.ndarray, target: float) -> int:
    """By bisection, the first candidate level whose raw mean reaches ``target`` (the
    last one if none does)."""
    low, high = 0, len(candidates) - 1
    if mean(candidates[high]) < target:
        low = high
    while low < high:
        middle = (low + high) // 2
        if mean(candidates[middle]) >= target:
            high = middle
        else:
            low = middle + 1
    return low


def plateau_level(critical: np.ndarray, first: int, last: int, tie: str) -> float:
    """A level on the plateau of candidates ``first`` to ``last`` (see ``fit_level``).

    Candidate i > 0 stands for the levels [critical[i − 1], critical[i]) (a trial is
    reported when its critical value exceeds the level), candidate 0 for [0, critical[0]),
    the last one for [critical[-1], ∞). ``tie``: ``"lowest"`` the plateau's lowest level,
    ``"highest"`` its highest, ``"middle"`` the geometric middle of the two (the lowest
    where the plateau is unbounded).
    """
    lower = critical[first - 1] if first > 0 else 0.0
    upper = critical[last] if last < len(critical) else math.inf
    lowest = lower * (1 + 1e-9) if first > 0 else critical[0] * 0.5
    if tie == "lowest" or not math.isfinite(upper) or lower == 0.0:
        if tie == "highest" and math.isfinite(upper):
            return float(upper * (1 - 1e-9))
        return float(lowest)
    if tie == "highest":
        return float(upper * (1 - 1e-9))
    return float(math.sqrt(lower * upper))


def detector_measure(measures: TrialMeasures, name: str) -> np.ndarray:
    """The per-trial measure of the detector ``annoyance.measure`` = ``name``."""
    return measures.detected[name]


@dataclasses.dataclass(frozen=True)
class ExperimentResult:
    cfg: ExperimentCfg
    subjects: list[Subject]
    trials: list[Trial]
    measures: TrialMeasures
    level_n: float
    level_fitted: bool
    reports: np.ndarray
    thresholds: dict[str, list]  # condition -> per-subject Threshold
    recorded_subjects: list[int]
    other_detectors: dict[str, dict[str, Any]]  # the same fit with other measures
    report_probability: np.ndarray  # p of each trial's report (NaN: failed)


def _detect(
    cfg: ExperimentCfg,
    trials: Sequence[Trial],
    measure: np.ndarray,
    sensitivity: np.ndarray,
    quantile: np.ndarray,
    failures: Sequence[Failure],
    nsubjects: int,
) -> tuple[float, bool, np.ndarray, dict[str, list]]:
    """Level (fitted or given), reports and per-subject thresholds for one measure."""
    grid = cfg.protocol.stiffness_grid()
    fitted = cfg.annoyance.level_n == 0.0
    level = (
        fit_level(
            trials,
            measure,
            sensitivity,
            grid,
            nsubjects,
            cfg.annoyance.calibrate_to_n_per_mm,
            failures,
            quantile=quantile,
            estimator=cfg.annoyance.calibrate_estimator,
            tie=cfg.annoyance.calibrate_tie,
            rule=cfg.protocol.threshold_rule,
        )
        if fitted
        else cfg.annoyance.level_n
    )
    reports = _reports(measure, level, sensitivity, failures, quantile)
    thresholds = {
        c: subject_thresholds(trials, reports, grid, c, nsubjects, cfg.protocol.threshold_rule)
        for c in cfg.protocol.conditions
    }
    return level, fitted, reports, thresholds


def _other_detectors(
    cfg: ExperimentCfg,
    trials: Sequence[Trial],
    measures: TrialMeasures,
    sensitivity: np.ndarray,
    quantile: np.ndarray,
    nsubjects: int,
    mle: bool = True,
) -> dict[str, dict[str, Any]]:
    """The same panel, reports and fit with each of the other built-in detectors (than
    ``annoyance.measure``), each fitted on raw: the rule's mean per condition
    and the ratio, and (``mle``) the interval-censored ratio."""
    out: dict[str, dict[str, Any]] = {}
    if "raw" not in cfg.protocol.conditions:
        return out
    # Each measure's level is fitted, even where the experiment gives its own (which is
    # in the units of its own measure).
    cfg = dataclasses.replace(cfg, annoyance=dataclasses.replace(cfg.annoyance, level_n=0.0))
    grid = cfg.protocol.stiffness_grid()
    for name in DETECTORS.builtin():
        if name == cfg.annoyance.measure:
            continue
        level, _, _, thresholds = _detect(
            cfg, trials, detector_measure(measures, name), sensitivity, quantile,
            measures.failures, nsubjects,
        )  # fmt: skip
        means, mles = {}, {}
        for condition, rows in thresholds.items():
            means[condition] = finite_or_none(mean_sem([r.value for r in rows])[0])
            if not mle:
                continue
            intervals = [threshold_interval(r, grid) for r in rows]
            fit = fit_tolerances(intervals, PRIMARY_DISTRIBUTION, standard_error=False)
            mles[condition] = finite_or_none(fit.mean)
        out[name] = {
            "level": level,
            "mean_n_per_mm": means,
            "ratio": _ratio(means),
            "mle_mean_n_per_mm": mles if mle else None,
            "ratio_mle": _ratio(mles) if mle else None,
        }
    return out


def _ratio(means: dict[str, float | None]) -> float | None:
    smoother, raw = means.get("smoother"), means.get("raw")
    return finite_or_none(smoother / raw) if smoother is not None and raw else None


def analyse(
    cfg: ExperimentCfg,
    trials: Sequence[Trial],
    measures: TrialMeasures,
    recorded: Sequence[int] = (),
    *,
    other_detectors: bool = True,
    subjects: Sequence[Subject] | None = None,
    other_mle: bool = True,
) -> ExperimentResult:
    """Detect, calibrate and threshold an experiment's simulated trials.

    Only the panel's sensitivities, the psychometric function and the detector's
    decision are used here, so the same ``measures`` can be analysed under other values
    of them (``panel.sensitivity_spread_db``, ``panel.psychometric*``,
    ``annoyance.level_n``, ``calibrate_*`` and ``measure``: the panel draws each subject's
    sensitivity after its touch, so those leave the touch, and the simulation, as they
    were). The felt measure's weighting curve (the other ``annoyance`` keys) is applied
    while simulating; ``reweighted`` applies another one to stored force series.
    ``other_detectors``: also fit the other measures (``other_detectors`` of the
    result; a study that only needs this measure skips them; ``other_mle``: with their
    interval-censored fits). ``subjects``: the panel
    (their sensitivities), None for the one ``protocol.seed`` draws (a re-drawn panel,
    ``predictive``, gives its own).
    """
    if subjects is None:
        subjects = draw_panel(cfg.panel, cfg.protocol.subjects, cfg.protocol.seed)
    subjects = list(subjects)
    by_index = {s.index: s for s in subjects}
    sensitivity = np.array([by_index[t.subject].sensitivity for t in trials])
    quantile = report_quantiles(cfg, trials)
    measure = detector_measure(measures, cfg.annoyance.measure)
    level, fitted, reports, thresholds = _detect(
        cfg, trials, measure, sensitivity, quantile, measures.failures, len(subjects)
    )
    probability = report_probability(
        measure, level * sensitivity, cfg.panel.psychometric, cfg.panel.psychometric_width_db
    )
    probability[[f.trial for f in measures.failures]] = np.nan
    others = (
        _other_detectors(cfg, trials, measures, sensitivity, quantile, len(subjects), other_mle)
        if other_detectors
        else {}
    )
    return ExperimentResult(
        cfg, subjects, list(trials), measures, level, fitted, reports, thresholds,
        list(recorded), others, probability,
    )  # fmt: skip


def stored_force(measures: TrialMeasures) -> np.ndarray:
    """The force series ``measures`` kept of every trial (``measure_trials(keep_force=...)``)
    as one (ntrials, T) array [N], failed trials' NaNs as 0."""
    n = len(measures.force_max_n)
    if set(measures.force_n) != set(range(n)):
        raise ValueError("reweighting needs the force series of every trial (keep_force)")
    return np.nan_to_num(np.stack([measures.force_n[i] for i in range(n)]).astype(float))


def reweighted(
    measures: TrialMeasures, annoyance: AnnoyanceCfg, force: np.ndarray | None = None
) -> TrialMeasures:
    """``measures`` with the felt measure recomputed under another weighting curve from
    the force series it kept, by the one law the simulation used
    (``annoyance.felt_vibration``); failed trials stay NaN. ``force``: those series,
    ``stored_force(measures)``, when several weightings are applied to one simulation."""
    force = stored_force(measures) if force is None else force
    felt = felt_vibration(force, measures.period_s, annoyance)
    felt[[f.trial for f in measures.failures]] = np.nan
    return dataclasses.replace(measures, detected={**measures.detected, "felt": felt})


def report_table(
    trials: Sequence[Trial],
    reports: np.ndarray,
    conditions: Sequence[str],
    nsubjects: int,
    nstiffness: int,
) -> np.ndarray:
    """Every report as a (subjects, conditions, stiffnesses) table: 1 annoyed, 0 not, -1
    no report (a failed trial, or a cell the protocol did not show)."""
    table = np.full((nsubjects, len(conditions), nstiffness), -1, dtype=np.int8)
    column = {c: i for i, c in enumerate(conditions)}
    for trial, report in zip(trials, reports, strict=True):
        if trial.condition in column:
            table[trial.subject, column[trial.condition], trial.stiffness_index] = report
    return table


def population_conditions(conditions: Sequence[str]) -> tuple[str, ...]:
    """The conditions the population model is fitted to: raw and smoother together (one
    bivariate fit, so that their ratio's error knows each subject is in both), else the
    first condition alone."""
    if {"raw", "smoother"} <= set(conditions):
        return ("raw", "smoother")
    return (conditions[0],)


def fit_population_of(result: ExperimentResult) -> PopulationFit:
    """The population psychometric model (``population.fit_population``) fitted to every
    report of ``population_conditions``."""
    conditions = population_conditions(result.cfg.protocol.conditions)
    grid = result.cfg.protocol.stiffness_grid()
    nsubjects = len(result.subjects)
    table = report_table(result.trials, result.reports, conditions, nsubjects, len(grid))
    return fit_population(table, grid, conditions=conditions)


def run_experiment(
    cfg: ExperimentCfg,
    *,
    nthread: int = 0,
    progress: bool = False,
    measure_floor: bool = False,
    on_chunk=None,
    checkpoint: Path | None = None,
    executor: Executor | None = None,
) -> ExperimentResult:
    """Plan, simulate, detect and threshold: the whole experiment.

    ``checkpoint``: a folder where finished chunks are kept (see ``measure_trials``);
    ``executor``: where the chunks run (None: here; see ``executors``).
    """
    subjects, trials = plan_trials(cfg)
    by_index = {s.index: s for s in subjects}
    scenarios = [trial_scenario(cfg, by_index[t.subject], t) for t in trials]
    recorded = representative_subjects(subjects, cfg.protocol.recorded_subjects)
    measures = measure_trials(
        cfg,
        scenarios,
        nthread=nthread,
        progress=progress,
        measure_floor=measure_floor,
        on_chunk=on_chunk,
        keep_force=[i for i, t in enumerate(trials) if t.subject in recorded],
        checkpoint=checkpoint,
        executor=executor,
    )
    return analyse(cfg, trials, measures, recorded)


def representative_subjects(subjects: Sequence[Subject], count: int) -> list[int]:
    """Subjects to record, chosen before anything runs: those whose sensitivity sits at
    evenly spaced ranks of the panel (for two: the first and second terciles)."""
    if count <= 0:
        return []
    order = np.argsort([s.sensitivity for s in subjects], kind="stable")
    if count >= len(order):
        return sorted(int(i) for i in order)
    picks = np.linspace(0, len(order) - 1, count + 2)[1:-1]
    return sorted({int(order[round(p)]) for p in picks})


def resolved_dict(cfg: ExperimentCfg) -> dict[str, Any]:
    """The whole resolved experiment as plain data (what a checkpoint must match)."""
    return {
        "protocol": dataclasses.asdict(cfg.protocol),
        "panel": dataclasses.asdict(cfg.panel),
        "annoyance": dataclasses.asdict(cfg.annoyance),
        "scenario": cfg.scenario.to_dict(),
    }
