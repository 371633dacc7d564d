"""Parameter sweeps: the plan (points, groups, chunks) and the chunk function.

A sweep file (:mod:`mhi_mujoco.studies.sweep.file`) names a base scenario, the keys it varies
and the seeds. The points are the cartesian product of the [grid] lists
(in file order, the last key varying fastest), the [zip] rows and the [sample] points;
every point runs once per seed, and trial ids count points, then seeds. Sampled values
are floats (a key that takes an integer cannot be sampled). Every value is validated
before anything runs, with the messages of ``--set``. Trials that cannot share a
``mujoco.batch`` batch (another model, timing, duration, ...) fall into separate groups;
each group is cut into chunks of at most ``chunk_trials`` trials, and a chunk's trials
depend only on the sweep and ``chunk_trials``, so that every executor runs the same
batches and gives the same numbers, bit for bit.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.core.errors import EstimatorError, MhiError, ScenarioError, SimulationError
from mhi_mujoco.core.files import read_file, set_key
from mhi_mujoco.estimators.bank import check_estimators
from mhi_mujoco.loop.batch import batch_key
from mhi_mujoco.loop.engine import build_loop
from mhi_mujoco.loop.metrics import METRIC_NAMES
from mhi_mujoco.loop.scenario import Scenario, scenario_from_dict
from mhi_mujoco.perception.annoyance import AnnoyanceCfg, felt_vibration
from mhi_mujoco.perception.measures import measure_trace
from mhi_mujoco.physics.model import MhiLayout, model_key, scenario_model
from mhi_mujoco.signals.contact import force_magnitude
from mhi_mujoco.studies.sweep.file import (  # noqa: F401 - the sweep API in one place
    DEFAULT_METRICS,
    LABEL_PREFIX,
    MAX_HUES,
    RESULT_METRICS,
    PlotCfg,
    QuantizationCfg,
    SampleCfg,
    SweepCfg,
    ZwidthCfg,
    gain_keys,
    is_number,
    latin_hypercube,
    load_sweep,
    plain_data,
    sweep_from_dict,
    zip_rows,
)


def _axes(cfg: SweepCfg) -> list[list[tuple[tuple[str, Any], ...]]]:
    """The sweep's axes: each a list of its rows, a row being (key, value) pairs."""
    axes: list[list[tuple[tuple[str, Any], ...]]] = [
        [((key, v),) for v in values] for key, values in cfg.grid
    ]
    if cfg.zipped:
        keys = [k for k, _ in cfg.zipped]
        axes.append([tuple(zip(keys, row, strict=True)) for row in zip_rows(cfg.zipped)])
    if cfg.sample.ranges:
        sample = cfg.sample
        unit = latin_hypercube(sample.n, len(sample.ranges), sample.seed)
        low = np.array([lo for _, lo, _ in sample.ranges])
        high = np.array([hi for _, _, hi in sample.ranges])
        values = low + unit * (high - low)  # (n, d)
        keys = [k for k, _, _ in sample.ranges]
        axes.append([tuple(zip(keys, map(float, row), strict=True)) for row in values])
    return axes


@dataclasses.dataclass(frozen=True)
class SweepChunk:
    """One chunk: trials that share a batch, with their scenarios (the chunk function's
    payload; picklable)."""

    index: int
    trials: tuple[int, ...]
    scenarios: tuple[Scenario, ...]
    model_key: str = ""  # the compiled model's key in the chunk function's ``shared``
    measures: tuple[str, ...] = ()  # the sweep's measures, each a column


