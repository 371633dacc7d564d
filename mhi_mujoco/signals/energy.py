"""The force applied to the hand and the energy the wall gives it.

A wall that generates energy shows in the passivity observer (:func:`wall_energy`;
Hannaford and Ryu, IEEE Trans. Robot. Autom. 18(1), 2002): the work the force the
device applies has done on the hand, in the world frame, over the hand's true motion.

``non_passive``: the wall gave out more energy than sampling explains
(NON_PASSIVE_ENERGY_J): what the passivity bounds of :mod:`mhi_mujoco.analysis.passivity`
are about (``unstable``, the other flag, is :mod:`mhi_mujoco.signals.stability`'s).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.core.pose import rotate_cs

# Net energy a wall may give out before its trial is called non-passive [J]. A passive
# wall's observer stays ≤ 0. Sampling leaves a stable wall a little above that: the
# zero-order hold of a spring K gives out K/2 · ΣΔx² over a contact (Colgate and
# Schenkel, J. Robot. Syst. 14(1), 1997), tens of micro-joules for 1 ms ticks at hand
# speeds (wall_slide's oracle wall: 0.08 mJ at 0.5 N/mm, 0.17 mJ at 4 N/mm). A wall
# that makes the hand bounce gives out millijoules: wall_slide with raw odometry gives
# out 0.2 mJ at 0.5 N/mm, where it buzzes but holds contact, 4 mJ (3 bounces) at
# 1 N/mm and 31 mJ (10) at 4 N/mm. A tap (wall_tap) rings the contact, and with odometry
# in the loop its walls give out 0.4–1.8 mJ at 0.3–1 N/mm, seed to seed: the threshold
# lies inside that spread, so there ``non_passive`` is a coin toss per seed, and its
# share over seeds, or the energy itself, is what to read.
NON_PASSIVE_ENERGY_J = 1e-3


def device_force(force: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """The force the device commands in its own frame, R(−ψ̂)·F, (n, T, 3) [N].

    Args:
      force: rendered force, world frame, (n, T, 3) [N].
      heading_rad: the heading ψ̂ the controller used, (n, T) [rad].
    """
    heading = heading_rad.reshape(-1)
    flat = rotate_cs(force.reshape(-1, 3), np.cos(heading), -np.sin(heading))
    return flat.reshape(force.shape)


def applied_force(command: np.ndarray, heading_rad: np.ndarray) -> np.ndarray:
    """The force the device applies to the hand, world frame, R(ψ)·F_dev, (n, T, 3) [N].

    The device renders its command in the frame it is truly turned to: a heading error
    ψ − ψ̂ turns the rendered force, and while the hand slides that turned force does
    work along the wall.

    Args:
      command: force commanded in the device frame (:func:`device_force`), (n, T, 3) [N].
      heading_rad: the platform's true heading ψ, (n, T) [rad].
    """
    heading = heading_rad.reshape(-1)
    flat = rotate_cs(command.reshape(-1, 3), np.cos(heading), np.sin(heading))
    return flat.reshape(command.shape)


def wall_energy(force: np.ndarray, position: np.ndarray) -> np.ndarray:
    """The passivity observer: energy the wall has given to the hand by each tick, (n, T) [J].

    E(k) = Σ_{j<k} F(j)·(x(j + 1) − x(j)), E(0) = 0 (Hannaford and Ryu, IEEE Trans.
    Robot. Autom. 18(1), 2002). The device holds F(j) over tick j (zero-order hold), so
    the sum is the work of the held force over the motion. A passive wall gives back at
    most what it took: E ≤ 0 up to sampling effects; E > 0 is energy the rendering
    generated.

    The port is the hand's, in the world frame (``summarize`` passes
    :func:`applied_force` and the true end-effector position), not the device's own
    frame: the device rides on the platform, so the work of its commanded force over
    the encoders' reading also holds the work the platform does carrying the arm as it
    follows the hand (on ``wall_slide`` about +23 mJ for every estimator, the oracle's
    wall included, against its 0.08 mJ at the hand).

    Args:
      force: force on the hand, (n, T, 3) [N].
      position: the hand's (end-effector's) position in the same frame, (n, T, 3) [m].
    """
    work = np.einsum("ntj,ntj->nt", force[:, :-1], np.diff(position, axis=1))
    energy = np.zeros((work.shape[0], work.shape[1] + 1))
    np.cumsum(work, axis=1, out=energy[:, 1:])
    return energy


def non_passive(
    wall_energy_max_j: np.ndarray, threshold_j: float = NON_PASSIVE_ENERGY_J
) -> np.ndarray:
    """Whether each trial's wall generated net energy: its observer's maximum above
    ``threshold_j`` (see NON_PASSIVE_ENERGY_J), (n,) bool.

    Args:
      wall_energy_max_j: max(0, max_k E(k)) of :func:`wall_energy`, (n,) [J].
      threshold_j: the energy a stable wall's sampling may leave [J].
    """
    return np.asarray(wall_energy_max_j) > threshold_j
