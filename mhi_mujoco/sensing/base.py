"""The sensor contract: what the loop reads every haptic tick.

Every sensor of the loop (the encoders, the odometry, the wheel velocity, the tracker,
and the faults wrapped around them) is called the same way, once a tick and in that
order, with the simulator's true platform pose; a sensor slower than the haptic loop
samples on its own ticks, holds its value in between, and clears its own ``new`` flag.

Sensors are a component kind, declared in :data:`SENSOR` (its registry :data:`SENSORS`,
entry-point group ``mhi_mujoco.sensors``, its table :class:`SensorsCfg`): the loop's own
are made through it as a plug-in's is, and a scenario's ``[sensors] extra`` adds
registered sensors whose readings every estimator sees (``inputs.sensors``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from mhi_mujoco.core.components import ComponentKind, ComponentTable, TrialColumns
from mhi_mujoco.core.errors import MhiError


class Sensor(Protocol):
    """One sensor of the loop."""

    def sense(self, tick: int, time_s: float, pose: np.ndarray) -> bool:
        """Take this tick's sample, if it is due, from the true platform pose (n, 3) now
        (and the simulator's own views); return whether a new sample came."""
        ...


def sample_due(tick: int, every: int, new: np.ndarray) -> bool:
    """Whether a sensor sampling every ``every`` ticks samples at ``tick``; on the tick
    after a sample, its ``new`` flags (n,) are cleared (the held value is no longer new).

    Plain Python, not ``kernels.due`` (the same rule, for the compiled tick's sensors):
    this module is read by the commands that start without numba (``list``, ``--help``).
    """
    if tick % every == 0:
        return True
    if (tick - 1) % every == 0:
        new[:] = False
    return False


# --- the sensor kind: a registry, a context, a configuration table ---------------------


class SensorError(MhiError):
    """A sensor is unknown, badly configured, or broke its contract."""


@dataclasses.dataclass(frozen=True)
class SensorContext(TrialColumns):
    """What a sensor is made from, for the trials of one batch.

    Attributes:
      name: the sensor's registered name.
      scenarios: the trials' scenarios (their ``timing``, ``sensing`` and ``faults``).
      seeds: each trial's seed, (n,): a sensor's noise is drawn per trial, so that it
        does not depend on the batch's other trials.
      start_pose: the platform's start pose, (n, 3) [m, m, rad].
      nticks: the run's haptic ticks.
      arm_position: the simulator's true end-effector in the device frame, (n, 3) [m],
        a view that stays current (what the encoders read).
      params: per trial, the sensor's ``Params`` (None for a sensor without).
    """

    name: str
    scenarios: Sequence[Any]
    seeds: np.ndarray
    start_pose: np.ndarray
    nticks: int
    arm_position: np.ndarray
    params: tuple[Any, ...] = ()


class SensorBase:
    """What an extra sensor (``[sensors] extra``) shows an estimator: ``reading`` (n, k)
    and ``new`` (n,) bool, the same arrays always, updated in place by ``sense``; and
    ``reset(start_pose)`` before a run (a default that does nothing)."""

    reading: np.ndarray
    new: np.ndarray

    def reset(self, start_pose: np.ndarray) -> None:
        del start_pose

    def compiled_law(self, pose: np.ndarray) -> Any:
        """``sense`` as a step law of the compiled tick, or None (the default): the
        Python path. A ``kernels.fuse.CompiledLaw`` of a ``numba.njit`` function of
        ``(tick, time_s, *args)`` that updates ``reading`` and ``new`` as ``sense(tick,
        time_s, pose)`` would; ``pose`` (n, 3) is the true platform pose, current at
        each call. Asked once per run, after ``reset``."""
        del pose
        return None


SENSOR: ComponentKind[Callable[[SensorContext], Sensor]] = ComponentKind(
    name="sensor",
    group="mhi_mujoco.sensors",
    builtins={
        "encoders": "mhi_mujoco.sensing.sensors:Encoders.from_context",
        "odometry": "mhi_mujoco.sensing.sensors:Odometry.from_context",
        "wheel_velocity": "mhi_mujoco.sensing.sensors:WheelVelocity.from_context",
        "tracker": "mhi_mujoco.sensing.tracker:Tracker.from_context",
    },
    prefix="sensors.",
    context=SensorContext,
    error=SensorError,
    selector="extra",
    # What an extra sensor shows the estimators; the loop's own are read by their class.
    members=("sense", "reset", "reading", "new"),
    base="sensing.base.SensorBase",
    reserved=("extra",),
)
SENSORS = SENSOR.registry
# The loop's own sensors, always there; ``[sensors] extra`` adds others.
BUILTIN_SENSORS = ("encoders", "odometry", "wheel_velocity", "tracker")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SensorsCfg(ComponentTable, kind=SENSOR):
    """The ``[sensors]`` table: the extra sensors every trial carries, beside the loop's
    own (encoders, odometry, wheel velocity, tracker: ``[sensing]``), and each one's
    parameters (``[sensors.<name>]``). Their readings reach every estimator as
    ``inputs.sensors[name]`` (``.reading``, ``.new``).

    Attributes:
      extra: registered sensors (built-in or plug-in), by name, in the order they sense.
      params: each sensor's own table, by name.
    """

    extra: tuple[str, ...] = ()
    params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        for i, name in enumerate(self.extra):
            if name in BUILTIN_SENSORS:
                raise SensorError(
                    f"sensors.extra[{i}] = {name!r}: the loop has it already ([sensing]); "
                    "extra names other sensors"
                )
        if len(set(self.extra)) != len(self.extra):
            raise SensorError(f"sensors.extra = {list(self.extra)!r}: each sensor once")
        super().__post_init__()  # each extra sensor registered, each one's table
