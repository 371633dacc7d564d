"""The estimator bank: every trial's estimator, one object per group of trials.

Trials that select the same estimator with the same parameters form a group and share
one estimator object, vectorised over the group. A group whose trials are consecutive in
the batch sees views of the engine's arrays (no copies per tick); any other group sees
buffers gathered each tick. Built-ins and plug-ins go through exactly this path, and
every output is checked against the contract: shape (n, 3), finite.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from mhi_mujoco.core.errors import EstimatorError, MhiError
from mhi_mujoco.estimators.base import (
    Estimator,
    EstimatorContext,
    EstimatorInput,
    SensorReading,
    check_output,
    non_finite_error,
)
from mhi_mujoco.estimators.registry import get_estimator
from mhi_mujoco.kernels import all_finite, gather_flags_law, gather_law, scatter_law
from mhi_mujoco.kernels.fuse import CompiledLaw

# The engine's arrays an estimator may read, each (nsim, ...) and updated in place.
_FIELDS = (
    "odometry",
    "odometry_new",
    "odometry_time_s",
    "command",
    "wheel_velocity",
    "wheel_velocity_new",
    "arm",
    "tracker",
    "tracker_new",
    "tracker_time_s",
)


@dataclasses.dataclass(frozen=True)
class EstimatorSources:
    """The batch-wide arrays behind every group's :class:`EstimatorInput`."""

    odometry: np.ndarray  # (nsim, 3)
    odometry_new: np.ndarray  # (nsim,) bool
    odometry_time_s: np.ndarray  # (nsim,)
    command: np.ndarray  # (nsim, 3)
    wheel_velocity: np.ndarray  # (nsim, 3)
    wheel_velocity_new: np.ndarray  # (nsim,) bool
    arm: np.ndarray  # (nsim, 3)
    true_pose: np.ndarray  # (nsim, 3)
    # The tracker's arrays; None (no tracker): the start pose, never new.
    tracker: np.ndarray | None = None  # (nsim, 3)
    tracker_new: np.ndarray | None = None  # (nsim,) bool
    tracker_time_s: np.ndarray | None = None  # (nsim,)
    # The extra sensors' arrays, by name: (reading (nsim, k), new (nsim,) bool).
    sensors: Mapping[str, tuple[np.ndarray, np.ndarray]] = dataclasses.field(default_factory=dict)

    def source(self, field: str) -> np.ndarray:
        """The array behind an input field: one of _FIELDS, ``true_pose``, or an extra
        sensor's ``<name>.reading`` / ``<name>.new``."""
        if "." in field:
            name, part = field.split(".")
            return self.sensors[name][0 if part == "reading" else 1]
        return getattr(self, field)

    def sensor_fields(self) -> tuple[str, ...]:
        return tuple(f"{n}.{part}" for n in self.sensors for part in ("reading", "new"))

    def __post_init__(self) -> None:
        n = len(self.odometry)
        defaults = {
            "tracker": np.array(self.odometry, dtype=float),
            "tracker_new": np.zeros(n, dtype=bool),
            "tracker_time_s": np.zeros(n),
        }
        for name, value in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)


@dataclasses.dataclass
class _Group:
    name: str
    trials: np.ndarray  # (n,) batch indices
    index: slice | np.ndarray  # a slice when the trials are consecutive
    estimator: Estimator
    inputs: EstimatorInput
    buffers: dict[str, np.ndarray]  # gathered copies, for a non-consecutive group
    truth: bool


