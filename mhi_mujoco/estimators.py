"""Estimators of the platform pose between the odometry and the impedance controller.

Every estimator takes the zero-order-held odometry pose (x, y, yaw) once per haptic
tick and returns the pose the controller uses. Selectable per scenario and per trial:

- ``raw``: the held odometry itself, the paper's baseline (steps of δM every TM).
- ``smoother``: the paper's equation 2 with K from equation 3 (or given).
"""

from __future__ import annotations

import dataclasses
from typing import Literal, Protocol

import numpy as np

from mhi_mujoco.smoother import Smoother, validate_gain
from mhi_mujoco.validation import require_choice

EstimatorName = Literal["raw", "smoother"]
ESTIMATORS: tuple[str, ...] = ("raw", "smoother")


@dataclasses.dataclass(frozen=True, kw_only=True)
class EstimatorCfg:
    """Which estimator feeds the impedance controller.

    Attributes:
      name: ``raw`` or ``smoother``.
      gain: the smoother's K in (0, 1]; 0 (the default) means "from equation 3".
    """

    name: EstimatorName = "smoother"
    gain: float = 0.0

    def __post_init__(self) -> None:
        require_choice("estimator.name", self.name, ESTIMATORS)
        if self.gain != 0.0:
            validate_gain(self.gain, "estimator.gain")


class Estimator(Protocol):
    """One estimator over a group of trials."""

    def reset(self, pose: np.ndarray) -> None:
        """Start from the initial pose, (n, 3)."""

    def update(self, odometry: np.ndarray) -> np.ndarray:
        """Take the held odometry, (n, 3); return the estimated pose, (n, 3)."""


class RawOdometry:
    """The baseline: the controller sees the held odometry as it is."""

    def reset(self, pose: np.ndarray) -> None:
        del pose

    def update(self, odometry: np.ndarray) -> np.ndarray:
        return odometry


class EstimatorBank:
    """Runs each trial's estimator on its own group of trials, vectorised per group.

    Args:
      names: estimator name per trial, (nsim,).
      gains: smoother gain K per trial, (nsim,); ignored for ``raw`` trials.
    """

    def __init__(self, names: list[str], gains: np.ndarray):
        for name in names:
            require_choice("estimator.name", name, ESTIMATORS)
        self.nsim = len(names)
        self._groups: list[tuple[slice | np.ndarray, Estimator]] = []
        for kind in ESTIMATORS:
            ids = np.flatnonzero(np.asarray(names) == kind)
            if ids.size == 0:
                continue
            # A group holding every trial indexes with a slice: no copies in the hot path.
            index = slice(None) if ids.size == self.nsim else ids
            estimator: Estimator = RawOdometry() if kind == "raw" else Smoother(gains[ids])
            self._groups.append((index, estimator))
        self._out = np.zeros((self.nsim, 3))

    def reset(self, pose: np.ndarray) -> None:
        for index, estimator in self._groups:
            estimator.reset(pose[index])

    @property
    def output(self) -> np.ndarray:
        """The array ``update`` returns, the same object every tick, (nsim, 3)."""
        return self._out

    def update(self, odometry: np.ndarray) -> np.ndarray:
        """Estimated pose of every trial, (nsim, 3), in ``output``."""
        if len(self._groups) == 1:
            self._out[:] = self._groups[0][1].update(odometry)
            return self._out
        for index, estimator in self._groups:
            self._out[index] = estimator.update(odometry[index])
        return self._out
