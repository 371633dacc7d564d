"""Physics faults: which trials of a batch diverged, when, and why.

A trial fails when its state is no longer finite, when its speeds blow up, when MuJoCo
warns about it (bad qacc, qpos or qvel: MuJoCo then resets that simulation by itself,
which would silently continue from a wrong state), or when MuJoCo raises an error for
it. The engine marks such a trial failed at that instant, stops stepping it, does not use
its later data, and lets the other trials of the batch finish.
"""

from __future__ import annotations

import contextlib
import dataclasses

import mujoco
import numpy as np

from mhi_mujoco.kernels import healthy

# batch.warning is (nsim, mjNWARNING, 2): MjWarningStat's (lastinfo, number).
WARNING_COUNT = 1
WARNING_NAMES = tuple(
    name.removeprefix("mjWARN_")
    for name, value in sorted(mujoco.mjtWarning.__members__.items(), key=lambda kv: int(kv[1]))
    if name != "mjNWARNING"
)
# A generalized speed above this [m/s or rad/s] is a blow-up, not a motion of this robot.
MAX_SPEED = 100.0


@dataclasses.dataclass(frozen=True)
class Failure:
    """A trial that stopped: its index, the tick and instant [s], the cause, and what
    failed (``physics``: the state diverged; ``estimator``: its estimator broke)."""

    trial: int
    tick: int
    time_s: float
    cause: str
    source: str = "physics"

    def message(self, name: str) -> str:
        if self.source != "physics":
            return f"trial {self.trial} ({name}) failed at t = {self.time_s:.3f} s: {self.cause}"
        return (
            f"trial {self.trial} ({name}) diverged by t = {self.time_s:.3f} s: "
            f"{self.cause}; try a smaller timing.physics_timestep_s or a softer wall"
        )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def warned(warning: np.ndarray) -> np.ndarray:
    """Trials with any MuJoCo warning counted, (nsim,) bool."""
    return np.any(warning[:, :, WARNING_COUNT], axis=1)


def divergence_causes(qpos: np.ndarray, qvel: np.ndarray, warning: np.ndarray) -> dict[int, str]:
    """Trials that diverged, with the reason, from the batch's state and warning counters."""
    causes: dict[int, str] = {}
    if healthy(qpos, qvel, warning[:, :, WARNING_COUNT], MAX_SPEED):  # the usual case, fast
        return causes
    finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
    for trial in np.flatnonzero(~finite):
        causes[int(trial)] = "NaN or Inf in the state"
    for trial in np.flatnonzero(warned(warning)):
        names = ", ".join(
            WARNING_NAMES[k] for k in np.flatnonzero(warning[trial, :, WARNING_COUNT])
        )
        causes.setdefault(int(trial), f"MuJoCo warning {names}")
    speed = np.abs(np.where(np.isfinite(qvel), qvel, 0.0)).max(axis=1)
    for trial in np.flatnonzero(finite & (speed > MAX_SPEED)):
        causes.setdefault(
            int(trial), f"speed blow-up (|qvel| = {speed[trial]:.3g} > {MAX_SPEED:g})"
        )
    return causes


@contextlib.contextmanager
def mujoco_warnings_captured():
    """Keep MuJoCo's warnings off stderr: the warning counters report them instead."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: None)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)
