"""How sure the Table-2 prediction is: the threshold ratio's sensitivity to each unknown.

The prediction rests on assumptions the paper does not pin down: what the subjects felt
(the detector's frequency weighting), how they touched the wall (the protocol, their
walking or tapping speed), how alike they were (the sensitivity spread), how sharply
they decided (the psychometric slope), and the device (the heading quantum, the
platform's control mode, friction, damping, a compliant mount). A sensitivity study
varies each one at a time over its documented plausible range, around a baseline
experiment, and reports what the smoother / raw threshold ratio does.

A study file is a sweep file (``scenarios/sweeps``) that names an ``experiment`` instead
of a ``base`` scenario, and lists its unknowns::

    experiment = "paper_table2"

    [[unknown]]
    name = "sensitivity spread"
    key = "panel.sensitivity_spread_db"     # an experiment key, as --set takes it
    values = [2.0, 6.0]
    source = "panel.py: several dB between people"

    [[unknown]]
    name = "device: compliant mount"
    variants = [{ "scenario.device.mount_stiffness_n_per_m" = 2e5, ... }]
    labels = ["50 Hz mount"]

``key = "experiment"`` swaps the experiment file itself (another protocol). An unknown
with ``in_interval = false`` is a probe: run and reported, but not part of the interval
(what it would take to reproduce the paper's spread, say).

Variants that differ from each other only in what is analysed after the simulation (the
panel's sensitivity spread and psychometric function, the detector) share one
simulation (``experiment.protocol.analyse``): the study simulates each distinct set of trials
once.

The interval. Each unknown's swing is the distance from the baseline ratio to the
lowest and to the highest ratio among its variants. The interval adds the swings of the
unknowns in quadrature below and above the baseline, with the panel's own sampling
uncertainty (a bootstrap over subjects of the baseline's ratio, 95 %) as one more
term: a first-order combination that treats the unknowns as independent and their
effects as additive; the envelope (the lowest and the highest ratio of any one variant)
is reported beside it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.files import read_file
from mhi_mujoco.core.validation import Name, OneLine, check_fields
from mhi_mujoco.outputs.progress import SessionTimes, overall
from mhi_mujoco.studies.executors import Executor
from mhi_mujoco.studies.experiment.protocol import (
    PAPER_TABLE_2,
    ExperimentCfg,
    ExperimentResult,
    TrialMeasures,
    analyse,
    load_experiment,
    measure_trials,
    plan_trials,
    representative_subjects,
    trial_scenario,
)
from mhi_mujoco.studies.sweep.file import plain_data

# The paper's ratio of the two Table-2 means.
PAPER_RATIO = PAPER_TABLE_2["smoother"][0] / PAPER_TABLE_2["raw"][0]
_CALIBRATION_KEYS = ("level_n", "calibrate_to_n_per_mm", "calibrate_estimator", "calibrate_tie")
# Keys of an experiment that only the analysis reads (see ``experiment.protocol.analyse``).
_ANALYSIS_KEYS = {
    "panel": ("sensitivity_spread_db", "psychometric", "psychometric_width_db"),
    "protocol": ("recorded_subjects", "threshold_rule", "panels"),
    "annoyance": (*_CALIBRATION_KEYS, "measure"),
}
_STUDY_KEYS = ("name", "description", "experiment", "unknown", "bootstrap", "seed")
_UNKNOWN_KEYS = ("name", "key", "values", "variants", "labels", "source", "in_interval")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Unknown:
    """One assumption of the prediction and the values it is tried at.

    Attributes:
      name: what is varied, for the figure and the tables.
      variants: each variant's overrides, (dotted key, value) pairs; the key
        ``experiment`` names another experiment file.
      labels: one label per variant.
      source: where its plausible range comes from.
      in_interval: whether it counts towards the prediction interval (False: a probe).
    """

    name: Annotated[str, OneLine()]
    variants: tuple[tuple[tuple[str, Any], ...], ...]
    labels: tuple[str, ...]
    source: str = ""
    in_interval: bool = True

    def __post_init__(self) -> None:
        check_fields(self, "unknown.")
        if not self.name:
            raise ScenarioError("unknown.name: empty; name what is varied")
        if not self.variants:
            raise ScenarioError(f"unknown {self.name!r}: no values; give values or variants")
        if len(self.labels) != len(self.variants):
            raise ScenarioError(
                f"unknown {self.name!r}: {len(self.labels)} labels for "
                f"{len(self.variants)} variants; give one label per variant"
            )
        if len(set(self.labels)) != len(self.labels):
            raise ScenarioError(f"unknown {self.name!r}: labels = {list(self.labels)!r}: "
                                "each label may appear once")  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyCfg:
    """A sensitivity study: a baseline experiment and its unknowns.

    Attributes:
      name: names the output folder.
      description: one line for ``mhi-mujoco list``.
      experiment: the baseline experiment (a bundled name or a file).
      unknowns: what is varied, one at a time.
      bootstrap: resamples of the panel for the baseline ratio's sampling interval.
      seed: seeds the bootstrap.
      source_dir: the study file's folder (not a TOML key).
    """

    name: Annotated[str, Name()] = "sensitivity"
    description: Annotated[str, OneLine()] = ""
    experiment: str = ""
    unknowns: tuple[Unknown, ...] = ()
    bootstrap: int = 2000
    seed: int = 0
    source_dir: Path | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_fields(self, "")
        if not self.experiment:
            raise ScenarioError('experiment: missing; name the baseline, e.g. "paper_table2"')
        if not self.unknowns:
            raise ScenarioError("the study varies nothing: give at least one [[unknown]]")
        names = [u.name for u in self.unknowns]
        if len(set(names)) != len(names):
            raise ScenarioError("unknown.name: each unknown may appear once")
        if not 0 <= self.bootstrap <= 100_000:
            raise ScenarioError(f"bootstrap = {self.bootstrap}: must be in [0, 100000]")
        if not 0 <= self.seed < 2**63:
            raise ScenarioError(f"seed = {self.seed}: must be in [0, 2**63)")

    @property
    def nvariants(self) -> int:
        return sum(len(u.variants) for u in self.unknowns)


def load_study(name_or_path: str) -> StudyCfg:
    """Read and check a study file (see the module docstring)."""
    path, data = read_file(name_or_path, "sensitivity")
    for key in data:
        if key not in _STUDY_KEYS:
            raise ScenarioError(
                f"unknown key {key!r} in the study file; valid keys: {', '.join(_STUDY_KEYS)}"
            )
    tables = data.get("unknown", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ScenarioError("unknown: must be a list of tables, written [[unknown]]")
    local = path.resolve().parent / str(data.get("experiment", ""))
    experiment = str(local) if local.is_file() else str(data.get("experiment", ""))
    return StudyCfg(
        name=str(data.get("name", path.stem)),
        description=str(data.get("description", "")),
        experiment=experiment,
        unknowns=tuple(_unknown(t, i) for i, t in enumerate(tables)),
        bootstrap=_integer(data, "bootstrap", 2000),
        seed=_integer(data, "seed", 0),
        source_dir=path.resolve().parent,
    )


def _integer(data: dict, key: str, default: int) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{key} = {value!r}: must be an integer")
    return value


def _unknown(table: dict[str, Any], index: int) -> Unknown:
    where = f"unknown[{index}]"
    for key in table:
        if key not in _UNKNOWN_KEYS:
            raise ScenarioError(
                f"{where}: unknown key {key!r}; valid keys: {', '.join(_UNKNOWN_KEYS)}"
            )
    name = table.get("name")
    if not isinstance(name, str):
        raise ScenarioError(f"{where}.name: missing; name what is varied")
    if ("key" in table) == ("variants" in table):
        raise ScenarioError(
            f"unknown {name!r}: give either key and values, or variants (a list of tables)"
        )
    if "key" in table:
        key, values = table["key"], table.get("values")
        if not isinstance(key, str) or not isinstance(values, list) or not values:
            raise ScenarioError(
                f"unknown {name!r}: key must be a dotted key and values a non-empty list"
            )
        variants = tuple(((key, v),) for v in values)
        default_labels = [str(plain_data(v)) for v in values]
    else:
        tables = table["variants"]
        if not isinstance(tables, list) or not all(isinstance(v, dict) and v for v in tables):
            raise ScenarioError(f"unknown {name!r}: variants must be a list of non-empty tables")
        variants = tuple(tuple(v.items()) for v in tables)
        default_labels = [", ".join(f"{k}={plain_data(x)}" for k, x in v) for v in variants]
    labels = table.get("labels", default_labels)
    if not isinstance(labels, list) or not all(isinstance(x, str) for x in labels):
        raise ScenarioError(f"unknown {name!r}: labels must be a list of strings")
    in_interval = table.get("in_interval", True)
    if not isinstance(in_interval, bool):
        raise ScenarioError(f"unknown {name!r}: in_interval = {in_interval!r}: true or false")
    return Unknown(
        name=name,
        variants=variants,
        labels=tuple(labels),
        source=str(table.get("source", "")),
        in_interval=in_interval,
    )


@dataclasses.dataclass(frozen=True)
class Variant:
    """One experiment of a study: the baseline (``unknown`` None) or one variant."""

    unknown: Unknown | None
    label: str
    pairs: tuple[tuple[str, Any], ...]
    cfg: ExperimentCfg


def plan_study(
    study: StudyCfg, overrides: Sequence[str] = (), baseline: ExperimentCfg | None = None
) -> list[Variant]:
    """The baseline and every variant, each loaded and checked before anything runs.

    Args:
      study: the study.
      overrides: ``--set`` strings applied to every experiment of the study (e.g. a
        smaller panel), before each variant's own.
      baseline: the baseline experiment, already loaded (None: the study's).
    """
    source = study.experiment
    if baseline is not None:  # its own file, wherever it is
        source = str(baseline.source) if baseline.source is not None else baseline.name
    if baseline is None:
        baseline = load_experiment(study.experiment, overrides)
    planned = [Variant(None, "baseline", (), baseline)]
    for unknown in study.unknowns:
        for label, pairs in zip(unknown.labels, unknown.variants, strict=True):
            experiment = dict(pairs).get("experiment", source)
            rest = [(k, plain_data(v)) for k, v in pairs if k != "experiment"]
            try:
                cfg = load_experiment(str(experiment), overrides, rest, "[[unknown]] ")
            except ScenarioError as error:
                raise ScenarioError(f"unknown {unknown.name!r}, {label!r}: {error}") from None
            planned.append(Variant(unknown, label, tuple(pairs), cfg))
    return planned


def simulation_key(cfg: ExperimentCfg) -> str:
    """What decides an experiment's simulated trials: its resolved configuration less
    the keys only the analysis reads (``_ANALYSIS_KEYS``; the felt measure's weighting
    curve is applied while simulating, so it stays)."""
    from mhi_mujoco.studies.experiment.protocol import resolved_dict

    data = copy.deepcopy(resolved_dict(cfg))
    for table, keys in _ANALYSIS_KEYS.items():
        for key in keys:
            data[table].pop(key)
    return json.dumps(data, sort_keys=True, default=str)


@dataclasses.dataclass(frozen=True)
class StudyResult:
    study: StudyCfg
    baseline: ExperimentResult
    rows: list[dict[str, Any]]  # one per variant, the baseline first
    interval: dict[str, Any]  # ``prediction_interval``
    simulations: int  # distinct simulations run
    wall_time_s: float


def run_study(
    study: StudyCfg,
    overrides: Sequence[str] = (),
    *,
    baseline: ExperimentCfg | None = None,
    nthread: int = 0,
    progress: bool = False,
    on_variant: Callable[[int, int, str], None] | None = None,
    executor: Executor | None = None,
    times: SessionTimes | None = None,
) -> StudyResult:
    """Run the baseline and every variant, sharing simulations where they can, under one
    overall bar of the study's trials (``outputs.progress``; its counts added to
    ``times``)."""
    from mhi_mujoco.studies.experiment.summary import summarize_experiment

    planned = plan_study(study, overrides, baseline)
    simulated: dict[str, TrialMeasures] = {}
    results: list[ExperimentResult] = []
    keys = [simulation_key(v.cfg) for v in planned]
    total = simulated_trials(planned)
    with overall(total, study.name, progress=progress, times=times) as bar:
        for number, (variant, key) in enumerate(zip(planned, keys, strict=True)):
            if on_variant is not None:
                label = variant.label + ("" if key not in simulated else " (re-analysed)")
                with bar.aside():
                    on_variant(number, len(planned), label)
            subjects, trials = plan_trials(variant.cfg)
            recorded = representative_subjects(subjects, variant.cfg.protocol.recorded_subjects)
            if key not in simulated:
                by_index = {s.index: s for s in subjects}
                scenarios = [trial_scenario(variant.cfg, by_index[t.subject], t) for t in trials]
                keep = [i for i, t in enumerate(trials) if t.subject in recorded]
                simulated[key] = measure_trials(
                    variant.cfg,
                    scenarios,
                    nthread=nthread,
                    progress=progress,
                    keep_force=keep if number == 0 else [],
                    executor=executor,
                    on_chunk=bar.counter(),
                )
            results.append(analyse(variant.cfg, trials, simulated[key], recorded))
    summaries = [summarize_experiment(r) for r in results]
    rows = [_row(v, s) for v, s in zip(planned, summaries, strict=True)]
    interval = prediction_interval(study, planned, rows, results[0])
    wall = sum(m.wall_time_s for m in simulated.values())
    return StudyResult(study, results[0], rows, interval, len(simulated), wall)


def _row(variant: Variant, summary: dict[str, Any]) -> dict[str, Any]:
    """One line of ``sensitivity.csv``."""
    t = summary["thresholds_n_per_mm"]
    raw, smoother = t.get("raw", {}), t.get("smoother", {})

    def get(entry: Any, *path: str) -> Any:
        for part in path:
            entry = entry.get(part) if isinstance(entry, dict) else None
        return entry

    return {
        "unknown": "baseline" if variant.unknown is None else variant.unknown.name,
        "variant": variant.label,
        "in_interval": variant.unknown is None or variant.unknown.in_interval,
        "experiment": variant.cfg.name,
        "overrides": json.dumps({k: plain_data(v) for k, v in variant.pairs}),
        "ratio": summary["ratio"],
        "ratio_mle": summary["ratio_mle"],
        "raw_mean_n_per_mm": get(raw, "mean"),
        "raw_sem_n_per_mm": get(raw, "sem"),
        "smoother_mean_n_per_mm": get(smoother, "mean"),
        "smoother_sem_n_per_mm": get(smoother, "sem"),
        "raw_mle_mean_n_per_mm": get(raw, "mle", "mean"),
        "raw_mle_se_n_per_mm": get(raw, "mle", "se_mean"),
        "smoother_mle_mean_n_per_mm": get(smoother, "mle", "mean"),
        "smoother_mle_se_n_per_mm": get(smoother, "mle", "se_mean"),
        "raw_sd_n_per_mm": get(raw, "sd"),
        "smoother_sd_n_per_mm": get(smoother, "sd"),
        "raw_censored_below": get(raw, "censored_below"),
        "smoother_censored_above": get(smoother, "censored_above"),
        "wilcoxon_p": get(summary, "paired", "p_value"),
        "level_n": summary["calibration"]["value"],
        "failed_trials": len(summary["failed_trials"]),
    }


def bootstrap_ratio(
    result: ExperimentResult, resamples: int, seed: int
) -> tuple[float, float] | None:
    """The 95 % percentile interval of the rule's ratio (mean smoother / mean raw) over
    panels resampled from the subjects with replacement (each subject's two thresholds
    kept together); None without both conditions or resamples."""
    if resamples == 0 or not {"raw", "smoother"} <= set(result.thresholds):
        return None
    raw = np.array([r.value for r in result.thresholds["raw"]])
    smoother = np.array([r.value for r in result.thresholds["smoother"]])
    both = np.isfinite(raw) & np.isfinite(smoother)
    raw, smoother = raw[both], smoother[both]
    if raw.size < 2:
        return None
    rng = np.random.default_rng([seed, 23])
    picks = rng.integers(0, raw.size, size=(resamples, raw.size))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = smoother[picks].mean(axis=1) / raw[picks].mean(axis=1)
    ratios = ratios[np.isfinite(ratios)]
    return float(np.percentile(ratios, 2.5)), float(np.percentile(ratios, 97.5))


def prediction_interval(
    study: StudyCfg,
    planned: Sequence[Variant],
    rows: Sequence[dict[str, Any]],
    baseline: ExperimentResult,
) -> dict[str, Any]:
    """``prediction_interval``: the rule's ratio, its swings and their combination
    (see the module docstring)."""
    base = rows[0]["ratio"]
    swings: list[dict[str, Any]] = []
    for unknown in study.unknowns:
        values = [
            r["ratio"]
            for v, r in zip(planned, rows, strict=True)
            if v.unknown is unknown and r["ratio"] is not None
        ]
        if base is None or not values:
            low = high = None
        else:
            low, high = min(values), max(values)
        swings.append(
            {
                "unknown": unknown.name,
                "in_interval": unknown.in_interval,
                "low": low,
                "high": high,
                "variants": {
                    v.label: r["ratio"]
                    for v, r in zip(planned, rows, strict=True)
                    if v.unknown is unknown
                },
                "source": unknown.source,
            }
        )
    sample = bootstrap_ratio(baseline, study.bootstrap, study.seed)
    out: dict[str, Any] = {
        "quantity": "ratio of the mean thresholds, smoother / raw, by the paper's rule",
        "baseline": base,
        "paper": PAPER_RATIO,
        "sampling_95": list(sample) if sample is not None else None,
        "swings": swings,
        "method": (
            "baseline minus and plus the root-sum-square of each unknown's swing below and "
            "above it (one at a time over its plausible range, probes left out), the "
            "panel's bootstrap 95 % interval added in quadrature: a first-order "
            "combination that takes the unknowns as independent and their effects as "
            "additive"
        ),
        "experiment": planned[0].cfg.name,
    }
    counted = [s for s in swings if s["in_interval"] and s["low"] is not None]
    if base is None:
        out.update(low=None, high=None, envelope=None, contains_paper=None)
        return out
    down = [base - s["low"] for s in counted]
    up = [s["high"] - base for s in counted]
    if sample is not None:
        down.append(base - sample[0])
        up.append(sample[1] - base)
    low = base - math.sqrt(sum(max(d, 0.0) ** 2 for d in down))
    high = base + math.sqrt(sum(max(u, 0.0) ** 2 for u in up))
    everything = [base] + [s["low"] for s in counted] + [s["high"] for s in counted]
    out.update(
        low=low,
        high=high,
        envelope=[min(everything), max(everything)],
        contains_paper=bool(low <= PAPER_RATIO <= high),
        assumed={s["unknown"]: list(s["variants"]) for s in counted},
        most_influential=max(counted, key=lambda s: swing_size(s, base))["unknown"]
        if counted
        else None,
    )
    return out


def swing_size(swing: dict[str, Any], base: float | None) -> float:
    """How far an unknown moves the ratio: the span of its variants and the baseline."""
    if swing["low"] is None or base is None:
        return -1.0
    return max(swing["high"], base) - min(swing["low"], base)


def simulated_trials(planned: Sequence[Variant]) -> int:
    """Trials the study simulates: those of each distinct simulation once."""
    distinct = {simulation_key(v.cfg): v.cfg.protocol for v in planned}
    return sum(p.subjects * p.stiffness_count * len(p.conditions) for p in distinct.values())


def paper_spread_variants(rows: Sequence[dict[str, Any]], sem: float = 0.02) -> list[dict]:
    """The variants whose rule thresholds have an s.e.m. at most ``sem`` in both
    conditions (the paper's: 0.008 and 0.010 N/mm), with what else they give."""
    return [
        {
            "unknown": r["unknown"],
            "variant": r["variant"],
            "raw_sem_n_per_mm": r["raw_sem_n_per_mm"],
            "smoother_sem_n_per_mm": r["smoother_sem_n_per_mm"],
            "raw_mean_n_per_mm": r["raw_mean_n_per_mm"],
            "smoother_mean_n_per_mm": r["smoother_mean_n_per_mm"],
            "ratio": r["ratio"],
        }
        for r in rows
        if r["raw_sem_n_per_mm"] is not None
        and r["smoother_sem_n_per_mm"] is not None
        and r["raw_sem_n_per_mm"] <= sem
        and r["smoother_sem_n_per_mm"] <= sem
    ]
