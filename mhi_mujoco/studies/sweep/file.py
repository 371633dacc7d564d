"""The sweep file: what a sweep varies, over which seeds, and what its figure shows.

The file's shape (a contract; :mod:`mhi_mujoco.studies.sweep.grid` plans and runs it)::

    base = "wall_slide"            # a bundled scenario's name or a scenario file
    seeds = [0, 1, 2]              # or an integer N for 0..N-1 (default: [0])
    [set]                          # fixed overrides, dotted keys as --set takes them
    duration_s = 3.0
    [grid]                         # the cartesian product of every list
    "wall.stiffness_n_per_mm" = [0.3, 0.6, 0.9, 1.2, 1.5]
    "estimator.name" = ["raw", "smoother"]
    [zip]                          # lists of equal length, varied together
    "operator.press_force_n" = [2.0, 4.0]
    "operator.slide_speed_m_per_s" = [0.1, 0.2]
    [sample]                       # n points over [low, high] ranges (Latin hypercube)
    n = 20
    seed = 0
    "wall.damping_n_s_per_mm" = [0.0, 0.5]
    [zwidth]                       # a Z-width study (optional; see ZwidthCfg)
    stiffness = "wall.stiffness_n_per_mm"
    damping = "wall.damping_n_s_per_mm"
    [plot]                         # what the figure shows (optional; see PlotCfg)
    x = "wall.stiffness_n_per_mm"
    y = "vibration_rms_n"
    hue = "estimator.name"

Any scenario key may be swept. Sampled values are floats (a key that takes an integer
cannot be sampled). A key ``label.<name>`` in [grid] or [zip] is no scenario key: it
names the points (a column of the results, a line of the figures), e.g. what a row of
a [zip] stands for: ``"label.imperfection" = ["none", "friction"]``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from mhi_mujoco.core.components import params_type_of
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import parse_override, read_file
from mhi_mujoco.core.validation import Name, OneLine, check_fields
from mhi_mujoco.estimators.gain import smoother_gain_field
from mhi_mujoco.estimators.registry import ESTIMATORS
from mhi_mujoco.loop.metrics import METRIC_NAMES, TEXT_METRICS
from mhi_mujoco.perception.base import check_measures

LABEL_PREFIX = "label."  # a swept key that only names points
# The columns of a trial's results after the swept keys, seed and trial id: the metrics
# of summary.json, the felt vibration (the Table-2 experiment's detector) and the
# smoother gain K the trial ran with (None where its estimator has none).
RESULT_METRICS = (*METRIC_NAMES, "felt_vibration_n", "gain_K")
DEFAULT_METRICS = ("felt_vibration_n", "estimate_error_rms_m")


# Keys naming the smoother gain K, whose 0 means "equation 3".
def gain_keys() -> tuple[str, ...]:
    """The keys that set a smoother gain K: ``estimator.gain``, and ``estimator.<name>.<field>``
    of every registered estimator (built-in or plug-in) whose parameters mark a field
    :class:`~mhi_mujoco.estimators.gain.SmootherGain`; a parameter that is merely called
    ``gain`` is not one."""
    fields = {
        name: field
        for name in ESTIMATORS.names()
        if (field := smoother_gain_field(params_type_of(ESTIMATORS.get(name)))) is not None
    }
    return ("estimator.gain", *(f"estimator.{name}.{field}" for name, field in fields.items()))


_TOP_KEYS = (
    "name", "description", "base", "seeds", "set", "grid", "zip", "sample", "zwidth",
    "quantization", "plot", "measures",
)  # fmt: skip
_TABLES = ("set", "grid", "zip", "sample", "zwidth", "quantization", "plot")
_MAX_SEEDS = 1_000_000
_MAX_SAMPLES = 1_000_000
MAX_HUES = 8  # values of a default plot's lines or panels, at most


@dataclasses.dataclass(frozen=True, kw_only=True)
class SampleCfg:
    """The ``[sample]`` table: ``n`` points over ranges, one per key.

    Attributes:
      n: number of points (0: no [sample]).
      seed: seeds the Latin hypercube.
      ranges: (key, low, high) per sampled key; values are floats in [low, high).
    """

    n: int = 0
    seed: int = 0
    ranges: tuple[tuple[str, float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.ranges and not 1 <= self.n <= _MAX_SAMPLES:
            raise ScenarioError(
                f"sample.n = {self.n!r}: give the number of points, an integer in "
                f"[1, {_MAX_SAMPLES}]"
            )
        if self.n and not self.ranges:
            raise ScenarioError(
                'sample: no key to sample; give each key a range, e.g. "wall.damping_n_s_per_mm"'
                " = [0.0, 0.5]"
            )
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"sample.seed = {self.seed!r}: must be an integer in [0, 2**63)")
        for key, low, high in self.ranges:
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise ScenarioError(
                    f"sample.{key} = {[low, high]!r}: give a range [low, high] of two finite "
                    "numbers with low < high"
                )


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlotCfg:
    """The ``[plot]`` table: what ``sweep.png`` shows (empty fields: chosen from the sweep).

    A line plot when ``y`` names metrics: each against the swept key ``x``, one panel
    per metric, one line per value of ``hue``. A heatmap when ``y`` is a second swept
    key: the metrics of ``z`` over (``x``, ``y``), one row of panels per metric, one
    column per value of ``hue``. Every point shown is the mean over seeds and over the
    swept keys not shown; failed trials are left out.

    Attributes:
      x: a swept key.
      y: metrics (columns of results.csv), or one swept key for a heatmap.
      z: a heatmap's metrics.
      hue: a swept key: a line plot's lines, a heatmap's panels.
    """

    x: str = ""
    y: tuple[str, ...] = ()
    z: tuple[str, ...] = ()
    hue: str = ""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ZwidthCfg:
    """The ``[zwidth]`` table: the sweep is a Z-width study (Colgate & Brown 1994).

    Per value of ``damping`` (and of every other swept key), the stiffness where the
    ``unstable`` share crosses one half is the boundary (a logistic fit with its interval,
    beside the grid's bracket); the sweep then also writes ``zwidth.csv``,
    ``zwidth_points.csv`` and ``zwidth.png`` (the boundary over the analytic bounds and
    the exact one of :mod:`mhi_mujoco.studies.zwidth.analysis`).

    The design (:mod:`mhi_mujoco.studies.zwidth.adaptive`): ``grid`` runs every grid
    stiffness with every seed; ``adaptive`` runs, per boundary, a bisection of the
    grid's stiffness values on the sign of the response with ``search_seeds`` seeds,
    ``refine_steps`` halvings of the bracket it finds, then every seed at two stiffness
    values about the bracket's centre, at ``1 + root_offsets`` of it.

    Attributes:
      stiffness: the swept stiffness key (empty: no Z-width study).
      damping: the swept virtual-damping key.
      unstable_fraction: a stiffness is unstable when at least this share of its
        trials (over seeds) is.
      design: ``grid`` or ``adaptive``.
      search_seeds: the adaptive search's seeds per stiffness (the sweep's first ones).
      refine_steps: the adaptive search's halvings of the grid's bracket (in log K).
      root_offsets: where the adaptive design's last stage places its two stiffness
        values, relative to the refined bracket's geometric mean.
    """

    stiffness: str = ""
    damping: str = ""
    unstable_fraction: float = 0.5
    design: str = "grid"
    search_seeds: int = 2
    refine_steps: int = 2
    root_offsets: tuple[float, float] = (-0.08, 0.0)

    @property
    def enabled(self) -> bool:
        return bool(self.stiffness)


@dataclasses.dataclass(frozen=True, kw_only=True)
class QuantizationCfg:
    """The ``[quantization]`` table: the sweep measures the odometry's quantization limit
    cycle against its describing-function prediction
    (:mod:`mhi_mujoco.studies.quantization.analysis`).

    Per point (every swept key), the share of trials in the limit cycle and the cycle's
    amplitude and frequency beside the prediction; the sweep then also writes
    ``quantization.csv`` and ``quantization.png`` (against ``stiffness``).

    Attributes:
      stiffness: the swept stiffness key, the figure's x (empty: no such study).
    """

    stiffness: str = ""

    @property
    def enabled(self) -> bool:
        return bool(self.stiffness)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepCfg:
    """A sweep file, validated in its structure (the values are checked by
    :func:`plan_sweep`, against the scenario).

    Attributes:
      name: names the output folder (default: the file's name).
      description: one line for ``mhi-mujoco list``.
      base: a bundled scenario's name, or a scenario file (relative to the sweep file,
        or as ``run`` takes it).
      seeds: every point runs once per seed.
      fixed: the ``[set]`` overrides, (dotted key, value) pairs.
      grid: the ``[grid]`` axes, (dotted key, values).
      zipped: the ``[zip]`` lists, varied together, (dotted key, values).
      sample: the ``[sample]`` table.
      plot: the ``[plot]`` table.
      zwidth: the ``[zwidth]`` table.
      quantization: the ``[quantization]`` table.
      measures: registered measures added to every trial's row (``results.csv``
        columns after the metrics), by name.
      source_dir: the sweep file's folder (not a TOML key).
    """

    name: Annotated[str, Name()] = "sweep"
    description: Annotated[str, OneLine()] = ""
    base: str = ""
    seeds: tuple[int, ...] = (0,)
    fixed: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    zipped: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    sample: SampleCfg = dataclasses.field(default_factory=SampleCfg)
    plot: PlotCfg = dataclasses.field(default_factory=PlotCfg)
    zwidth: ZwidthCfg = dataclasses.field(default_factory=ZwidthCfg)
    quantization: QuantizationCfg = dataclasses.field(default_factory=QuantizationCfg)
    measures: tuple[str, ...] = ()
    source_dir: Path | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_fields(self, "")
        check_measures(self.measures, RESULT_METRICS, field="measures")
        if not self.base:
            raise ScenarioError(
                'base: missing; name the scenario to sweep, e.g. base = "wall_slide"'
            )
        _check_seeds(self.seeds)
        for key, values in self.grid:
            if not values:
                raise ScenarioError(f"grid.{key} = []: the grid is empty; give at least 1 value")
            _check_distinct("grid", key, values)
        lengths = {key: len(values) for key, values in self.zipped}
        if len(set(lengths.values())) > 1:
            listed = ", ".join(f"{k} has {n}" for k, n in lengths.items())
            raise ScenarioError(
                f"zip: lists of different lengths ({listed}); every [zip] list needs the "
                "same number of values"
            )
        for key, values in self.zipped:
            if not values:
                raise ScenarioError(f"zip.{key} = []: the zip is empty; give at least 1 value")
        if self.zipped:
            rows = [json.dumps(r, sort_keys=True) for r in zip_rows(self.zipped)]
            if len(set(rows)) != len(rows):
                raise ScenarioError("zip: two rows are the same; each point may appear once")
        if not self.keys:
            raise ScenarioError(
                "the sweep varies nothing: give [grid], [zip] or [sample] at least one key"
            )
        tables = [("set", k) for k, _ in self.fixed] + [(t, k) for t, k in self.swept()]
        seen: dict[str, str] = {}
        for table, key in tables:
            if key in ("seed", "description", "name"):
                hint = "give seeds at the top level" if key == "seed" else "it is not swept"
                raise ScenarioError(f"{table}.{key}: not a key to sweep ({hint})")
            if key in seen:
                raise ScenarioError(
                    f"{table}.{key}: already given in [{seen[key]}]; a key may appear once"
                )
            seen[key] = table
        for key in self.keys:
            if key == LABEL_PREFIX:
                raise ScenarioError(f"{key}: a label needs a name, e.g. label.device")
        for key in [k for k, _ in self.fixed] + [k for k, _, _ in self.sample.ranges]:
            if key.startswith(LABEL_PREFIX):
                raise ScenarioError(
                    f"{key}: a label names the points of [grid] or [zip]; it cannot be set "
                    "or sampled"
                )
        _check_plot(self.plot, self.keys, self.result_metrics)
        _check_zwidth(self.zwidth, self)
        if self.quantization.enabled and self.quantization.stiffness not in dict(self.grid):
            raise ScenarioError(
                f"quantization.stiffness = {self.quantization.stiffness!r}: must name a [grid] "
                f"key (grid: {', '.join(k for k, _ in self.grid) or 'none'})"
            )

    @property
    def result_metrics(self) -> tuple[str, ...]:
        """Every trial's result columns after its keys: the metrics, then the measures."""
        return (*RESULT_METRICS, *self.measures)

    def swept(self) -> list[tuple[str, str]]:
        """(table, key) of every swept key, in column order."""
        return (
            [("grid", k) for k, _ in self.grid]
            + [("zip", k) for k, _ in self.zipped]
            + [("sample", k) for k, _, _ in self.sample.ranges]
        )

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept keys, in column order: [grid], [zip], then [sample]."""
        return tuple(k for _, k in self.swept())

    @property
    def npoints(self) -> int:
        """Points before seeds: the product of the axes' lengths."""
        lengths = [len(v) for _, v in self.grid]
        if self.zipped:
            lengths.append(len(self.zipped[0][1]))
        if self.sample.ranges:
            lengths.append(self.sample.n)
        return math.prod(lengths)

    @property
    def ntrials(self) -> int:
        """Trials: points times seeds."""
        return self.npoints * len(self.seeds)

    @property
    def max_trials(self) -> int:
        """The most trials the sweep runs: :attr:`ntrials`, or under an adaptive Z-width
        design (:mod:`mhi_mujoco.studies.zwidth.adaptive`) per boundary its search's
        ⌈log₂(n + 1)⌉ grid stages and ``refine_steps`` more, ``search_seeds`` each, and
        its root's two stiffness values with every seed."""
        z = self.zwidth
        if not (z.enabled and z.design == "adaptive"):
            return self.ntrials
        grid = dict(self.grid)[z.stiffness]
        boundaries = self.npoints // len(grid)
        stages = math.ceil(math.log2(len(grid) + 1)) + z.refine_steps
        return boundaries * (stages * z.search_seeds + 2 * len(self.seeds))

    def to_data(self) -> dict[str, Any]:
        """The resolved sweep as plain data, in the file's shape (a TOML document)."""
        data: dict[str, Any] = {"name": self.name, "base": self.base, "seeds": list(self.seeds)}
        if self.description:
            data["description"] = self.description
        if self.measures:
            data["measures"] = list(self.measures)
        for table, pairs in (("set", self.fixed), ("grid", self.grid), ("zip", self.zipped)):
            if pairs:
                data[table] = {k: plain_data(v) for k, v in pairs}
        if self.sample.ranges:
            data["sample"] = {"n": self.sample.n, "seed": self.sample.seed} | {
                k: [lo, hi] for k, lo, hi in self.sample.ranges
            }
        if self.zwidth.enabled:
            data["zwidth"] = dataclasses.asdict(self.zwidth)
            data["zwidth"]["root_offsets"] = list(self.zwidth.root_offsets)
        if self.quantization.enabled:
            data["quantization"] = dataclasses.asdict(self.quantization)
        plot = {k: v for k, v in dataclasses.asdict(self.plot).items() if v}
        if plot:
            data["plot"] = {k: list(v) if isinstance(v, tuple) else v for k, v in plot.items()}
        return data