@dataclasses.dataclass(frozen=True, eq=False)
class SweepPlan:
    """A validated sweep, cut into groups and chunks.

    Attributes:
      cfg: the sweep.
      base: the base scenario with the ``[set]`` overrides.
      groups: the trial ids of every group (trials that can share a batch), in the
        order their chunks run.
      chunks: the trial ids of every chunk.
      group_of_chunk: the group of every chunk.
      chunk_trials: the most trials a chunk may have.
    """

    cfg: SweepCfg
    base: Scenario
    chunk_trials: int
    groups: tuple[np.ndarray, ...]
    chunks: tuple[np.ndarray, ...]
    group_of_chunk: tuple[int, ...]
    _base_data: dict[str, Any]
    _axes: list[list[tuple[tuple[str, Any], ...]]]

    @property
    def ntrials(self) -> int:
        return self.cfg.ntrials

    @property
    def keys(self) -> tuple[str, ...]:
        return self.cfg.keys

    def point(self, index: int) -> tuple[tuple[str, Any], ...]:
        """The (key, value) pairs of point ``index``."""
        rows, rest = [], index
        for axis in reversed(self._axes):  # the last axis varies fastest
            rest, i = divmod(rest, len(axis))
            rows.append(axis[i])
        return tuple(pair for row in reversed(rows) for pair in row)

    def seed(self, trial: int) -> int:
        return self.cfg.seeds[trial % len(self.cfg.seeds)]

    def point_scenario(self, index: int) -> Scenario:
        """The scenario of point ``index`` (with the base scenario's seed)."""
        return _build(self._base_data, self.point(index), self.base.source_dir)

    def chunk(self, index: int) -> SweepChunk:
        """The payload of chunk ``index``: its trials and their scenarios."""
        trials = tuple(int(t) for t in self.chunks[index])
        nseeds, scenarios, built = len(self.cfg.seeds), [], {}
        for trial in trials:
            point = trial // nseeds
            if point not in built:
                built = {point: self.point_scenario(point)}  # a point's seeds are adjacent
            scenarios.append(dataclasses.replace(built[point], seed=self.seed(trial)))
        first = scenarios[0]  # its model is compiled on the driver, by this key
        return SweepChunk(index, trials, tuple(scenarios), model_key(first), self.cfg.measures)

    def payloads(self, indices: Sequence[int]) -> _Payloads:
        """The chunks ``indices``, each built only when an executor takes it."""
        return _Payloads(self, tuple(indices))


class _Payloads(Sequence):
    def __init__(self, plan: SweepPlan, indices: tuple[int, ...]):
        self._plan, self._indices = plan, indices

    def __len__(self) -> int:
        return len(self._indices)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return self._plan.chunk(self._indices[i])


def base_scenario(cfg: SweepCfg) -> tuple[Scenario, dict[str, Any]]:
    """The base scenario with the ``[set]`` overrides, and its data (plain TOML data)."""
    local = None if cfg.source_dir is None else cfg.source_dir / cfg.base
    name = str(local) if local is not None and local.is_file() else cfg.base
    try:
        path, data = read_file(name, "scenario")
    except ScenarioError as error:
        raise ScenarioError(f"base = {cfg.base!r}: {error}") from None
    data.setdefault("name", path.stem)
    for key, value in cfg.fixed:
        set_key(data, key.split("."), copy.deepcopy(value), f"[set] {key}")
    try:
        scenario = scenario_from_dict(copy.deepcopy(data), source_dir=path.resolve().parent)
    except ScenarioError as error:
        where = "[set]" if cfg.fixed else f"base = {cfg.base!r}"
        raise ScenarioError(f"{where} {error}") from None
    return scenario, data


def _build(base_data: dict, pairs: Sequence[tuple[str, Any]], source_dir: Path | None) -> Scenario:
    data = copy.deepcopy(base_data)
    for key, value in pairs:
        if key.startswith(LABEL_PREFIX):  # names the point; no scenario key
            continue
        set_key(data, key.split("."), copy.deepcopy(plain_data(value)), key)
    return scenario_from_dict(data, source_dir=source_dir)


def _read_back(scenario: Scenario, key: str, given: Any) -> Any:
    """The value of a dotted key as ``scenario`` holds it (converted: 1 → 1.0 for a
    number), or ``given`` where the key is not a field (an estimator's own table)."""
    node: Any = scenario
    for part in key.split("."):
        if dataclasses.is_dataclass(node) and part in {f.name for f in dataclasses.fields(node)}:
            node = getattr(node, part)
        elif isinstance(getattr(node, "params", None), dict) and part in node.params:
            node = node.params[part]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return given
    return plain_data(node)


