"""What a sweep leaves behind: its results table, its description and its figure.

``results.parquet`` and ``results.csv`` (one row per trial, sorted by trial id:
``result_columns``), ``sweep.json`` (``sweep_summary``) and ``sweep.png`` are written
together, all or none. While the sweep runs, every finished chunk is kept in
``OUT/.partial`` (see :mod:`mhi_mujoco.outputs.checkpoint`), so that an interrupted sweep
continues with ``--resume`` to the same results.csv, byte for byte.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.core.files import dump_toml
from mhi_mujoco.core.tables import csv_cell
from mhi_mujoco.core.versions import versions
from mhi_mujoco.loop.metrics import FLAG_METRICS, TEXT_METRICS
from mhi_mujoco.outputs.checkpoint import all_or_none, keep_chunk, kept_chunk, read_chunk
from mhi_mujoco.outputs.files import json_writer, write_all
from mhi_mujoco.outputs.progress import Progress, SessionTimes, overall, say_resuming
from mhi_mujoco.studies.executors import Executor, started
from mhi_mujoco.studies.sweep.addons import SweepDesign, enabled_addons
from mhi_mujoco.studies.sweep.grid import (
    RESULT_METRICS,
    SweepPlan,
    compiled_models,
    equation_3_gain,
    gain_keys,
    resolved_plot,
    run_chunk,
)
from mhi_mujoco.studies.sweep.grid import plain_data as plain

SWEEP_FILES = ("results.parquet", "results.csv", "sweep.json", "sweep.png")


def sweep_files(plan: SweepPlan) -> tuple[str, ...]:
    """The files a sweep writes: SWEEP_FILES, and its add-ons' (a Z-width study's)."""
    return SWEEP_FILES + tuple(f for _, addon in enabled_addons(plan) for f in addon.files)


def result_columns(plan: SweepPlan) -> tuple[str, ...]:
    """The columns of results.csv: every swept key (named as in the sweep file), seed,
    trial, every metric of summary.json, ``felt_vibration_n``, ``gain_K``, the sweep's
    ``measures`` by name, ``failed`` and ``failure_cause``."""
    return (*plan.keys, "seed", "trial", *plan.cfg.result_metrics, "failed", "failure_cause")


def identity(plan: SweepPlan) -> dict[str, Any]:
    """What the chunks kept in ``.partial`` belong to: the resolved sweep and base
    scenario, and the chunking (``--chunk-trials`` decides which trials share a batch)."""
    return {
        "sweep": plan.cfg.to_data(),
        "base_scenario": plan.base.to_dict(),
        "chunk_trials": plan.chunk_trials,
    }


def result_table(plan: SweepPlan, chunks: dict[int, dict[str, Any]]) -> dict[str, list]:
    """The results by column, one value per trial in trial order (None: undefined)."""
    n = plan.ntrials
    table: dict[str, list] = {name: [None] * n for name in result_columns(plan)}
    nseeds = len(plan.cfg.seeds)
    for point in range(plan.cfg.npoints):
        for key, value in plan.point(point):
            table[key][point * nseeds : (point + 1) * nseeds] = [value] * nseeds
    table["seed"] = [plan.seed(t) for t in range(n)]
    table["trial"] = list(range(n))
    for index in range(len(plan.chunks)):
        done = chunks[index]
        for k, trial in enumerate(done["trials"]):
            for name in plan.cfg.result_metrics:
                table[name][trial] = done["columns"][name][k]
            table["failed"][trial] = done["failed"][k]
            table["failure_cause"][trial] = done["failure_cause"][k]
    return table


def write_csv(table: dict[str, list], path: Path) -> None:
    """results.csv: floats as Python writes them (shortest round trip), lists as JSON,
    None as an empty cell (``core.tables.csv_cell``)."""
    names = list(table)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(names)
        for row in zip(*(table[n] for n in names), strict=True):
            writer.writerow([csv_cell(v) for v in row])


def write_parquet(table: dict[str, list], path: Path, measures: tuple[str, ...] = ()) -> None:
    """results.parquet (pyarrow): a column per results.csv column, None as null (the
    metrics and the ``measures`` as float64)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    def array(name: str, values: list) -> pa.Array:
        if name in FLAG_METRICS:
            return pa.array(values, type=pa.bool_())
        if name in TEXT_METRICS:  # a verdict and its reason
            return pa.array([None if v is None else str(v) for v in values], type=pa.string())
        if name in RESULT_METRICS or name in measures:
            return pa.array(values, type=pa.float64())
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            kind = pa.int64() if all(isinstance(v, int) for v in values) else pa.float64()
            return pa.array(values, type=kind)
        try:
            return pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types: as JSON text
            return pa.array([json.dumps(v) for v in values])

    columns = {name: array(name, values) for name, values in table.items()}
    pq.write_table(pa.table(columns), str(path))