# A Z-width study's designs (ZwidthCfg.design).
ZWIDTH_DESIGNS = ("grid", "adaptive")

# The unit suffixes a Z-width study's keys may carry (the figure converts from them).
_STIFFNESS_UNITS = ("_n_per_m", "_n_per_mm")
_DAMPING_UNITS = ("_n_s_per_m", "_n_s_per_mm")


def _check_zwidth(zwidth: ZwidthCfg, cfg: SweepCfg) -> None:
    if not zwidth.enabled and not zwidth.damping:
        return
    grid = dict(cfg.grid)
    for field in ("stiffness", "damping"):
        key = getattr(zwidth, field)
        if key not in grid:
            raise ScenarioError(
                f"zwidth.{field} = {key!r}: must name a [grid] key "
                f"(the grid's keys: {', '.join(grid) or 'none'})"
            )
    if zwidth.stiffness == zwidth.damping:
        raise ScenarioError("zwidth: stiffness and damping must be two different keys")
    for field, units in (("stiffness", _STIFFNESS_UNITS), ("damping", _DAMPING_UNITS)):
        key = getattr(zwidth, field)
        if not key.endswith(units):
            raise ScenarioError(
                f"zwidth.{field} = {key!r}: must be a {field} key, its unit in its name "
                f"({' or '.join(units)})"
            )
        if not all(map(is_number, grid[key])):
            raise ScenarioError(f"grid.{key}: a Z-width study's {field} values must be numbers")
    if len(grid[zwidth.stiffness]) < 2:
        raise ScenarioError(
            f"grid.{zwidth.stiffness}: a Z-width study needs at least 2 stiffness values "
            "to bracket a boundary"
        )
    if not 0.0 < zwidth.unstable_fraction <= 1.0:
        raise ScenarioError(
            f"zwidth.unstable_fraction = {zwidth.unstable_fraction!r}: must be in (0, 1]"
        )
    if zwidth.design not in ZWIDTH_DESIGNS:
        raise ScenarioError(
            f"zwidth.design = {zwidth.design!r}: must be one of {', '.join(ZWIDTH_DESIGNS)}"
        )
    if zwidth.design == "adaptive" and not 1 <= zwidth.search_seeds <= len(cfg.seeds):
        raise ScenarioError(
            f"zwidth.search_seeds = {zwidth.search_seeds!r}: must be in [1, {len(cfg.seeds)}] "
            "(the sweep's seeds)"
        )
    if not 0 <= zwidth.refine_steps <= 10:
        raise ScenarioError(f"zwidth.refine_steps = {zwidth.refine_steps!r}: must be in [0, 10]")
    low, high = zwidth.root_offsets
    if not (-1.0 < low < high and math.isfinite(high)):
        raise ScenarioError(
            f"zwidth.root_offsets = {list(zwidth.root_offsets)!r}: give two offsets "
            "[low, high] with -1 < low < high"
        )
    if zwidth.design == "adaptive" and (cfg.sample.ranges or len(cfg.seeds) < 2):
        raise ScenarioError(
            "zwidth.design = 'adaptive': needs at least 2 seeds and no [sample] table"
        )


