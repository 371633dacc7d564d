"""The estimator contract: what an estimator of the platform pose is given and returns.

An estimator sits between the platform's odometry and the impedance controller. The
engine makes one object per group of trials that share an estimator and its parameters,
and calls it every haptic tick over that group's trial axis:

    estimator = cls(context)             # once, before the run
    estimator.reset(inputs)              # at t = 0
    pose = estimator.update(inputs)      # every TH: the estimated platform pose, (n, 3)

``pose`` is (x [m], y [m], yaw [rad]) in the world frame; the engine composes it with the
arm's encoders into x̂E = pose ∘ arm. Shapes use n = trials in the group.

A class may also define:

- ``Params``: a frozen dataclass of its parameters. The scenario's table
  ``[estimator.<name>]`` is validated against it when the scenario is loaded (unknown
  keys and bad values are one-line errors), and :func:`parse_params` builds it from
  ``context.params`` in the constructor.
- ``uses_ground_truth = True``: it is given the simulator's true pose
  (``inputs.true_pose``; None for every other estimator) and is marked as an
  unreachable bound wherever its results appear.

After ``reset`` the estimator may set ``gain_K`` (an (n,) array or a float) to report
the smoother gain it used.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from mhi_mujoco.core.components import params_from_table
from mhi_mujoco.core.errors import EstimatorError

if TYPE_CHECKING:
    from mhi_mujoco.sensing.sensors import SensingCfg
    from mhi_mujoco.sensing.timing import TimingCfg


@dataclasses.dataclass(frozen=True, kw_only=True)
class EstimatorContext:
    """What an estimator knows before the run starts.

    Attributes:
      name: the name the estimator was selected by.
      nsim: trials in the group (n).
      timing: TH, TM and the physics step (shared by every trial of a batch).
      sensing: δH, δM, the heading quantum, noise, the wheel-velocity sensor, the wrap.
      max_speed_m_per_s: VM per trial, (n,) [m/s].
      max_yaw_rate_rad_per_s: the platform's heading rate limit per trial, (n,) [rad/s].
      params: the estimator's own table ``[estimator.<name>]`` as a dict.
      seeds: the trials' seeds, (n,), for estimators that draw random numbers.
      trials: the group's trial indices in the batch, (n,).
    """

    name: str
    nsim: int
    timing: TimingCfg
    sensing: SensingCfg
    max_speed_m_per_s: np.ndarray
    max_yaw_rate_rad_per_s: np.ndarray
    params: Mapping[str, Any]
    seeds: np.ndarray
    trials: np.ndarray


class SensorReading:
    """An extra sensor's reading as an estimator sees it (read-only views).

    Attributes:
      reading: its held value, (n, k).
      new: a sample arrived at this tick, (n,) bool.
    """

    __slots__ = ("new", "reading")

    def __init__(self, reading: np.ndarray, new: np.ndarray):
        self.reading = read_only(reading)
        self.new = read_only(new)

    def __repr__(self) -> str:
        return f"SensorReading(shape={self.reading.shape})"


class EstimatorInput:
    """What an estimator sees at one haptic tick (read-only: arrays are not writeable).

    Attributes:
      odometry: the held, quantized odometry pose x̂M (x, y, yaw), (n, 3) [m, m, rad];
        the heading wrapped to (−π, π] when ``sensing.odometry_yaw_wrap`` is on.
      odometry_new: a new odometry sample arrived at this tick, (n,) bool.
      odometry_time_s: when the pose the held sample reports was true, (n,) [s]
        (delays and dropouts show here).
      command: the platform velocity (vx, vy, yaw rate) the platform controller last
        commanded, world frame, (n, 3) [m/s, m/s, rad/s].
      wheel_velocity: the platform velocity measured by the wheel encoders, held between
        samples, world frame, (n, 3) [m/s, m/s, rad/s].
      wheel_velocity_new: a new wheel-velocity sample arrived at this tick, (n,) bool.
      arm: the quantized end-effector position in the device frame x̂H, (n, 3) [m].
      tracker: the absolute localization sensor's last pose (``[sensing.tracker]``),
        held, (n, 3) [m, m, rad]; the start pose until the first one arrives.
      tracker_new: a tracker measurement arrived at this tick, (n,) bool (never without
        a tracker).
      tracker_time_s: when the held tracker pose was true (its time stamp: it arrives
        a latency later), (n,) [s].
      time_s: the tick's instant [s].
      dt: the haptic period TH [s].
      true_pose: the simulator's true platform pose, (n, 3), only for an estimator
        whose class sets ``uses_ground_truth = True``; None otherwise.
      sensors: the scenario's extra sensors (``[sensors] extra``), by name: each a
        :class:`SensorReading` (``reading`` (n, k), ``new`` (n,) bool); empty without.
    """

    __slots__ = (
        "arm",
        "command",
        "dt",
        "odometry",
        "odometry_new",
        "odometry_time_s",
        "sensors",
        "time_s",
        "tracker",
        "tracker_new",
        "tracker_time_s",
        "true_pose",
        "wheel_velocity",
        "wheel_velocity_new",
    )

    def __init__(
        self,
        *,
        odometry: np.ndarray,
        odometry_new: np.ndarray,
        odometry_time_s: np.ndarray,
        command: np.ndarray,
        wheel_velocity: np.ndarray,
        wheel_velocity_new: np.ndarray,
        arm: np.ndarray,
        time_s: float,
        dt: float,
        true_pose: np.ndarray | None = None,
        tracker: np.ndarray | None = None,
        tracker_new: np.ndarray | None = None,
        tracker_time_s: np.ndarray | None = None,
        sensors: Mapping[str, SensorReading] | None = None,
    ):
        n = len(odometry)
        self.sensors: Mapping[str, SensorReading] = types.MappingProxyType(dict(sensors or {}))
        self.odometry = read_only(odometry)
        self.odometry_new = read_only(odometry_new)
        self.odometry_time_s = read_only(odometry_time_s)
        self.command = read_only(command)
        self.wheel_velocity = read_only(wheel_velocity)
        self.wheel_velocity_new = read_only(wheel_velocity_new)
        self.arm = read_only(arm)
        self.time_s = float(time_s)
        self.dt = float(dt)
        self.true_pose = None if true_pose is None else read_only(true_pose)
        # Without a tracker: the start pose (the odometry's first sample), never new.
        self.tracker = read_only(np.array(odometry, dtype=float) if tracker is None else tracker)
        self.tracker_new = read_only(
            np.zeros(n, dtype=bool) if tracker_new is None else tracker_new
        )
        self.tracker_time_s = read_only(np.zeros(n) if tracker_time_s is None else tracker_time_s)

    def __repr__(self) -> str:
        return f"EstimatorInput(n={len(self.odometry)}, time_s={self.time_s:.4f})"


def read_only(array: np.ndarray) -> np.ndarray:
    """A view of ``array`` that cannot be written through (the array itself still can)."""
    view = np.asarray(array).view()
    view.flags.writeable = False
    return view


@runtime_checkable
class Estimator(Protocol):
    """An estimator of the platform pose over a group of trials (see the module doc).

    Constructed as ``cls(context)`` with an :class:`EstimatorContext`.
    """

    def reset(self, inputs: EstimatorInput) -> None:
        """Start the run: ``inputs`` holds the first odometry sample (the start pose)."""

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        """One haptic tick: return the estimated platform pose, (n, 3) [m, m, rad]."""


class EstimatorBase:
    """Optional base for estimators: the class attributes the engine looks for.

    Attributes:
      Params: the parameters' frozen dataclass, or None when there are none.
      uses_ground_truth: True for a bound that reads the true pose (``oracle``).
      gain_K: the smoother gain used, per trial, once known (None: none applies).
    """

    Params: ClassVar[type | None] = None
    uses_ground_truth: ClassVar[bool] = False
    gain_K: np.ndarray | float | None = None

    def compiled_law(self, inputs: EstimatorInput) -> Any:
        """``update`` as a step law of the compiled tick, or None (the default): the
        Python path.

        A ``kernels.fuse.CompiledLaw`` whose ``law`` is a ``numba.njit`` function of
        ``(tick, time_s, *args)`` that does what ``update(inputs)`` does, in place, and
        whose ``output`` is the (n, 3) array it leaves the pose in; ``args`` are the
        arrays it reads (``inputs``' own, which stay current) and its state. Asked
        once per run, after ``reset``. When every component of a batch offers one, the
        whole tick runs as one compiled call; the traces are the Python path's, bit for
        bit (a plug-in's tests should check that, as the built-ins' do).
        """
        del inputs
        return None


def parse_params(params_type: type, context: EstimatorContext) -> Any:
    """Build an estimator's ``Params`` dataclass from ``context.params``.

    Raises:
      ScenarioError: an unknown key or a bad value, naming ``estimator.<name>.<key>``.
    """
    return validate_params(params_type, context.name, context.params)


def validate_params(params_type: type, name: str, params: Mapping[str, Any]) -> Any:
    """``params`` (the table ``[estimator.<name>]``) as a ``params_type`` instance."""
    return params_from_table(params_type, params, f"estimator.{name}.")


def check_output(name: str, pose: Any, nsim: int, time_s: float) -> np.ndarray:
    """The contract on ``update``'s return value: a finite (n, 3) float array.

    Raises:
      EstimatorError: naming the estimator and what is wrong.
    """
    if not isinstance(pose, np.ndarray):
        raise EstimatorError(
            f"estimator {name!r}: update() returned {type(pose).__name__}, "
            f"expected a numpy array of shape ({nsim}, 3)"
        )
    if pose.shape != (nsim, 3):
        raise EstimatorError(
            f"estimator {name!r}: update() returned shape {pose.shape} at t = {time_s:.4f} s, "
            f"expected ({nsim}, 3) (x, y, yaw per trial)"
        )
    return pose


def non_finite_error(name: str, pose: np.ndarray, time_s: float, trials: np.ndarray) -> str:
    """The message for an estimate holding NaN or Inf."""
    bad = np.flatnonzero(~np.isfinite(pose).all(axis=1))
    return (
        f"estimator {name!r}: update() returned a non-finite pose at t = {time_s:.4f} s "
        f"(trial {int(trials[bad[0]])}: {pose[bad[0]].tolist()})"
    )
