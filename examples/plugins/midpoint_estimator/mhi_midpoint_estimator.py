"""An estimator plug-in for mhi-mujoco: half-way between the last two odometry samples.

A two-tap moving average of the odometry: it halves each step the odometry puts into
x̂E, as the paper's smoother does with K = 0.5 applied once per sample, at the price of
half an odometry period of delay. ``pip install`` this folder and ``--estimator
midpoint`` selects it (the entry point is in ``pyproject.toml``).
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.plugins import EstimatorBase, EstimatorContext, EstimatorInput


class Midpoint(EstimatorBase):
    """Half-way between the last two odometry samples (x, y and the wrapped heading)."""

    def __init__(self, context: EstimatorContext):
        self.previous = np.zeros((context.nsim, 3))
        self.pose = np.zeros((context.nsim, 3))

    def reset(self, inputs: EstimatorInput) -> None:
        self.previous[:] = inputs.odometry
        self.pose[:] = inputs.odometry

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        new = inputs.odometry_new  # (n,) bool: a sample arrived at this tick
        step = inputs.odometry - self.previous
        step[:, 2] = (step[:, 2] + np.pi) % (2 * np.pi) - np.pi  # the short way round
        midpoint = self.previous + 0.5 * step
        self.pose[new] = midpoint[new]
        self.previous[new] = inputs.odometry[new]
        return self.pose