def zip_rows(zipped: tuple[tuple[str, tuple[Any, ...]], ...]) -> list[tuple[Any, ...]]:
    """The rows of [zip] lists of one length: the i-th value of every list."""
    return list(zip(*(values for _, values in zipped), strict=True))


def _check_seeds(seeds: tuple[int, ...]) -> None:
    if not seeds:
        raise ScenarioError("seeds = []: give at least one seed (or an integer N for 0..N-1)")
    if len(seeds) > _MAX_SEEDS:
        raise ScenarioError(f"seeds: {len(seeds)} seeds; at most {_MAX_SEEDS}")
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ScenarioError(
                f"seeds: {seed!r} is not a seed; each must be an integer in [0, 2**63)"
            )
    if len(set(seeds)) != len(seeds):
        raise ScenarioError("seeds: a seed appears twice; each may appear once")


def _check_distinct(table: str, key: str, values: tuple[Any, ...]) -> None:
    texts = [json.dumps(v, sort_keys=True) for v in values]
    for i, text in enumerate(texts):
        if text in texts[:i]:
            raise ScenarioError(f"{table}.{key}: {values[i]!r} appears twice; each value once")


def _check_number(name: str, field: str) -> None:
    """A plotted metric must be a number (a flag counts as 0 or 1), not text."""
    if name in TEXT_METRICS:
        raise ScenarioError(
            f"plot.{field} = {name!r}: a text metric (one of "
            f"{', '.join(sorted(TEXT_METRICS))}), not a number; plot unstable, or "
            "growth_rate_per_s"
        )


