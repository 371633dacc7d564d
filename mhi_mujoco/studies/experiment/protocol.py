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

This module runs the trials in chunks (on an executor, each finished chunk kept in a
checkpoint so that an interrupted run resumes to the same numbers), reduces each chunk to
per-trial measures (``TrialMeasures``) and chains the whole (``run_experiment``). The other
pieces live beside it: the experiment file (``config``), the trials' plan (``plan``), the
reports, thresholds and calibration (``calibration``) and the analysis (``analysis``); the
names other packages use are re-exported here.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.loop.engine import build_loop
from mhi_mujoco.loop.scenario import Scenario
from mhi_mujoco.outputs.checkpoint import keep_chunk, kept_chunk
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.perception.detectors import DETECTORS, DetectorInput, detect
from mhi_mujoco.physics.failures import Failure
from mhi_mujoco.physics.model import scenario_model
from mhi_mujoco.studies.executors import Executor, LocalExecutor
from mhi_mujoco.studies.experiment.analysis import (
    ExperimentResult,
    analyse,
    detector_measure,
    fit_population_of,
    report_quantiles,
)
from mhi_mujoco.studies.experiment.calibration import fit_level, raw_mean_threshold, rule_means
from mhi_mujoco.studies.experiment.config import (
    PAPER_TABLE_2,
    ExperimentCfg,
    load_experiment,
    resolved_dict,
)
from mhi_mujoco.studies.experiment.plan import (
    Trial,
    TrialMeasures,
    plan_trials,
    report_draw,
    representative_subjects,
    trial_scenario,
)

__all__ = [
    "PAPER_TABLE_2",
    "ExperimentCfg",
    "ExperimentResult",
    "Trial",
    "TrialMeasures",
    "analyse",
    "detector_measure",
    "fit_level",
    "fit_population_of",
    "load_experiment",
    "measure_trials",
    "plan_trials",
    "raw_mean_threshold",
    "report_draw",
    "report_quantiles",
    "representative_subjects",
    "resolved_dict",
    "reweighted",
    "rule_means",
    "run_experiment",
    "stored_force",
    "trial_scenario",
]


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


def _save_chunk(folder: Path, number: int, trials: range, done: dict) -> None:
    """Keep a finished chunk of ``trials`` in the checkpoint (``outputs.checkpoint``)."""
    arrays = {f"detected_{k}": v for k, v in done["detected"].items()} | {"max": done["max"]}
    arrays |= {f"kept_{t}": v for t, v in done["kept"].items()}
    meta = {
        "failures": [f.to_dict() for f in done["failures"]],
        "wall_s": done["wall_s"],
        "floor_s": done["floor_s"],
    }
    keep_chunk(folder, number, trials, meta, arrays)


def _load_chunk(folder: Path, number: int, trials: range) -> dict | None:
    """A chunk :func:`_save_chunk` kept, or None (one of other trials refused)."""
    stored = kept_chunk(folder, number, trials)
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


def _kept_chunks(checkpoint: Path, chunks: list[range]) -> dict[int, dict]:
    """The ``chunks`` (their trials) a checkpoint holds, by number."""
    kept = {number: _load_chunk(checkpoint, number, t) for number, t in enumerate(chunks)}
    return {number: d for number, d in kept.items() if d is not None}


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
    on_start=None,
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
      on_start: called once before any chunk runs with (trials taken from the
        checkpoint, chunks taken from it, trials in all).
    """
    executor = executor if executor is not None else LocalExecutor(nthread=nthread)
    chunk = cfg.protocol.chunk_trials
    period = cfg.scenario.timing.haptic_period_s
    keep = set(keep_force)
    starts = list(range(0, len(scenarios), chunk))
    cut = [range(start, min(start + chunk, len(scenarios))) for start in starts]
    done = {} if checkpoint is None else _kept_chunks(checkpoint, cut)
    todo = [number for number in range(len(starts)) if number not in done]
    if on_start is not None:
        on_start(sum(len(d["max"]) for d in done.values()), len(done), len(scenarios))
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
            _save_chunk(checkpoint, number, cut[number], result)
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


def run_experiment(
    cfg: ExperimentCfg,
    *,
    nthread: int = 0,
    progress: bool = False,
    measure_floor: bool = False,
    on_chunk=None,
    checkpoint: Path | None = None,
    executor: Executor | None = None,
    on_start=None,
) -> ExperimentResult:
    """Plan, simulate, detect and threshold: the whole experiment.

    ``checkpoint``: a folder where finished chunks are kept (see ``measure_trials``);
    ``executor``: where the chunks run (None: here; see ``executors``); ``on_chunk``
    and ``on_start``: as ``measure_trials``'.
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
        on_start=on_start,
    )
    return analyse(cfg, trials, measures, recorded)