class EstimatorBank:
    """Builds, resets and updates the estimators of a batch.

    Args:
      scenarios: one per trial (they share timing and sensing).
      sources: the engine's arrays the inputs are views of.

    Raises:
      ScenarioError: an unknown estimator or bad parameters.
      EstimatorError: an estimator that does not follow the contract.
    """

    def __init__(self, scenarios: Sequence, sources: EstimatorSources):
        self.nsim = len(scenarios)
        self.sources = sources
        first = scenarios[0]
        keys = [s.estimator.group_key() for s in scenarios]
        self.names = [s.estimator.name for s in scenarios]
        self.gain = np.full(self.nsim, np.nan)
        self.groups: list[_Group] = []
        for key in dict.fromkeys(keys):
            trials = np.array([k for k, other in enumerate(keys) if other == key])
            name = key[0]
            cls = get_estimator(name)
            members = [scenarios[k] for k in trials]
            context = EstimatorContext(
                name=name,
                nsim=len(trials),
                timing=first.timing,
                sensing=first.sensing,
                max_speed_m_per_s=np.array([s.platform.max_speed_m_per_s for s in members]),
                max_yaw_rate_rad_per_s=np.array(
                    [s.platform.max_yaw_rate_rad_per_s for s in members]
                ),
                params=members[0].estimator.params_for(),
                seeds=np.array([s.seed for s in members]),
                trials=trials,
            )
            with _contract(name, "construction"):
                estimator = cls(context)
            consecutive = bool(np.array_equal(trials, np.arange(trials[0], trials[-1] + 1)))
            index = slice(int(trials[0]), int(trials[-1]) + 1) if consecutive else trials
            truth = bool(getattr(cls, "uses_ground_truth", False))
            fields = (*_FIELDS, "true_pose", *sources.sensor_fields())
            buffers = {}
            if not consecutive:
                buffers = {
                    f: np.empty(
                        (len(trials), *sources.source(f).shape[1:]), sources.source(f).dtype
                    )
                    for f in fields
                }
            views = buffers or {f: sources.source(f)[index] for f in fields}
            inputs = EstimatorInput(
                **{f: views[f] for f in _FIELDS},
                time_s=0.0,
                dt=first.timing.haptic_period_s,
                true_pose=views["true_pose"] if truth else None,
                sensors={
                    n: SensorReading(views[f"{n}.reading"], views[f"{n}.new"])
                    for n in sources.sensors
                },
            )
            self.groups.append(_Group(name, trials, index, estimator, inputs, buffers, truth))
        self._out = np.zeros((self.nsim, 3))
        self._whole = len(self.groups) == 1
        # Trials whose estimator broke while running (trial -> cause), until the engine
        # takes them; their group is not called again and hands the odometry on.
        self.failed: dict[int, str] = {}
        self._broken: set[int] = set()  # indices into groups

    @property
    def output(self) -> np.ndarray:
        """The array ``update`` returns, the same object every tick, (nsim, 3)."""
        return self._out

    def reset(self, time_s: float = 0.0) -> None:
        """Start every estimator on the current inputs (the first odometry sample)."""
        for group in self.groups:
            self._gather(group, time_s)
            with _contract(group.name, "reset()"):
                group.estimator.reset(group.inputs)
        self.collect_gains()

    def collect_gains(self) -> np.ndarray:
        """The smoother gain K each trial's estimator reports (``gain_K``), into ``gain``."""
        for group in self.groups:
            gain = getattr(group.estimator, "gain_K", None)
            if gain is not None:
                self.gain[group.trials] = np.broadcast_to(
                    np.asarray(gain, float), len(group.trials)
                )
        return self.gain

    def update(self, time_s: float) -> np.ndarray:
        """Every trial's estimated pose at this tick, (nsim, 3), in ``output``."""
        out = self._out
        for g, group in enumerate(self.groups):
            if self._broken and g in self._broken:
                out[group.index] = self.sources.odometry[group.index]
                continue
            self._gather(group, time_s)
            try:
                pose = group.estimator.update(group.inputs)
                pose = check_output(group.name, pose, len(group.trials), time_s)
            except Exception as error:  # a plug-in's own bug: its trials fail, naming it
                self._break(g, str(_broken(group.name, "update()", error, time_s)))
                continue
            if self._whole:
                out[:] = pose
            else:
                out[group.index] = pose
        if not all_finite(out):  # one sum finds a NaN or Inf anywhere
            self._non_finite(time_s)
        return out

    def compiled_laws(self) -> tuple[list[CompiledLaw] | None, str]:
        """``update`` as step laws of the compiled tick (after ``reset``): per group, the
        gathering of its inputs (a group of trials that are not consecutive), its
        estimator's law (``compiled_law``) and the copy of its pose into ``output``.
        None, with the reason, when an estimator offers no law (or one broke)."""
        laws: list[CompiledLaw] = []
        for group in self.groups:
            offer = getattr(group.estimator, "compiled_law", None)
            law = None if offer is None or self._broken else offer(group.inputs)
            if law is None:
                return None, f"estimator {group.name!r} has no compiled law"
            if law.output is None or np.shape(law.output) != (len(group.trials), 3):
                raise EstimatorError(
                    f"estimator {group.name!r}: compiled_law() must give an output of shape "
                    f"({len(group.trials)}, 3), got {np.shape(law.output)}"
                )
            for field, buffer in group.buffers.items():
                if field != "true_pose" or group.truth:
                    source = self.sources.source(field)
                    gather = gather_law if source.ndim == 2 else gather_flags_law
                    laws.append(CompiledLaw(gather, (source, group.trials, buffer)))
            laws.append(law)
            laws.append(CompiledLaw(scatter_law, (law.output, group.trials, self._out)))
        return laws, ""

    def take_failures(self) -> dict[int, str]:
        """The trials whose estimator broke since the last call, with the cause."""
        failed = dict(self.failed)
        self.failed.clear()
        return failed

    def _break(self, g: int, cause: str) -> None:
        """Group ``g``'s estimator broke: its trials fail with ``cause``; from now on the
        group hands the odometry on (a finite value the engine never uses)."""
        group = self.groups[g]
        self._broken.add(g)
        self.failed.update({int(k): cause for k in group.trials})
        self._out[group.index] = self.sources.odometry[group.index]

    def _gather(self, group: _Group, time_s: float) -> None:
        group.inputs.time_s = time_s
        if group.buffers:
            for field, buffer in group.buffers.items():
                if field != "true_pose" or group.truth:
                    np.take(self.sources.source(field), group.trials, axis=0, out=buffer)

    def check_finite(self, time_s: float) -> None:
        """Break every group whose pose in ``output`` is not finite (what ``update``
        does after its estimators ran; the compiled tick's guard found one)."""
        self._non_finite(time_s)

    def _non_finite(self, time_s: float) -> None:
        for g, group in enumerate(self.groups):
            pose = self._out[group.index]
            if not np.isfinite(pose).all():
                self._break(g, non_finite_error(group.name, pose, time_s, group.trials))

    def uses_ground_truth(self, trial: int) -> bool:
        """Whether trial ``trial``'s estimator reads the true pose (a bound)."""
        return any(g.truth and trial in g.trials for g in self.groups)


