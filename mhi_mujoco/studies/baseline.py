"""A pinned baseline of a scenario's headline numbers, and the check of a fresh run
against it: what a lab keeps under its CI.

A baseline (``BASELINE.json``) says what to run (a scenario, its ``--set`` overrides, the
estimators side by side, the measures, the seeds) and what came out: for each trial
(estimator) and each headline number, its value on every seed, their mean and their
seed-to-seed standard deviation s. A check runs the same and compares each number's
mean over the seeds with the pinned one. The tolerance is taken from the spread:

    tolerance = k · s · √(2/n)                                 (k = 3, n seeds)

the difference of two means of n seeds each, at k standard errors (a change smaller than
that is not told apart from another draw of seeds), floored at ``rtol`` of the pinned
mean (a number that does not move from seed to seed, or a platform's last bits). The
same scenario and seeds give the same numbers (the testbed is deterministic), so a check
on an unchanged tree moves nothing; what moves is what a change did.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mhi_mujoco.analysis.leaderboard import summarize
from mhi_mujoco.core.errors import MhiError, ScenarioError
from mhi_mujoco.core.versions import versions
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import Scenario, load_scenario

KIND = "mhi-mujoco baseline"
FORMAT = 1
# The headline numbers a baseline pins unless told otherwise.
DEFAULT_METRICS = (
    "felt_vibration_n",
    "vibration_rms_n",
    "force_jump_max_n",
    "estimate_error_rms_m",
    "lag_s",
)
K_STANDARD_ERRORS = 3.0
RTOL = 1e-9


class BaselineError(MhiError):
    """A baseline file that cannot be read, or a check whose numbers moved."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class BaselineCfg:
    """What a baseline runs.

    Attributes:
      scenario: a scenario file or a bundled scenario's name.
      overrides: its ``--set`` overrides (``KEY=VALUE``).
      estimators: the estimators run side by side (one trial each); empty: the
        scenario's own.
      measures: registered measures added to the metrics (``--measure``).
      metrics: the headline numbers pinned.
      seeds: the seeds each trial runs with.
      k: standard errors of a difference of means a number may move.
      rtol: the tolerance's floor, relative to the pinned mean.
    """

    scenario: str
    overrides: tuple[str, ...] = ()
    estimators: tuple[str, ...] = ()
    measures: tuple[str, ...] = ()
    metrics: tuple[str, ...] = DEFAULT_METRICS
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    k: float = K_STANDARD_ERRORS
    rtol: float = RTOL

    def __post_init__(self) -> None:
        if len(self.seeds) < 2:
            raise ScenarioError(
                f"seeds = {list(self.seeds)!r}: a baseline needs at least 2 seeds (its "
                "tolerance is their spread)"
            )
        if len(set(self.seeds)) != len(self.seeds):
            raise ScenarioError(f"seeds = {list(self.seeds)!r}: each seed once")
        if not (math.isfinite(self.k) and self.k > 0):
            raise ScenarioError(f"k = {self.k!r}: must be a finite number > 0")
        if not (math.isfinite(self.rtol) and self.rtol >= 0):
            raise ScenarioError(f"rtol = {self.rtol!r}: must be a finite number >= 0")
        if not self.metrics:
            raise ScenarioError("metrics: pin at least one headline number")


def batch_trials(
    scenario: str, overrides: Sequence[str] = (), estimators: Sequence[str] = ()
) -> list[Scenario]:
    """The trials of one batch: the scenario with ``overrides``, once per estimator of
    ``estimators`` (none: once, with its own)."""
    base = load_scenario(scenario, list(overrides))
    return [base.with_estimator(name) for name in estimators] or [base]


def measure(cfg: BaselineCfg, nthread: int = 0) -> dict[str, dict[str, list[float | None]]]:
    """Each trial's headline numbers on every seed: ``{trial: {metric: [value per seed]}}``
    (a trial is named after its estimator). Every seed's trials run as one batch.

    Raises:
      ScenarioError: a bad scenario, override, estimator, measure or metric name.
    """
    values: dict[str, dict[str, list[float | None]]] = {}
    for seed in cfg.seeds:
        trials = batch_trials(cfg.scenario, [*cfg.overrides, f"seed={seed}"], cfg.estimators)
        rows = summarize(simulate(trials, nthread=nthread), measures=cfg.measures)
        for trial, row in zip(trials, rows, strict=True):
            unknown = [m for m in cfg.metrics if m not in row]
            if unknown:
                raise ScenarioError(
                    f"metrics: {', '.join(map(repr, unknown))} not among a summary's keys "
                    f"({', '.join(row)})"
                )
            numbers = values.setdefault(trial.estimator.name, {})
            for name in cfg.metrics:
                numbers.setdefault(name, []).append(_number(row[name]))
    return values