def _check_plot(plot: PlotCfg, keys: tuple[str, ...], results: tuple[str, ...]) -> None:
    swept = ", ".join(keys)
    metrics = ", ".join(results)
    for field in ("x", "hue"):
        value = getattr(plot, field)
        if value and value not in keys:
            raise ScenarioError(f"plot.{field} = {value!r}: not a swept key; swept: {swept}")
    heatmap = len(plot.y) == 1 and plot.y[0] in keys
    if heatmap:
        if plot.y[0] in (plot.x, plot.hue):
            raise ScenarioError(f"plot.y = {plot.y[0]!r}: already on another axis of the plot")
    else:
        for name in plot.y:
            if name not in results:
                raise ScenarioError(
                    f"plot.y = {name!r}: neither a metric nor a swept key; metrics: {metrics}; "
                    f"swept: {swept}"
                )
            _check_number(name, "y")
        if plot.z:
            raise ScenarioError(
                "plot.z: only a heatmap has one; make plot.y a second swept key, or drop z"
            )
    for name in plot.z:
        if name not in results:
            raise ScenarioError(f"plot.z = {name!r}: not a metric; metrics: {metrics}")
        _check_number(name, "z")
    if plot.hue and plot.hue == plot.x:
        raise ScenarioError(f"plot.hue = {plot.hue!r}: already the x axis")


