"""Typed results: a trial's metrics (:class:`TrialMetrics`) and a run's summary
(:class:`RunSummary`, what ``summary.json`` holds).

:func:`mhi_mujoco.trial_metrics` gives a trace's trials as :class:`TrialMetrics`;
:func:`mhi_mujoco.summarize` is their ``to_dict()``, and ``mhi-mujoco run`` writes a
:class:`RunSummary`'s ``to_dict()`` as ``summary.json``. Every ``from_dict`` is the
inverse of its ``to_dict`` and refuses, in one line naming it, a key it does not know or
one it misses; :meth:`RunSummary.load` reads a ``summary.json`` back::

    summary = RunSummary.load("out/wall_slide/summary.json")
    for trial in summary.trials:
        print(trial.estimator, trial.metrics.vibration_rms_n, trial.metrics.lag_s)

A :class:`TrialMetrics` is also a read-only mapping of its ``to_dict()``
(``m["vibration_rms_n"]``, ``dict(m)``, ``{**m}``, equal to a dict of the same items), so
that code written against the dicts of :func:`mhi_mujoco.summarize` reads it unchanged.

This module imports nothing heavy: reading a summary back needs no simulation.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import json
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mhi_mujoco.core.errors import MhiError

if TYPE_CHECKING:  # imported where a summary is read: it pulls in the physics
    from mhi_mujoco.physics.failures import Failure

# A metric's value: a number, a flag or a text, None where undefined (a failed trial).
Value = float | bool | str | None
# A leaderboard row (``leaderboard.json``, ``leaderboard.csv``): a trial's names and metrics.
Row = dict[str, Value]

# The leaderboard's headline numbers, after the metrics in every summary.
HEADLINE_KEYS = ("felt_vibration_n", "lag_s")


class ResultsError(MhiError):
    """A result that cannot be read: an unknown or a missing key, a value of the wrong
    kind, or a file that is not a ``summary.json``."""


def _number() -> Any:
    return dataclasses.field(default=None, metadata={"kind": "number"})


def _flag() -> Any:
    return dataclasses.field(default=None, metadata={"kind": "flag"})


def _text() -> Any:
    return dataclasses.field(default=None, metadata={"kind": "text"})


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class TrialMetrics(Mapping[str, Value]):
    """One trial's metrics, as :func:`mhi_mujoco.summarize` gives them and ``summary.json``
    holds them (``docs/reference/outputs.md`` defines each).

    The fields are the metrics of :data:`mhi_mujoco.loop.metrics.METRIC_NAMES`, in that
    order, then the leaderboard's headline numbers (:data:`HEADLINE_KEYS`), then
    ``measures``. Every value is None where it is undefined (vibration without contact, a
    failed trial's every metric): ``TrialMetrics()`` is a trial with no value at all.

    It is a read-only mapping of :meth:`to_dict` too (its keys in that order, equal to a
    dict of the same items): the typed fields for new code, the keys for code written
    against the dicts.

    Attributes:
      estimate_error_max_m: largest |x̂E − xE| against the true end-effector [m].
      estimate_error_rms_m: its RMS over the trial [m].
      estimate_error_bound_m: the paper's bound VM·TM [m].
      estimate_error_quantization_m: what rounding adds to that bound [m].
      penetration_max_m: largest true penetration [m].
      rendered_penetration_max_m: largest rendered (estimated) penetration [m].
      force_max_n: largest rendered force [N].
      force_jump_max_n: largest change of the force between two haptic ticks [N].
      vibration_rms_n: RMS of the force ripple in 20–500 Hz during steady contact [N].
      vibration_above_100hz_rms_n: the same in 100–500 Hz [N].
      contact_time_s: time with a force rendered [s].
      contact_breaks: makes followed by breaks of contact (a whole number).
      contact_breaks_per_s: the same per second of the trial [1/s].
      vibration_contact_rms_n: the 20–500 Hz ripple over whole contact episodes [N].
      wall_energy_max_j: the passivity observer's largest value [J].
      non_passive: the wall gave out more than it took (past its threshold).
      growth_rate_per_s: growth rate of the penetration's oscillation envelope [1/s].
      cycle_amplitude_n: the oscillation's amplitude at the end of the hold [N].
      cycle_amplitude_m: the same in penetration [m].
      cycle_frequency_hz: the oscillation's frequency [Hz].
      airtime_share: share of the settled hold with the hand off the wall.
      growth_rate_low_per_s: the growth rate's confidence interval, low end [1/s].
      growth_rate_high_per_s: its high end [1/s].
      cycle_rms_n: RMS of the force's oscillation over the settled hold [N].
      cycle_rms_share: that over the mean force.
      cycle_rms_over_jnd: that over the force JND.
      envelope_regularity: 1 a constant envelope (a cycle), 0 the envelope of noise.
      verdict: ``stable``, ``limit_cycle``, ``unstable``, ``forced`` or ``undecided``.
      verdict_reason: why, in words.
      unstable: derived from the verdict (None where undecided).
      felt_vibration_n: the ripple as the Table-2 experiment's detector feels it [N].
      lag_s: delay of the estimated platform position behind the true one [s].
      measures: registered measures asked for (``--measure``), by name, in the order
        asked: their keys follow the others in :meth:`to_dict` (a copy is kept).
    """

    estimate_error_max_m: float | None = _number()
    estimate_error_rms_m: float | None = _number()
    estimate_error_bound_m: float | None = _number()
    estimate_error_quantization_m: float | None = _number()
    penetration_max_m: float | None = _number()
    rendered_penetration_max_m: float | None = _number()
    force_max_n: float | None = _number()
    force_jump_max_n: float | None = _number()
    vibration_rms_n: float | None = _number()
    vibration_above_100hz_rms_n: float | None = _number()
    contact_time_s: float | None = _number()
    contact_breaks: float | None = _number()
    contact_breaks_per_s: float | None = _number()
    vibration_contact_rms_n: float | None = _number()
    wall_energy_max_j: float | None = _number()
    non_passive: bool | None = _flag()
    growth_rate_per_s: float | None = _number()
    cycle_amplitude_n: float | None = _number()
    cycle_amplitude_m: float | None = _number()
    cycle_frequency_hz: float | None = _number()
    airtime_share: float | None = _number()
    growth_rate_low_per_s: float | None = _number()
    growth_rate_high_per_s: float | None = _number()
    cycle_rms_n: float | None = _number()
    cycle_rms_share: float | None = _number()
    cycle_rms_over_jnd: float | None = _number()
    envelope_regularity: float | None = _number()
    verdict: str | None = _text()
    verdict_reason: str | None = _text()
    unstable: bool | None = _flag()
    felt_vibration_n: float | None = _number()
    lag_s: float | None = _number()
    measures: Mapping[str, float | None] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "measures", dict(self.measures))
        for name, kind in _KINDS.items():
            _check_value(name, getattr(self, name), kind)
        for name, value in self.measures.items():
            if name in _KINDS:
                raise ResultsError(
                    f"TrialMetrics: measure {name!r} is named as a metric; name another"
                )
            _check_value(name, value, "number")

    def to_dict(self) -> dict[str, Value]:
        """The metrics by name, as :func:`mhi_mujoco.summarize` gives them: every field
        but ``measures`` in order, then each measure under its own name."""
        out: dict[str, Value] = {name: getattr(self, name) for name in _KINDS}
        out.update(self.measures)
        return out

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], measures: Iterable[str] | None = None
    ) -> TrialMetrics:
        """The metrics of a :meth:`to_dict` (a row of :func:`mhi_mujoco.summarize`, a
        trial's ``metrics`` in ``summary.json``).

        Args:
          data: every metric and headline number by name, and the measures.
          measures: the keys to read as measures, each of which ``data`` must have; None:
            every key that is a registered measure (``mhi-mujoco list``).

        Raises:
          ResultsError: a key that is neither a metric nor one of the measures, a metric
            missing, or a value of the wrong kind (a number, a flag, a text or None).
        """
        named = None if measures is None else tuple(measures)
        values: dict[str, Any] = {}
        extra: dict[str, float | None] = {}
        for key, value in data.items():
            if key in _KINDS:
                values[key] = value
            elif _is_measure(key, named):
                extra[key] = value
            else:
                raise ResultsError(_unknown_key(key, named))
        missing = [k for k in (*_KINDS, *(named or ())) if k not in values and k not in extra]
        if missing:
            raise ResultsError(f"TrialMetrics: missing {', '.join(missing)}")
        return cls(**values, measures=extra)

    # --- the read-only mapping of to_dict() ---

    def __getitem__(self, key: str) -> Value:
        if key in _KINDS:
            return getattr(self, key)
        return self.measures[key]

    def __iter__(self) -> Iterator[str]:
        yield from _KINDS
        yield from self.measures

    def __len__(self) -> int:
        return len(_KINDS) + len(self.measures)


# Every field of TrialMetrics but ``measures``, in order, and its kind.
_KINDS: dict[str, str] = {
    f.name: f.metadata["kind"] for f in dataclasses.fields(TrialMetrics) if f.name != "measures"
}
_TYPES = {"number": (int, float), "flag": (bool,), "text": (str,)}


def _check_value(key: str, value: Any, kind: str) -> None:
    """Refuse a ``value`` neither of ``kind`` (a bool is no number) nor None."""
    if value is None or (
        isinstance(value, _TYPES[kind]) and (kind == "flag" or not isinstance(value, bool))
    ):
        return
    raise ResultsError(f"TrialMetrics: {key} = {value!r}: not a {kind} nor null")


def _is_measure(key: str, named: tuple[str, ...] | None) -> bool:
    if named is not None:
        return key in named
    from mhi_mujoco.perception.base import MEASURES

    return key in MEASURES


def _unknown_key(key: str, named: tuple[str, ...] | None) -> str:
    if named is None:
        what = "a registered measure"
    else:
        what = f"one of the measures {named}" if named else "a measure (none was asked for)"
    close = difflib.get_close_matches(key, [*_KINDS, *(named or ())], n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"TrialMetrics: unknown key {key!r}: neither a metric nor {what}{hint}"


def leaderboard_row(
    estimator: str, renderer: str, oracle: bool, gain_k: float | None, metrics: Mapping[str, Value]
) -> Row:
    """A leaderboard row: the trial's names, then every key of its ``metrics`` (those of
    :meth:`TrialMetrics.to_dict`, or a subset of them)."""
    return {
        "estimator": estimator,
        "renderer": renderer,
        "oracle": oracle,
        "gain_K": gain_k,
        **metrics,
    }


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrialSummary:
    """One trial of a run, as ``summary.json``'s ``trials`` lists it.

    Attributes:
      estimator: its estimator's name.
      renderer: its renderer's name.
      gain_K: the smoother gain K its estimator used (None for one without, e.g. raw).
      oracle: its estimator read the true pose (a bound, not an estimator).
      metrics: its metrics.
      tour: its ``tour`` block (:func:`mhi_mujoco.tour_metrics`), None where the trial
        failed or the run had no environment.
      toured: the run had an environment, so that the trial's dict has ``tour`` (None
        for a failed trial); set by itself where ``tour`` is given.
    """

    estimator: str
    renderer: str
    gain_K: float | None
    oracle: bool
    metrics: TrialMetrics
    tour: Mapping[str, Any] | None = None
    toured: bool = False

    def __post_init__(self) -> None:
        if self.tour is not None:
            object.__setattr__(self, "toured", True)

    def to_dict(self) -> dict[str, Any]:
        """The trial's entry of ``summary.json``."""
        out: dict[str, Any] = {
            "estimator": self.estimator,
            "renderer": self.renderer,
            "gain_K": self.gain_K,
            "oracle": self.oracle,
            "metrics": self.metrics.to_dict(),
        }
        if self.toured:
            out["tour"] = copy.deepcopy(self.tour)
        return out

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], measures: Iterable[str] | None = None
    ) -> TrialSummary:
        """The trial of a :meth:`to_dict` (``measures``: as :meth:`TrialMetrics.from_dict`).

        Raises:
          ResultsError: an unknown or a missing key, or a value of the wrong kind.
        """
        _check_keys("trial", data, _TRIAL_KEYS, optional=("tour",))
        try:
            metrics = TrialMetrics.from_dict(data["metrics"], measures)
        except ResultsError as error:
            raise ResultsError(f"metrics: {error}") from None
        return cls(
            estimator=_typed("estimator", data["estimator"], str),
            renderer=_typed("renderer", data["renderer"], str),
            gain_K=_typed("gain_K", data["gain_K"], (int, float), none=True),
            oracle=_typed("oracle", data["oracle"], bool),
            metrics=metrics,
            tour=_typed("tour", data.get("tour"), Mapping, none=True),
            toured="tour" in data,
        )

    def leaderboard_row(self) -> Row:
        """The trial's leaderboard row (:func:`leaderboard_row`)."""
        return leaderboard_row(
            self.estimator, self.renderer, self.oracle, self.gain_K, self.metrics.to_dict()
        )