@contextlib.contextmanager
def _contract(name: str, what: str):
    """Turn an exception an estimator raises into a one-line EstimatorError naming it
    (the project's own errors, such as a bad parameter's, pass as they are)."""
    try:
        yield
    except MhiError:
        raise
    except Exception as error:
        raise _broken(name, what, error) from None


def _broken(name: str, what: str, error: Exception, time_s: float | None = None) -> MhiError:
    if isinstance(error, MhiError):
        return error
    when = "" if time_s is None else f" at t = {time_s:.4f} s"
    message = " ".join(str(error).split())[:300]
    return EstimatorError(
        f"estimator {name!r}: {what} raised {type(error).__name__}{when}: {message}"
    )


def check_estimators(scenarios: Sequence) -> np.ndarray:
    """Build the estimators of a batch without running it: an unknown name, bad
    parameters or an impossible gain fail here, before anything is written.

    Returns:
      The smoother gain K per trial, (nsim,) (NaN where none applies).
    """
    n = len(scenarios)
    zeros3, flags, zeros = np.zeros((n, 3)), np.zeros(n, dtype=bool), np.zeros(n)
    sources = EstimatorSources(
        zeros3, flags, zeros, zeros3, zeros3, flags, zeros3, zeros3, zeros3, flags, zeros
    )
    return EstimatorBank(scenarios, sources).collect_gains()
