"""``raw``: the held odometry itself, the paper's baseline (a step of δM every TM)."""

from __future__ import annotations

import numpy as np

from mhi_mujoco.estimators.base import EstimatorBase, EstimatorContext, EstimatorInput
from mhi_mujoco.kernels import hold_law
from mhi_mujoco.kernels.fuse import CompiledLaw


class RawOdometry(EstimatorBase):
    """The controller sees the zero-order-held odometry x̂M as it is (the paper's
    "without smoothing" condition, section 2)."""

    def __init__(self, context: EstimatorContext):
        del context

    def reset(self, inputs: EstimatorInput) -> None:
        del inputs

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        return inputs.odometry

    def compiled_law(self, inputs: EstimatorInput) -> CompiledLaw:
        """``update`` as a step law of the compiled tick (the estimator contract): nothing
        to compute, its output is the held odometry."""
        return CompiledLaw(hold_law, (), output=inputs.odometry)