_TRIAL_KEYS = ("estimator", "renderer", "gain_K", "oracle", "metrics", "tour")
_RUN_KEYS = (
    "scenario",
    *_TRIAL_KEYS,
    "seed",
    "duration_s",
    "wall_time_s",
    "realtime_factor",
    "trials",
    "failed_trials",
    "versions",
    "resolved_scenario",
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RunSummary:
    """What ``mhi-mujoco run`` writes as ``summary.json`` (``docs/reference/outputs.md``).

    :meth:`to_dict` is the file's JSON object: ``scenario``, then the first trial's
    ``estimator``, ``renderer``, ``gain_K``, ``oracle`` and ``metrics`` (and ``tour``),
    ``seed``, ``duration_s``, ``wall_time_s``, ``realtime_factor``, ``trials``,
    ``failed_trials`` (each failure with its trial's estimator), ``versions`` and
    ``resolved_scenario``.

    Attributes:
      scenario: the scenario's name.
      seed: its seed.
      duration_s: simulated time [s].
      wall_time_s: wall-clock time of the simulation [s].
      realtime_factor: simulated seconds per wall-clock second.
      trials: every trial, in batch order (at least one).
      failures: the trials the physics (or their estimator) lost.
      versions: the versions that wrote it (mhi-mujoco, MuJoCo, NumPy, Python).
      resolved_scenario: the first trial's scenario with every default filled in, as
        :meth:`mhi_mujoco.Scenario.to_dict` gives it.
    """

    scenario: str
    seed: int
    duration_s: float
    wall_time_s: float
    realtime_factor: float
    trials: tuple[TrialSummary, ...]
    failures: tuple[Failure, ...] = ()
    versions: Mapping[str, str] = dataclasses.field(default_factory=dict)
    resolved_scenario: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "trials", tuple(self.trials))
        object.__setattr__(self, "failures", tuple(self.failures))
        if not self.trials:
            raise ResultsError("RunSummary: no trials; a run has at least one")
        for failure in self.failures:
            if not 0 <= failure.trial < len(self.trials):
                raise ResultsError(
                    f"RunSummary: failed trial {failure.trial} of {len(self.trials)} trials"
                )

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``summary.json``."""
        return {
            "scenario": self.scenario,
            **self.trials[0].to_dict(),
            "seed": self.seed,
            "duration_s": self.duration_s,
            "wall_time_s": self.wall_time_s,
            "realtime_factor": self.realtime_factor,
            "trials": [trial.to_dict() for trial in self.trials],
            "failed_trials": [
                {**f.to_dict(), "estimator": self.trials[f.trial].estimator} for f in self.failures
            ],
            "versions": dict(self.versions),
            "resolved_scenario": copy.deepcopy(dict(self.resolved_scenario)),
        }

    def leaderboard_rows(self) -> list[Row]:
        """One leaderboard row per trial, in trial order (``leaderboard.json``'s
        ``estimators``, the lines of ``leaderboard.csv``)."""
        return [trial.leaderboard_row() for trial in self.trials]

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], measures: Iterable[str] | None = None
    ) -> RunSummary:
        """The summary of a :meth:`to_dict` (``summary.json``'s object).

        Args:
          data: the JSON object.
          measures: the keys of the trials' metrics to read as measures; None: every
            key that is a registered measure (:meth:`TrialMetrics.from_dict`).

        Raises:
          ResultsError: an unknown or a missing key (named with where it is), a value of
            the wrong kind, or a top-level trial that is not the first of ``trials``.
        """
        named = None if measures is None else tuple(measures)
        _check_keys("summary", data, _RUN_KEYS, optional=("tour",))
        trials = []
        for i, entry in enumerate(_typed("trials", data["trials"], list)):
            try:
                trials.append(TrialSummary.from_dict(_typed("trial", entry, Mapping), named))
            except ResultsError as error:
                raise ResultsError(f"trials[{i}]: {error}") from None
        if not trials:
            raise ResultsError("summary: trials is empty; a run has at least one")
        first = {k: data[k] for k in _TRIAL_KEYS if k in data}
        if first != trials[0].to_dict():
            raise ResultsError(
                "summary: its top-level estimator, renderer, gain_K, oracle, metrics and "
                "tour are not those of trials[0]"
            )
        failures = tuple(
            _failure(i, entry, trials)
            for i, entry in enumerate(_typed("failed_trials", data["failed_trials"], list))
        )
        return cls(
            scenario=_typed("scenario", data["scenario"], str),
            seed=_typed("seed", data["seed"], int),
            duration_s=_typed("duration_s", data["duration_s"], (int, float)),
            wall_time_s=_typed("wall_time_s", data["wall_time_s"], (int, float)),
            realtime_factor=_typed("realtime_factor", data["realtime_factor"], (int, float)),
            trials=tuple(trials),
            failures=failures,
            versions=dict(_typed("versions", data["versions"], Mapping)),
            resolved_scenario=copy.deepcopy(
                dict(_typed("resolved_scenario", data["resolved_scenario"], Mapping))
            ),
        )

    @classmethod
    def load(cls, path: str | Path, measures: Iterable[str] | None = None) -> RunSummary:
        """A ``summary.json`` read back (``measures``: as :meth:`from_dict`).

        Raises:
          ResultsError: a file that is missing, not JSON, or not a summary (the message
            names the file and the key).
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ResultsError(f"{path}: no such file") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ResultsError(f"{path}: not readable as JSON ({error})") from None
        if not isinstance(data, dict):
            raise ResultsError(f"{path}: not a summary (its JSON is not an object)")
        try:
            return cls.from_dict(data, measures)
        except ResultsError as error:
            raise ResultsError(f"{path}: {error}") from None


def _failure(index: int, entry: Any, trials: list[TrialSummary]) -> Failure:
    """A ``failed_trials`` entry as the :class:`Failure` it was written from."""
    from mhi_mujoco.physics.failures import Failure

    where = f"failed_trials[{index}]"
    fields = tuple(f.name for f in dataclasses.fields(Failure))
    required = tuple(
        f.name for f in dataclasses.fields(Failure) if f.default is dataclasses.MISSING
    )
    entry = _typed(where, entry, Mapping)
    _check_keys(where, entry, (*fields, "estimator"), optional=tuple(set(fields) - set(required)))
    _typed(f"{where}.trial", entry["trial"], int)
    failure = Failure(**{k: v for k, v in entry.items() if k != "estimator"})
    if (
        not 0 <= failure.trial < len(trials)
        or entry["estimator"] != trials[failure.trial].estimator
    ):
        raise ResultsError(
            f"{where}: trial {failure.trial} ({entry['estimator']!r}) is not one of the trials"
        )
    return failure


def _check_keys(
    where: str, data: Mapping[str, Any], keys: tuple[str, ...], optional: tuple[str, ...] = ()
) -> None:
    """Refuse a key of ``data`` not among ``keys``, or one of ``keys`` missing (but the
    ``optional`` ones)."""
    for key in data:
        if key not in keys:
            close = difflib.get_close_matches(str(key), keys, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ResultsError(f"{where}: unknown key {key!r}{hint}")
    missing = [k for k in keys if k not in data and k not in optional]
    if missing:
        raise ResultsError(f"{where}: missing {', '.join(missing)}")


# What each type a summary's value may have is called in an error.
_TYPE_NAMES = {str: "a text", int: "an integer", float: "a number", bool: "a flag", list: "a list"}


def _typed(key: str, value: Any, types: Any, none: bool = False) -> Any:
    """``value`` if it is of ``types`` (a bool is no number), or None where allowed."""
    if value is None and none:
        return value
    number = types in (int, (int, float))
    if isinstance(value, types) and not (number and isinstance(value, bool)):
        return value
    first = types[-1] if isinstance(types, tuple) else types
    what = _TYPE_NAMES.get(first, "an object")
    raise ResultsError(f"{key} = {value!r}: not {what}" + (" nor null" if none else ""))