def plain_data(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [plain_data(v) for v in value]
    return value


# --- reading a sweep file ---


def load_sweep(name_or_path: str, overrides: Sequence[str] = ()) -> SweepCfg:
    """Read and check a sweep file.

    Args:
      name_or_path: a sweep file, or a bundled sweep's name.
      overrides: ``key=value`` strings on the sweep file's keys: ``seeds=2``,
        ``set.duration_s=1``, ``grid.wall.stiffness_n_per_mm=[0.3, 0.6]``.

    Raises:
      ScenarioError: a syntax error, an unknown key, a wrong type or a bad value.
    """
    path, data = read_file(name_or_path, "sweep")
    data.setdefault("name", path.stem)
    return sweep_from_dict(data, overrides, source_dir=path.resolve().parent)


def sweep_from_dict(
    data: dict[str, Any], overrides: Sequence[str] = (), source_dir: Path | None = None
) -> SweepCfg:
    """Check parsed sweep data (and ``--set`` overrides on it) into a :class:`SweepCfg`."""
    data = dict(data)
    for table in _TABLES:
        if table in data:
            data[table] = _flatten(_table(data[table], table), table)
    for override in overrides:
        _apply_sweep_override(data, override)
    for key in data:
        if key not in _TOP_KEYS:
            raise ScenarioError(
                f"unknown key {key!r} in the sweep file; valid keys: {', '.join(_TOP_KEYS)}"
            )
    sample = dict(data.get("sample", {}))
    kwargs = {
        "name": _typed(data, "name", str, "sweep"),
        "description": _typed(data, "description", str, ""),
        "base": _typed(data, "base", str, ""),
        "seeds": _seeds(data.get("seeds", [0])),
        "fixed": tuple(data.get("set", {}).items()),
        "grid": _lists(data.get("grid", {}), "grid"),
        "zipped": _lists(data.get("zip", {}), "zip"),
        "sample": SampleCfg(
            n=_typed(sample, "n", int, 0, "sample.n"),
            seed=_typed(sample, "seed", int, 0, "sample.seed"),
            ranges=tuple(
                (key, *_range(key, value))
                for key, value in sample.items()
                if key not in ("n", "seed")
            ),
        ),
        "plot": _plot(data.get("plot", {})),
        "zwidth": _zwidth(data.get("zwidth", {})),
        "quantization": _quantization(data.get("quantization", {})),
        "measures": _names(data.get("measures", []), "measures"),
        "source_dir": source_dir,
    }
    return SweepCfg(**kwargs)


def _names(value: Any, field: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(f'{field} = {value!r}: must be a list of names, e.g. ["felt"]')
    return tuple(value)


def _table(value: Any, name: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{name} = {value!r}: must be a table")
    return value


def _flatten(table: dict[str, Any], name: str, prefix: str = "") -> dict[str, Any]:
    """Nested tables as dotted keys: ``wall.stiffness_n_per_mm`` however it is written."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and name != "plot":
            flat.update(_flatten(value, name, dotted + "."))
        elif dotted in flat:
            raise ScenarioError(f"{name}.{dotted}: given twice")
        else:
            flat[dotted] = value
    return flat


def _apply_sweep_override(data: dict[str, Any], override: str) -> None:
    keys, value = parse_override(override)
    head, rest = keys[0], ".".join(keys[1:])
    if not rest:
        data[head] = value
    elif head in _TABLES:
        table = _table(data.setdefault(head, {}), head)
        if isinstance(value, dict) and head != "plot":
            table.update(_flatten(value, head, rest + "."))
        else:
            table[rest] = value
    else:
        raise ScenarioError(
            f"--set {override!r}: {head} is not a table of a sweep file; the tables are "
            f"{', '.join(_TABLES)} (e.g. --set set.duration_s=1, --set seeds=2)"
        )


def _typed(data: dict, key: str, kind: type, default: Any, field: str | None = None) -> Any:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, kind):
        noun = {str: "a string", int: "an integer"}[kind]
        raise ScenarioError(f"{field or key} = {value!r}: must be {noun}")
    return value


def _number(data: dict, key: str, default: float, field: str) -> float:
    value = data.get(key, default)
    if not is_number(value):
        raise ScenarioError(f"{field} = {value!r}: must be a number")
    return float(value)


def _seeds(value: Any) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= _MAX_SEEDS:
            raise ScenarioError(
                f"seeds = {value}: an integer N runs seeds 0..N-1; N must be in [1, {_MAX_SEEDS}]"
            )
        return tuple(range(value))
    if not isinstance(value, list):
        raise ScenarioError(f"seeds = {value!r}: give a list of seeds or an integer N for 0..N-1")
    return tuple(value)


def _lists(table: dict[str, Any], name: str) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    for key, values in table.items():
        if not isinstance(values, list):
            raise ScenarioError(
                f"{name}.{key} = {values!r}: must be a list of values (put a single value in [set])"
            )
    return tuple((key, tuple(values)) for key, values in table.items())


def _range(key: str, value: Any) -> tuple[float, float]:
    if not (isinstance(value, list) and len(value) == 2 and all(map(is_number, value))):
        raise ScenarioError(f"sample.{key} = {value!r}: give a range [low, high] of two numbers")
    return float(value[0]), float(value[1])


_ZWIDTH_KEYS = (
    "stiffness", "damping", "unstable_fraction", "design", "search_seeds", "refine_steps",
    "root_offsets",
)  # fmt: skip


def _zwidth(table: dict[str, Any]) -> ZwidthCfg:
    unknown = sorted(set(table) - set(_ZWIDTH_KEYS))
    if unknown:
        raise ScenarioError(f"zwidth.{unknown[0]}: unknown key (valid: {', '.join(_ZWIDTH_KEYS)})")
    offsets = table.get("root_offsets", [-0.08, 0.0])
    if not (isinstance(offsets, list) and len(offsets) == 2 and all(map(is_number, offsets))):
        raise ScenarioError(
            f"zwidth.root_offsets = {offsets!r}: give two numbers [low, high], e.g. [-0.08, 0]"
        )
    return ZwidthCfg(
        stiffness=_typed(table, "stiffness", str, "", "zwidth.stiffness"),
        damping=_typed(table, "damping", str, "", "zwidth.damping"),
        unstable_fraction=_number(table, "unstable_fraction", 0.5, "zwidth.unstable_fraction"),
        design=_typed(table, "design", str, "grid", "zwidth.design"),
        search_seeds=_typed(table, "search_seeds", int, 2, "zwidth.search_seeds"),
        refine_steps=_typed(table, "refine_steps", int, 2, "zwidth.refine_steps"),
        root_offsets=(float(offsets[0]), float(offsets[1])),
    )


def _quantization(table: dict[str, Any]) -> QuantizationCfg:
    unknown = [k for k in table if k != "stiffness"]
    if unknown:
        raise ScenarioError(f"quantization.{unknown[0]}: unknown key (valid: stiffness)")
    return QuantizationCfg(stiffness=_typed(table, "stiffness", str, "", "quantization.stiffness"))


def _plot(table: dict[str, Any]) -> PlotCfg:
    fields = {f.name for f in dataclasses.fields(PlotCfg)}
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key not in fields:
            raise ScenarioError(
                f"unknown key 'plot.{key}' in [plot]; valid keys: {', '.join(sorted(fields))}"
            )
        if key in ("y", "z"):
            names = [value] if isinstance(value, str) else value
            if not isinstance(names, list) or not all(isinstance(v, str) for v in names):
                raise ScenarioError(f"plot.{key} = {value!r}: must be a name or a list of names")
            kwargs[key] = tuple(names)
        else:
            kwargs[key] = _typed(table, key, str, "", f"plot.{key}")
    return PlotCfg(**kwargs)


# --- points ---


def latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """``n`` points in [0, 1)^d, exactly one in each of the ``n`` equal strata of every
    axis (McKay, Beckman and Conover, Technometrics 21, 1979), (n, d): SciPy's
    ``qmc.LatinHypercube``, seeded (the SciPy version is in ``sweep.json``)."""
    from scipy.stats import qmc

    return qmc.LatinHypercube(d=d, rng=np.random.default_rng([seed, 29])).random(n)


def is_number(value: Any) -> bool:
    """A TOML number (an integer or a float, not a boolean)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)
