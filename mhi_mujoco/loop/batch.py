"""One batch of trials: which scenarios can share it (:func:`batch_key`,
:func:`check_shared`), and each trial's model parameters written into it
(:func:`set_trial_parameters`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import mujoco
import mujoco.batch
import numpy as np

from mhi_mujoco.core.errors import ScenarioError

if TYPE_CHECKING:  # annotations only: the batch's rules read the scenarios' fields
    from mhi_mujoco.loop.scenario import Scenario
    from mhi_mujoco.physics.model import MhiLayout

# Fields every trial of one batch must share: they fix the model, the clock and the
# sizes of the arrays.
_SHARED = (
    "model", "duration_s", "timing", "sensing", "sensors", "faults", "safety",
    "source_dir", "environment", "tour",
)  # fmt: skip


def batch_key(scenario: Scenario) -> tuple:
    """What ``scenario`` must share with every other trial of its batch: the fields of
    ``_SHARED``, the operator's phases and the compiled model (a compliant mount has a
    model of its own). Trials with equal keys can run as one batch (the key is
    hashable)."""
    return (
        *(getattr(scenario, name) for name in _SHARED),
        scenario.operator.script(),
        scenario.device.model_mount_kg,
        scenario.renderer_name(),
        scenario.operator_name(),
    )


def check_shared(scenarios: Sequence[Scenario]) -> None:
    if not scenarios:
        raise ScenarioError("a batch needs at least one trial")
    first = scenarios[0]
    for i, other in enumerate(scenarios[1:], start=1):
        for name in _SHARED:
            if getattr(other, name) != getattr(first, name):
                raise ScenarioError(
                    f"trial {i}: {name} = {getattr(other, name)!r} differs from trial 0's "
                    f"{getattr(first, name)!r}; trials of one batch share {', '.join(_SHARED)}"
                )
        if other.operator.script() != first.operator.script():
            raise ScenarioError(
                f"trial {i}: operator.phases (or tap_count) differ from trial 0's; trials of "
                "one batch share them"
            )
        mine, theirs = other.operator_name(), first.operator_name()
        if mine != theirs:
            raise ScenarioError(
                f"trial {i}: its operator {mine!r} differs from trial 0's {theirs!r}; trials "
                "of one batch share the operator"
            )
        if other.device.model_mount_kg != first.device.model_mount_kg:
            raise ScenarioError(
                f"trial {i}: its device mount (compliant or rigid, its mass) differs from "
                "trial 0's; trials of one batch share the model"
            )


def set_trial_parameters(
    expand: Callable[[str], np.ndarray],
    model: mujoco.MjModel,
    layout: MhiLayout,
    scenarios: Sequence[Scenario],
) -> None:
    """Write each trial's model parameters: the operator's hand (its mass, the arm's
    servo K_h, B_h) and the device's imperfections (:mod:`mhi_mujoco.physics.device`:
    end-effector friction and damping as joint values through the lever arms, the
    mount's springs). Nothing of the device is touched for the ideal one, whose model
    stays as written.

    Args:
      expand: a model field's per-trial array by name, (n, ...), written in place:
        ``Batch.expand`` for a batch, ``lambda name: getattr(model, name)[None]`` for
        one ``MjModel`` (one trial).
      model: the model the fields are of (for its joints' dof addresses).
      layout: the model's :class:`MhiLayout`.
      scenarios: one per trial.
    """

    def column(get: Callable[[Scenario], float]) -> np.ndarray:
        return np.array([get(s) for s in scenarios], dtype=float)

    arm_k = column(lambda s: s.operator.arm_stiffness_n_per_m)
    arm_b = column(lambda s: s.operator.arm_damping_n_s_per_m)
    gainprm, biasprm = expand("actuator_gainprm"), expand("actuator_biasprm")
    for k in layout.hand_actuators:  # position servo: kp (ctrl − length) − kv velocity
        gainprm[:, k, 0] = arm_k
        biasprm[:, k, 1] = -arm_k
        biasprm[:, k, 2] = -arm_b
    expand("body_mass")[:, layout.hand_body] = column(lambda s: s.operator.hand_mass_kg)
    friction = column(lambda s: s.device.friction_n)
    damping = column(lambda s: s.device.damping_n_s_per_m)
    dofs, lever = layout.arm_dofs, layout.arm_lever
    if friction.any():
        expand("dof_frictionloss")[:, dofs] = friction[:, None] * lever
    if damping.any():
        expand("dof_damping")[:, dofs] += damping[:, None] * lever**2
    if layout.mount_joints is not None:
        expand("jnt_stiffness")[:, layout.mount_joints] = column(
            lambda s: s.device.mount_stiffness_n_per_m
        )[:, None]
        expand("dof_damping")[:, model.jnt_dofadr[layout.mount_joints]] = column(
            lambda s: s.device.mount_damping_n_s_per_m
        )[:, None]