def pin(cfg: BaselineCfg, nthread: int = 0) -> dict[str, Any]:
    """The contents of a baseline file for ``cfg``: its configuration, and each trial's
    numbers with their mean, spread and tolerance."""
    trials = {
        trial: {name: _statistics(seeds, cfg) for name, seeds in numbers.items()}
        for trial, numbers in measure(cfg, nthread).items()
    }
    return {
        "kind": KIND,
        "format": FORMAT,
        "config": {k: list(v) if isinstance(v, tuple) else v for k, v in _fields(cfg).items()},
        "trials": trials,
        "versions": versions(),
    }


def load(path: Path) -> tuple[BaselineCfg, dict[str, Any]]:
    """A baseline file's configuration and its contents.

    Raises:
      BaselineError: a file that is missing or is not a baseline of this format.
    """
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BaselineError(f"baseline {path}: no such file") from None
    except (OSError, json.JSONDecodeError) as error:
        raise BaselineError(f"baseline {path}: not readable as JSON ({error})") from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise BaselineError(f"baseline {path}: not a baseline (its kind is not {KIND!r})")
    if data.get("format") != FORMAT:
        raise BaselineError(
            f"baseline {path}: format {data.get('format')!r}, this version reads {FORMAT}"
        )
    config = dict(data.get("config", {}))
    fields = {f.name for f in dataclasses.fields(BaselineCfg)}
    unknown = sorted(set(config) - fields)
    if unknown:
        raise BaselineError(f"baseline {path}: unknown config keys {', '.join(unknown)}")
    if "scenario" not in config:
        raise BaselineError(f"baseline {path}: its config names no scenario")
    values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in config.items()}
    try:
        cfg = BaselineCfg(**values)
    except TypeError as error:  # a value of the wrong kind
        raise BaselineError(f"baseline {path}: its config is not valid ({error})") from None
    return cfg, data


@dataclasses.dataclass(frozen=True)
class Change:
    """One headline number of one trial, pinned against now."""

    trial: str
    metric: str
    pinned: float | None
    now: float | None
    tolerance: float

    @property
    def moved(self) -> bool:
        """Beyond its tolerance (or defined on one side only)."""
        if self.pinned is None or self.now is None:
            return (self.pinned is None) != (self.now is None)
        return abs(self.now - self.pinned) > self.tolerance


def compare(cfg: BaselineCfg, data: dict[str, Any], nthread: int = 0) -> list[Change]:
    """Run ``cfg`` again and compare every pinned number's mean over the seeds."""
    now = measure(cfg, nthread)
    changes = []
    for trial, numbers in data["trials"].items():
        for name, pinned in numbers.items():
            seeds = now.get(trial, {}).get(name)
            mean = None if seeds is None else _statistics(seeds, cfg)["mean"]
            changes.append(Change(trial, name, pinned["mean"], mean, pinned["tolerance"]))
    return changes


def format_changes(changes: Sequence[Change]) -> str:
    """The table of a check: every number, pinned and now, its change against its
    tolerance, and whether it moved."""
    header = ("trial", "metric", "pinned", "now", "change", "tolerance", "")
    rows = [header]
    for c in changes:
        change = "–" if c.pinned is None or c.now is None else f"{c.now - c.pinned:+.4g}"
        rows.append(
            (c.trial, c.metric, _cell(c.pinned), _cell(c.now), change, f"{c.tolerance:.3g}",
             "MOVED" if c.moved else "ok")
        )  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ("  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in rows)
    return "\n".join(line.rstrip() for line in lines)


def check(path: Path, nthread: int = 0) -> tuple[list[Change], str]:
    """Check the baseline at ``path``: its changes and their table.

    Raises:
      BaselineError: the file is not a baseline of this format.
    """
    cfg, data = load(path)
    changes = compare(cfg, data, nthread)
    return changes, format_changes(changes)


def _statistics(seeds: Sequence[float | None], cfg: BaselineCfg) -> dict[str, Any]:
    """A number's seeds, mean, spread (sample sd) and tolerance (module docstring)."""
    finite = np.array([v for v in seeds if v is not None], dtype=float)
    if len(finite) < len(seeds) or len(finite) == 0:
        return {"seeds": list(seeds), "mean": None, "sd": None, "tolerance": 0.0}
    mean, sd = float(finite.mean()), float(finite.std(ddof=1))
    tolerance = max(cfg.k * sd * math.sqrt(2.0 / len(finite)), cfg.rtol * abs(mean))
    return {"seeds": list(seeds), "mean": mean, "sd": sd, "tolerance": tolerance}


def _number(value: Any) -> float | None:
    if value is None or isinstance(value, str):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _cell(value: float | None) -> str:
    return "–" if value is None else f"{value:.6g}"


def _fields(cfg: BaselineCfg) -> dict[str, Any]:
    return {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
