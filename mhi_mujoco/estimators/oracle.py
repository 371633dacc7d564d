"""``oracle``: the true platform pose, an unreachable bound.

No sensor gives it: the simulator hands the true pose to estimators that declare
``uses_ground_truth``, and every table, figure and recording marks them as a bound. What
remains of the estimation error is the encoders' quantization (δH·√3/2 at most), and of
the ripple what the arm's own encoders put into the force.
"""

from __future__ import annotations

import numpy as np

from mhi_mujoco.estimators.base import EstimatorBase, EstimatorContext, EstimatorInput


class Oracle(EstimatorBase):
    """The true platform pose (a bound, not an estimator a device could run)."""

    uses_ground_truth = True

    def __init__(self, context: EstimatorContext):
        del context

    def reset(self, inputs: EstimatorInput) -> None:
        del inputs

    def update(self, inputs: EstimatorInput) -> np.ndarray:
        assert inputs.true_pose is not None  # the engine gives it to uses_ground_truth
        return inputs.true_pose