def _describe(pairs: Sequence[tuple[str, Any]]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in pairs)


def plan_sweep(cfg: SweepCfg, chunk_trials: int = 400) -> SweepPlan:
    """Validate every point of a sweep and cut its trials into groups and chunks.

    Each distinct point's scenario is built once (its values checked as ``--set``
    checks them, its estimators built, its model loaded); the seeds only vary.

    Args:
      cfg: the sweep.
      chunk_trials: trials per chunk at most (one ``mujoco.batch`` batch each).

    Raises:
      ScenarioError: a bad value, alone or in combination with the others, naming the
        table, the key and the point.
      ModelError: a model that is missing or incomplete.
    """
    if not 1 <= chunk_trials <= 100_000:
        raise ScenarioError(f"--chunk-trials = {chunk_trials}: must be in [1, 100000]")
    resolved_plot(cfg)  # a figure that cannot be drawn fails now, not after the run
    base, base_data = base_scenario(cfg)
    tables = {k: t for t, k in cfg.swept()}
    ranges = {k: (low, high) for k, low, high in cfg.sample.ranges}

    def alone(key: str, value: Any) -> Any:
        """A value as the scenario holds it (1 becomes 1.0 for a number), where it is
        valid on its own; else as given (its points will say why, or take it)."""
        try:
            return _read_back(_build(base_data, [(key, value)], base.source_dir), key, value)
        except ScenarioError:
            return value

    def point_error(pairs, error: ScenarioError) -> ScenarioError:
        return _point_error(pairs, error, base_data, base.source_dir, tables, ranges)

    axes = _axes(cfg)
    for axis in axes[: len(cfg.grid) + bool(cfg.zipped)]:
        axis[:] = [tuple((k, alone(k, v)) for k, v in row) for row in axis]
    plan = SweepPlan(cfg, base, chunk_trials, (), (), (), base_data, axes)
    group_keys: dict[tuple, int] = {}
    checked: set = set()
    point_group = np.empty(cfg.npoints, dtype=np.int64)
    point_order = np.empty(cfg.npoints, dtype=np.int64)  # the estimator's, within a group
    estimator_keys: dict[tuple, int] = {}
    for index in range(cfg.npoints):
        pairs = plan.point(index)
        try:
            scenario = _build(base_data, pairs, base.source_dir)
            key = batch_key(scenario)
            if key not in group_keys:
                _check_model(scenario)
                group_keys[key] = len(group_keys)
            estimator = (key, scenario.estimator.group_key(), scenario.platform)
            if estimator not in checked:
                check_estimators([scenario])  # an impossible K of equation 3 fails here
                checked.add(estimator)
        except ScenarioError as error:
            raise point_error(pairs, error) from None
        point_group[index] = group_keys[key]
        point_order[index] = estimator_keys.setdefault(
            scenario.estimator.group_key(), len(estimator_keys)
        )
    groups, chunks, group_of_chunk = _chunked(
        cfg, point_group, point_order, len(group_keys), chunk_trials
    )
    return dataclasses.replace(
        plan, groups=tuple(groups), chunks=tuple(chunks), group_of_chunk=tuple(group_of_chunk)
    )


def plan_points(
    plan: SweepPlan, points: Sequence[tuple[tuple[str, Any], ...]], seeds: Sequence[int]
) -> SweepPlan:
    """A stage of an adaptive design: the sweep's base and ``[set]`` at the given points
    (each a (key, value) pair per swept key of ``plan``, in its column order), each run
    with ``seeds``; its points are one [zip] table, and it asks for no add-on.

    Args:
      plan: the sweep the stage belongs to.
      points: the stage's points, distinct.
      seeds: the seeds of every point.
    """
    if not points:
        raise ScenarioError("an adaptive stage needs at least one point")
    keys = plan.keys
    for pairs in points:
        if tuple(k for k, _ in pairs) != keys:
            raise ScenarioError(f"a stage's point must give the keys {keys}, in order")
    zipped = tuple((key, tuple(p[i][1] for p in points)) for i, key in enumerate(keys))
    cfg = dataclasses.replace(
        plan.cfg,
        seeds=tuple(seeds),
        grid=(),
        zipped=zipped,
        sample=SampleCfg(),
        zwidth=ZwidthCfg(),
        quantization=QuantizationCfg(),
    )
    return plan_sweep(cfg, plan.chunk_trials)