def best_points(plan: SweepPlan, table: dict[str, list], metrics: tuple[str, ...]) -> list:
    """For each metric: the point with the lowest mean over its seeds (failed trials
    left out), as {metric, value, point}; the points are the table's (a grid's, or an
    adaptive design's), in order of first appearance."""
    points: dict[tuple, list[int]] = {}
    for t in range(len(table["trial"])):
        key = tuple(json.dumps(plain(table[k][t])) for k in plan.keys)
        points.setdefault(key, []).append(t)
    members = list(points.values())
    best = []
    for metric in metrics:
        values = np.array([np.nan if v is None else v for v in table[metric]], float)
        means = np.array(
            [np.nanmean(values[m]) if np.isfinite(values[m]).any() else np.nan for m in members]
        )
        if not np.isfinite(means).any():
            continue
        p = int(np.nanargmin(means))
        first = members[p][0]
        point = {k: table[k][first] for k in plan.keys}
        best.append({"metric": metric, "value": float(means[p]), "point": point})
    return best


def equation_3_reference(plan: SweepPlan, table: dict[str, list]) -> dict[str, Any] | None:
    """For a sweep over the smoother gain: equation 3's K for the base scenario, and the
    metrics (means over seeds) of the points that ran with it (gain 0 or that K)."""
    x = resolved_plot(plan.cfg).x
    if x not in gain_keys():
        return None
    gain = equation_3_gain(plan.base)
    if gain is None:
        return None
    at = [
        t
        for t, k in enumerate(table["gain_K"])
        if k is not None and abs(k - gain) <= 1e-9 and not table["failed"][t]
    ]
    metrics = {
        name: float(np.mean([table[name][t] for t in at]))
        for name in RESULT_METRICS
        if name not in TEXT_METRICS and at and all(table[name][t] is not None for t in at)
    }
    return {"gain_K": gain, "trials": len(at), "metrics": metrics}


def sweep_summary(
    plan: SweepPlan,
    table: dict[str, list],
    executor: Executor,
    timing: dict[str, Any],
) -> dict[str, Any]:
    """The contents of ``sweep.json``: the resolved sweep, its size, groups and chunks,
    the executor, versions, timing and the best points of the plotted metrics."""
    cfg, plot = plan.cfg, resolved_plot(plan.cfg)
    groups = [
        {
            "trials": len(members),
            "chunks": plan.group_of_chunk.count(g),
            "shared": _shared_values(plan, members),
        }
        for g, members in enumerate(plan.groups)
    ]
    failed = [t for t, f in enumerate(table["failed"]) if f]
    return {
        "sweep": cfg.name,
        "description": cfg.description,
        "resolved": cfg.to_data(),
        "resolved_toml": dump_toml(cfg.to_data()),
        "base_scenario": plan.base.to_dict(),
        "trials": plan.ntrials,
        "points": cfg.npoints,
        "seeds": len(cfg.seeds),
        "columns": list(table),
        "groups": groups,
        "chunks": len(plan.chunks),
        "chunk_trials": plan.chunk_trials,
        "executor": executor.describe(),
        "workers": executor.workers,
        "versions": versions("pyarrow", "scipy"),  # SciPy: [sample]'s hypercube
        **timing,
        "failed_trials": len(failed),
        "first_failures": [{"trial": t, "cause": table["failure_cause"][t]} for t in failed[:10]],
        "plot": {k: list(v) if isinstance(v, tuple) else v for k, v in vars(plot).items()},
        "best_of": list(plotted_metrics(plot)),
        "best": best_points(plan, table, plotted_metrics(plot)),
        "equation_3": equation_3_reference(plan, table),
    }


