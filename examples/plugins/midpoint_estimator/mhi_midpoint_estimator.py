"""An estimator plug-in for mhi-mujoco: half-way between the last two odometry samples.

A two-tap moving average of the odometry: it halves each step the odometry puts into
x̂E, as the paper's smoother does with K = 0.5 applied once per sample, at the price of
half an odometry period of delay. ``pip install`` this folder and ``--estimator
midpoint`` selects it (the entry point is in ``pyproject.toml``).

It also offers its update as a compiled law (``compiled_law``: a numba function of
``(tick, time_s, *arrays)``), so that a batch of it and the built-ins runs the whole
haptic tick in one compiled call; ``tests/test_midpoint.py`` checks that this gives the
Python update's traces bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np

from mhi_mujoco.plugins import CompiledLaw, EstimatorBase, EstimatorContext, EstimatorInput


@numba.njit(cache=True)
def midpoint_law(tick, time_s, odometry, new, previous, pose):
    """``Midpoint.update``, in place: the same operations in the same order."""
    for i in range(odometry.shape[0]):
        if not new[i]:
            continue
        for j in range(3):
            step = odometry[i, j] - previous[i, j]
            if j == 2:
                step = (step + np.pi) % (2 * np.pi) - np.pi  # the short way round
            pose[i, j] = previous[i, j] + 0.5 * step
        for j in range(3):
            previous[i, j] = odometry[i, j]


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

    def compiled_law(self, inputs: EstimatorInput) -> CompiledLaw:
        """``update`` for the compiled tick: ``midpoint_law`` on the inputs' arrays (they
        stay current) and this estimator's state; its output is ``pose``."""
        args = (inputs.odometry, inputs.odometry_new, self.previous, self.pose)
        return CompiledLaw(midpoint_law, args, "midpoint", output=self.pose)
