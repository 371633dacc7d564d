"""The recorded trace of a batch: per-trial, per-haptic-tick arrays."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mhi_mujoco.core.errors import ScenarioError

if TYPE_CHECKING:
    from mhi_mujoco.loop.scenario import Scenario
    from mhi_mujoco.physics.failures import Failure
    from mhi_mujoco.rendering.environment import Environment
    from mhi_mujoco.sensing.faults import FaultPlan


# The per-tick series the engine can record, with their shapes after (n, T).
TRACE_FIELDS: dict[str, tuple[int, ...]] = {
    "platform_true": (3,),
    "odometry": (3,),
    "estimate": (3,),
    "arm_measured": (3,),
    "ee_estimate": (3,),
    "ee_true": (3,),
    "force": (3,),
    "reference": (3,),
    "depth_estimate": (),
    "phase": (),
    "odometry_age": (),  # how old the pose the held odometry reports is [s]
    "safety_gain": (),  # the stale-odometry fade of the force, 1 when healthy
    # The proxy renderer's (absent with the wall's law):
    "proxy": (3,),  # the proxy on x̂E
    "contacts": (),  # its active constraints
    "proxy_true": (3,),  # the proxy on the true xE
    "force_true": (3,),  # the force on the true xE: what perfect localization renders
    "depth_true": (),  # the true penetration |proxy_true − xE| (outside: −distance)
}


@dataclasses.dataclass(frozen=True)
class Frames:
    """Body poses at a display rate, for the 3D scene (F = frames, B = bodies).

    Attributes:
      tick: haptic tick of each frame, (F,).
      time_s: instant of each frame, (F,) [s].
      xpos: body positions, (n, F, B, 3) [m].
      xquat: body orientations, MuJoCo's (w, x, y, z), (n, F, B, 4).
      qpos: joint positions, (n, F, nq), to recompute the poses independently.
      mocap_pos: mocap body positions, (n, F, nmocap, 3) [m].
      mocap_quat: mocap body orientations (w, x, y, z), (n, F, nmocap, 4).
    """

    tick: np.ndarray
    time_s: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray


# The default rate of a recording's 3D scene [Hz] (and of its slowest series).
DISPLAY_RATE_HZ = 60.0


def check_display_rate(display_rate_hz: float) -> None:
    """Refuse a display rate outside (0, 10000] Hz.

    Raises:
      ScenarioError: naming the value and the range.
    """
    if not 0 < display_rate_hz <= 1e4:
        raise ScenarioError(f"display rate = {display_rate_hz!r} Hz: must be in (0, 10000]")


def display_ticks(nticks: int, haptic_period_s: float, display_rate_hz: float) -> np.ndarray:
    """Haptic ticks nearest to a regular display clock, without repeats, (F,)."""
    frame_period_ticks = 1.0 / (display_rate_hz * haptic_period_s)
    nframes = int(np.floor((nticks - 1) / frame_period_ticks)) + 1
    return np.unique(np.round(np.arange(nframes) * frame_period_ticks).astype(np.int64))


@dataclasses.dataclass(frozen=True)
class Trace:
    """What the engine recorded, at every haptic tick of every trial.

    Shapes use n = trials and T = haptic ticks. Positions are world-frame [m] unless
    named ``arm_*`` (device frame); poses are (x [m], y [m], yaw [rad]). A series the
    engine was told not to keep is None (``depth_true`` comes with ``ee_true``).

    Attributes:
      scenarios: the trials' scenarios, (n,).
      time_s: tick instants, (T,) [s].
      odometry_update: True at the ticks where a new odometry sample arrived, (T,).
      platform_true: true platform pose, (n, T, 3).
      odometry: held odometry x̂M, (n, T, 3).
      estimate: the estimator's pose fed to the controller (yM for ``smoother``), (n, T, 3).
      arm_measured: encoder reading x̂H in the device frame, (n, T, 3).
      ee_estimate: x̂E, (n, T, 3).
      ee_true: true end-effector position, (n, T, 3).
      depth_estimate: rendered penetration Δ = n·(x̂E − p_wall), (n, T).
      depth_true: true penetration n·(xE − p_wall), (n, T).
      force: rendered force on the end-effector, world frame, (n, T, 3) [N].
      reference: the operator's reference, (n, T, 3).
      phase: index into ``phase_names`` per tick, (n, T).
      odometry_age: how long ago the pose the held odometry reports was true, (n, T) [s].
      safety_gain: the stale-odometry fade applied to the force, 1 when healthy, (n, T).
      proxy: the proxy renderer's proxy on x̂E, (n, T, 3) (None with the wall's law).
      contacts: its active constraints (0–3), (n, T).
      proxy_true: the proxy the true xE would have, (n, T, 3).
      force_true: the force the true xE would be rendered (perfect localization), after
        the same slew limit as ``force``, (n, T, 3) [N].
      environment: the environment the trials touched (None: the flat wall).
      phase_names: the operator's phases, then ``done``.
      wall_point: a point of each trial's wall surface, (n, 3).
      wall_normal: each wall's inward normal, (n, 3).
      gain: the smoother gain K each trial used (NaN where none applies), (n,).
      ground_truth: whether each trial's estimator read the true pose (``oracle``: an
        unreachable bound, not an estimator), (n,) bool.
      wall_time_s: wall-clock time of the simulation loop [s].
      model_path: the MJCF file the batch ran.
      frames: body poses at the display rate, or None when not asked for.
      metrics: the per-trial metrics reduced during the run, or None when not asked for.
      failures: the trials that diverged (``failures.Failure``); their data from the
        failure on is NaN, and their metrics None.
    """

    scenarios: tuple[Scenario, ...]
    time_s: np.ndarray
    odometry_update: np.ndarray
    phase_names: tuple[str, ...]
    wall_point: np.ndarray
    wall_normal: np.ndarray
    gain: np.ndarray
    ground_truth: np.ndarray
    wall_time_s: float
    model_path: Path
    platform_true: np.ndarray | None = None
    odometry: np.ndarray | None = None
    estimate: np.ndarray | None = None
    arm_measured: np.ndarray | None = None
    ee_estimate: np.ndarray | None = None
    ee_true: np.ndarray | None = None
    depth_estimate: np.ndarray | None = None
    depth_true: np.ndarray | None = None
    force: np.ndarray | None = None
    reference: np.ndarray | None = None
    phase: np.ndarray | None = None
    odometry_age: np.ndarray | None = None
    safety_gain: np.ndarray | None = None
    proxy: np.ndarray | None = None
    contacts: np.ndarray | None = None
    proxy_true: np.ndarray | None = None
    force_true: np.ndarray | None = None
    environment: Environment | None = None  # None for the flat wall
    frames: Frames | None = None
    metrics: list[dict[str, float | None]] | None = None  # reduced while running
    failures: tuple[Failure, ...] = ()  # the trials that diverged
    fault_plan: FaultPlan | None = None  # when faults were injected

    @property
    def nsim(self) -> int:
        return len(self.scenarios)

    @property
    def duration_s(self) -> float:
        """Simulated time [s]."""
        return float(self.time_s[-1] + self.scenarios[0].timing.haptic_period_s)

    @property
    def realtime_factor(self) -> float:
        """Simulated time per wall-clock time, for the whole batch."""
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")