def plotted_metrics(plot) -> tuple[str, ...]:
    """The metrics a resolved ``[plot]`` shows: a heatmap's ``z``, a line plot's ``y``."""
    return plot.z if plot.z else plot.y


def _shared_values(plan: SweepPlan, members: np.ndarray) -> dict[str, Any]:
    """The swept values every trial of a group has in common (what sets it apart)."""
    nseeds = len(plan.cfg.seeds)
    points = np.unique(members // nseeds)
    shared = dict(plan.point(int(points[0])))
    for p in points[1:]:
        if not shared:
            break
        pairs = dict(plan.point(int(p)))
        shared = {k: v for k, v in shared.items() if pairs[k] == v}
    return shared


def run_sweep_files(
    plan: SweepPlan,
    out: Path,
    start_executor: Callable[[], Executor],
    *,
    force: bool = False,
    resume: bool = False,
    progress: bool | None = None,
    times: SessionTimes | None = None,
) -> dict[str, Any]:
    """Run a sweep and write its four files into ``out``, all or none.

    Finished chunks are kept in ``out/.partial`` as they arrive (in the order the
    executor finishes them), and chunks already kept there are not run again with
    ``resume`` (which says first what it found there and what is left); the folder goes
    once the results are written. Only metrics travel back from the chunks, so that the
    driver's memory is the results table's.

    Args:
      plan: the sweep, validated and cut into chunks.
      out: the output folder; created if missing (and removed again if nothing stays).
      start_executor: makes the executor that runs the chunks (called once the output
        folder has been checked); it is shut down at the end.
      force: replace results, or an interrupted sweep, already in ``out``.
      resume: continue an interrupted sweep in ``out``.
      progress: one overall bar of the trials on stderr (None: where stderr is a
        terminal; ``outputs.progress``).
      times: filled with this session's parts (trials simulated now and from the
        checkpoint, the time simulating and the time analysing and writing).

    Raises:
      OutputError: ``out`` holds results (or an interrupted sweep) and neither flag is
        given, or it cannot be written.
    """
    with all_or_none(
        out, sweep_files(plan), force=force, resume=resume, identity=identity(plan), kind="sweep"
    ) as kept_in:
        assert kept_in is not None
        checkpoint = kept_in
        times = times if times is not None else SessionTimes()
        design = sweep_design(plan)
        total = plan.ntrials if design is None else plan.cfg.max_trials  # a design: at most
        kept, chunks = _kept(checkpoint)
        if resume:
            say_resuming(out, kept, total, chunks, at_most=design is not None)
        with started(start_executor) as executor:
            assert executor is not None
            bar = overall(total, plan.cfg.name, done=kept, progress=progress, times=times)
            with times.simulating(), bar as trials_done:
                table, timing, stages = _run_stages(plan, design, executor, checkpoint, trials_done)
            summary = sweep_summary(plan, table, executor, timing)
        with times.writing():
            _write_sweep(plan, design, table, summary, stages, out)
    return summary


def _kept(checkpoint: Path) -> tuple[int, int]:
    """The trials and the chunks a checkpoint holds (of every stage)."""
    trials = chunks = 0
    for path in sorted(checkpoint.glob("chunk_*.npz")):
        stored = read_chunk(checkpoint, int(path.stem.removeprefix("chunk_")))
        if stored is not None:
            trials, chunks = trials + len(stored[0]["trials"]), chunks + 1
    return trials, chunks


def _write_sweep(plan: SweepPlan, design, table, summary, stages, out: Path) -> None:
    """Analyse a finished sweep (its design, its add-ons) and write its files, all or none."""
    from mhi_mujoco.studies.sweep.figure import sweep_figure

    if design is not None:
        summary["trials"] = len(table["trial"])
        summary["design"] = {
            "kind": design.name,
            "stages": stages,
            "trials": len(table["trial"]),
            "grid_trials": plan.ntrials,
        }
    analysed = [(name, a, a.analyse(plan, table)) for name, a in enabled_addons(plan)]
    for name, addon, rows in analysed:
        summary[name] = addon.summary(plan, rows)
    writers = {
        out / "results.parquet": lambda path: write_parquet(table, path, plan.cfg.measures),
        out / "results.csv": lambda path: write_csv(table, path),
        out / "sweep.json": json_writer(summary),
        out / "sweep.png": lambda path: sweep_figure(plan, table, summary, path),
    }
    for _, addon, rows in analysed:
        addon.write(plan, rows, writers)
    write_all(writers, folder=out)


# A stage's chunks are kept in ``.partial`` from index stage × STAGE_CHUNKS on.
STAGE_CHUNKS = 100_000


def sweep_design(plan: SweepPlan) -> SweepDesign | None:
    """The adaptive design an add-on gives the sweep (the first that gives one), or None:
    every point of the grid with every seed."""
    for _, addon in enabled_addons(plan):
        design = getattr(addon, "design", None)
        found = None if design is None else design(plan)
        if found is not None:
            return found
    return None


def _run_stages(
    plan: SweepPlan,
    design: SweepDesign | None,
    executor: Executor,
    checkpoint: Path,
    bar: Progress,
) -> tuple[dict[str, list], dict[str, Any], list[dict[str, Any]]]:
    """Run the sweep's stages: the whole plan without a design; with one, its stages in
    turn, each chosen from the results so far; ``bar`` advanced by each chunk run.
    Returns the results table (with a ``stage`` column under a design), the timing
    summed over the stages and a line per stage (its trials and points)."""
    table: dict[str, list] | None = None
    timings: list[dict[str, Any]] = []
    stages: list[dict[str, Any]] = []
    stage_plan = plan if design is None else design.first(plan)
    while stage_plan is not None:
        offset = len(stages) * STAGE_CHUNKS
        chunks = _stored_chunks(stage_plan, checkpoint, offset)
        pending = [i for i in range(len(stage_plan.chunks)) if i not in chunks]
        timings.append(_run_chunks(stage_plan, executor, checkpoint, chunks, pending, offset, bar))
        part = result_table(stage_plan, chunks)
        stages.append({"trials": stage_plan.ntrials, "points": stage_plan.cfg.npoints})
        if design is None:
            table = part
            break
        table = _joined(table, part, len(stages) - 1)
        stage_plan = design.next(plan, table)
    assert table is not None
    return table, _summed(timings), stages


def _stored_chunks(plan: SweepPlan, checkpoint: Path, offset: int) -> dict[int, dict[str, Any]]:
    """The chunks of ``plan`` kept in ``checkpoint`` (from index ``offset`` on)."""
    chunks = {}
    for index, trials in enumerate(plan.chunks):
        stored = kept_chunk(checkpoint, offset + index, [int(t) for t in trials])
        if stored is not None:
            chunks[index] = stored[0]
    return chunks


def _joined(table: dict[str, list] | None, part: dict[str, list], stage: int) -> dict[str, list]:
    """A stage's results appended to the table so far: trials numbered on, a ``stage``
    column after ``trial``."""
    part = dict(part)
    start = 0 if table is None else len(table["trial"])
    part["trial"] = [start + t for t in part["trial"]]
    names = list(part)
    at = names.index("trial") + 1
    part = {**{n: part[n] for n in names[:at]}, "stage": [stage] * len(part["trial"])} | {
        n: part[n] for n in names[at:]
    }
    if table is None:
        return part
    return {name: table[name] + part[name] for name in table}


def _summed(timings: list[dict[str, Any]]) -> dict[str, Any]:
    """The stages' timing as one (sums; the rate over the whole)."""
    if len(timings) == 1:
        return timings[0]
    wall = sum(t["wall_time_s"] for t in timings)
    simulated = sum(t["simulated_trial_s"] for t in timings)
    return {
        "chunks_resumed": sum(t["chunks_resumed"] for t in timings),
        "wall_time_s": wall,
        "chunk_wall_time_s": sum(t["chunk_wall_time_s"] for t in timings),
        "simulated_trial_s": simulated,
        "trial_seconds_per_wall_second": simulated / wall if wall > 0 else None,
    }


def _run_chunks(
    plan: SweepPlan,
    executor: Executor,
    checkpoint: Path,
    chunks: dict[int, dict[str, Any]],
    pending: list[int],
    offset: int,
    bar: Progress,
) -> dict[str, Any]:
    """Run the pending chunks, keeping each as it finishes (at ``offset`` + its index)
    and advancing ``bar`` by its trials; return the timing."""
    simulated, chunk_wall = 0.0, 0.0
    started = time.perf_counter()

    def on_done(position: int, result: dict[str, Any]) -> None:
        nonlocal simulated, chunk_wall
        index = pending[position]
        keep_chunk(checkpoint, offset + index, result["trials"], result)
        chunks[index] = result
        simulated += result["simulated_s"]
        chunk_wall += result["wall_s"]
        bar.advance(len(result["trials"]))

    executor.run(run_chunk, plan.payloads(pending), on_done, shared=compiled_models(plan))
    wall = time.perf_counter() - started
    return {
        "chunks_resumed": len(plan.chunks) - len(pending),
        "wall_time_s": wall,
        "chunk_wall_time_s": chunk_wall,
        "simulated_trial_s": simulated,
        "trial_seconds_per_wall_second": simulated / wall if pending and wall > 0 else None,
    }


def format_count(cfg) -> str:
    """The first line of a sweep: its trial count (printed before anything is planned)."""
    grid = f"{cfg.ntrials} trials ({cfg.npoints} points × {_seeds(len(cfg.seeds))})"
    if cfg.max_trials == cfg.ntrials:
        return f"{cfg.name}: {grid}"
    return f"{cfg.name}: at most {cfg.max_trials} trials, an adaptive design over a grid of {grid}"


def format_plan(plan: SweepPlan, executor_name: str) -> str:
    """The line printed once a sweep is planned, before it runs: groups and chunks."""
    if plan.cfg.max_trials != plan.cfg.ntrials:
        return f"  stages planned one at a time from the results so far; {executor_name} executor"
    return (
        f"  {len(plan.groups)} batch group(s), {len(plan.chunks)} chunk(s) of at most "
        f"{max(len(c) for c in plan.chunks)} trials; {executor_name} executor"
    )


def _seeds(count: int) -> str:
    return f"{count} seed" + ("" if count == 1 else "s")


def _value(metric: str, value: float) -> str:
    """A metric's value for the console: forces in mN, lengths in mm."""
    if metric.endswith("_n"):
        return f"{value * 1e3:.4g} mN"
    if metric.endswith("_m"):
        return f"{value * 1e3:.4g} mm"
    return f"{value:.4g}"


def format_sweep(summary: dict[str, Any]) -> str:
    """A short, readable rendering of a finished sweep."""
    lines = [
        f"{summary['sweep']}: {summary['trials']} trials, {summary['failed_trials']} failed"
        + (f", {summary['chunks_resumed']} chunk(s) resumed" if summary["chunks_resumed"] else "")
    ]
    for best in summary["best"]:
        point = ", ".join(f"{k}={v!r}" for k, v in best["point"].items())
        lines.append(
            f"  lowest {best['metric']}: {_value(best['metric'], best['value'])} at {point} "
            f"(mean over {_seeds(summary['seeds'])})"
        )
    reference = summary["equation_3"]
    if reference:
        values = ", ".join(
            f"{m} {_value(m, reference['metrics'][m])}"
            for m in summary["best_of"]
            if m in reference["metrics"]
        )
        lines.append(
            f"  equation 3: K = {reference['gain_K']:.4f}" + (f": {values}" if values else "")
        )
    rate = summary["trial_seconds_per_wall_second"]
    executor = summary["executor"]
    lines.append(
        f"  {summary['simulated_trial_s']:.4g} trial-s simulated in this session"
        + (f" ({rate:.1f} trial-s per wall-s)" if rate else "")
        + f", {executor['executor']} executor, {summary['workers']} worker(s)"
    )
    return "\n".join(lines)