def _point_error(pairs, error: ScenarioError, base_data, source_dir, tables, ranges):
    """The message for a point that failed: the value alone, where it fails alone."""
    for key, value in pairs:
        try:
            _build(base_data, [(key, value)], source_dir)
        except ScenarioError as alone_error:
            if str(alone_error) == str(error):
                drawn = ranges.get(key)
                return ScenarioError(
                    f"[{tables[key]}] {error}"
                    + ("" if drawn is None else f" (drawn from the range {list(drawn)})")
                )
    where = ", ".join(sorted({f"[{tables[k]}]" for k, _ in pairs}))
    return ScenarioError(f"{where} the point {_describe(pairs)}: {error}")


def _chunked(
    cfg: SweepCfg,
    point_group: np.ndarray,
    point_order: np.ndarray,
    ngroups: int,
    chunk_trials: int,
) -> tuple[list, list, list]:
    """Each batch group's trials, its chunks of at most ``chunk_trials`` (near-equal),
    and the group of every chunk."""
    nseeds = len(cfg.seeds)
    trials = np.arange(cfg.ntrials)
    groups, chunks, group_of_chunk = [], [], []
    for g in range(ngroups):
        members = trials[point_group[trials // nseeds] == g]
        # A chunk's trials of one estimator are consecutive: each estimator object then
        # reads views of the batch's arrays, with nothing gathered per tick.
        members = members[np.argsort(point_order[members // nseeds], kind="stable")]
        groups.append(members)
        count = -(-len(members) // chunk_trials)
        for part in np.array_split(members, count):  # near-equal chunks
            chunks.append(part)
            group_of_chunk.append(g)
    return groups, chunks, group_of_chunk


def _check_model(scenario: Scenario) -> None:
    MhiLayout.of(scenario_model(scenario))


# --- the chunk function ---


def compiled_models(plan: SweepPlan) -> dict[str, Any]:
    """Every model the sweep's chunks use, compiled once, by resolved path: the chunk
    function's ``shared`` (Ray sends it through the object store once, so that a task on
    another node needs neither the model file nor a compilation of its own)."""
    nseeds = len(plan.cfg.seeds)
    firsts = [plan.point_scenario(int(group[0]) // nseeds) for group in plan.groups]
    scenarios = {model_key(s): s for s in firsts}
    return {key: scenario_model(s) for key, s in sorted(scenarios.items())}


def run_chunk(chunk: SweepChunk, nthread: int, shared: dict | None = None) -> dict[str, Any]:
    """Simulate one chunk as one batch and reduce it to its trials' metrics.

    The chunk function of the executors (module level, so that Ray can ship it). Only
    the force is recorded per tick, for the felt vibration; the other metrics are
    reduced while the batch runs. Memory is bounded by the chunk, whatever the sweep's
    size: for n trials of T haptic ticks, the force (3 n T floats), the streaming
    metrics' force magnitude (n T) and the felt vibration's spectrum, a few n T more.

    Args:
      chunk: the trials and their scenarios.
      nthread: batch threads (0: every core).
      shared: compiled models by resolved path (``compiled_models``), or None to load
        the model from its file.

    Returns:
      Plain data (JSON-ready): ``trials``, ``columns`` (each of RESULT_METRICS, one
      value per trial, None where undefined), ``failed``, ``failure_cause`` (None for a
      trial that did not fail), ``wall_s`` and ``simulated_s`` (trial-seconds).
    """
    started = time.perf_counter()
    n = len(chunk.trials)
    columns: dict[str, list] = {name: [None] * n for name in (*RESULT_METRICS, *chunk.measures)}
    failed: list[bool] = [False] * n
    causes: list[str | None] = [None] * n
    try:
        # A task on another node may have no model file where the driver has it: the
        # model comes compiled, by the key the driver gave the chunk.
        model = (shared or {}).get(chunk.model_key)
        loop = build_loop(chunk.scenarios, nthread=nthread, model=model)
        trace = loop.run(metrics=True, keep=("force",))
    except (SimulationError, EstimatorError) as error:  # every trial of the batch failed
        failed, causes = [True] * n, [str(error)] * n
    else:
        assert trace.force is not None and trace.metrics is not None  # kept, reduced
        period = chunk.scenarios[0].timing.haptic_period_s
        felt = felt_vibration(force_magnitude(trace.force), period, AnnoyanceCfg())
        extra = measure_trace(trace, chunk.measures)  # the sweep's measures, by name
        for failure in trace.failures:
            failed[failure.trial] = True
            causes[failure.trial] = f"{failure.cause} (at t = {failure.time_s:.3f} s)"
        for k, metrics in enumerate(trace.metrics):
            for name in METRIC_NAMES:
                columns[name][k] = metrics[name]
            columns["felt_vibration_n"][k] = None if failed[k] else _finite(felt[k])
            columns["gain_K"][k] = _finite(trace.gain[k])
            for name in chunk.measures:
                value = extra[k][name]
                columns[name][k] = None if failed[k] or value is None else _finite(value)
        del trace  # the force series: the only per-tick data, dropped before returning
    return {
        "trials": list(chunk.trials),
        "columns": columns,
        "failed": failed,
        "failure_cause": causes,
        "wall_s": time.perf_counter() - started,
        "simulated_s": sum(s.duration_s for s in chunk.scenarios),
    }


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def equation_3_gain(scenario: Scenario) -> float | None:
    """K of equation 3 for a scenario's TH, TM, VM and δH, or None where it has none."""
    from mhi_mujoco.estimators.gain import smoother_gain

    try:
        return smoother_gain(
            scenario.timing.haptic_period_s,
            scenario.timing.platform_period_s,
            scenario.platform.max_speed_m_per_s,
            scenario.sensing.encoder_quantum_m,
        )
    except MhiError:
        return None


def resolved_plot(cfg: SweepCfg) -> PlotCfg:
    """The sweep's ``[plot]`` with its empty fields chosen from the sweep.

    Without ``[plot]``: a heatmap over the first two numeric keys, else a line plot
    over the first key, of the felt vibration and the estimation error; panels (or
    lines) per value of the next key with at most 8 values.
    """
    plot, keys = cfg.plot, cfg.keys
    values = dict(cfg.grid) | dict(cfg.zipped)
    numeric = [k for k in keys if k not in values or all(is_number(v) for v in values[k])]
    few = [k for k in keys if k in values and len(values[k]) <= MAX_HUES]
    heatmap = len(plot.y) == 1 and plot.y[0] in keys
    if not plot.x and not plot.y and len(numeric) >= 2:
        x, y = numeric[0], numeric[1]
        hue = plot.hue or next((k for k in few if k not in (x, y)), "")
        return PlotCfg(x=x, y=(y,), z=plot.z or DEFAULT_METRICS, hue=hue)
    taken = (*plot.y, plot.hue) if heatmap else (plot.hue,)
    x = plot.x or next((k for k in (*numeric, *keys) if k not in taken), "")
    if not x:
        raise ScenarioError(
            f"[plot]: y = {list(plot.y)!r} and hue = {plot.hue!r} leave no swept key for x "
            f"(swept: {', '.join(keys)}); give plot.x or drop hue"
        )
    if heatmap:
        return PlotCfg(x=x, y=plot.y, z=plot.z or DEFAULT_METRICS, hue=plot.hue)
    hue = plot.hue or next((k for k in few if k != x), "")
    return PlotCfg(x=x, y=plot.y or DEFAULT_METRICS, hue=hue)
