"""The platform controller contract: how the mobile base follows the hand.

Every TM, when an odometry sample arrives, the loop asks each trial's controller for the
platform's command (the controls of its three platform actuators). A controller is made
once per batch by calling its registered factory (a class, or a ``from_context``
classmethod) with a :class:`ControllerContext` for the trials that chose it, before the
batch's constants are set, so that it may reconfigure their actuators (the position
servo turns the velocity servos into force motors). It is chosen by name,
``platform.controller.name`` (or the older ``platform.control``; built-ins ``velocity``
and ``position_on_odometry``), its parameters are ``[platform.controller.<name>]``, and
installed packages join through the entry-point group ``mhi_mujoco.controllers``. The
kind is declared once, in :data:`CONTROLLER` (its registry :data:`CONTROLLERS`, its table
:class:`ControllerCfg`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from mhi_mujoco.core.components import ComponentKind, ComponentTable, TrialColumns
from mhi_mujoco.core.errors import MhiError


class ControllerError(MhiError):
    """A platform controller is unknown, badly configured, or broke its contract."""


@dataclasses.dataclass(frozen=True)
class ControllerContext(TrialColumns):
    """What a platform controller is made from: its trials of one batch.

    Attributes:
      name: the controller's registered name.
      scenarios: its trials' scenarios (their ``[platform]`` tables).
      trials: their indices in the batch, (k,).
      period_s: TM, the odometry period [s] (the controller runs at it).
      layout: the model's :class:`~mhi_mujoco.physics.model.MhiLayout` (actuators,
        workspace centre, platform inertia).
      batch: the ``mujoco.batch.Batch``, before ``set_const`` (per-trial actuator
        parameters may be expanded and set for ``trials``).
      model: the compiled ``MjModel`` of the batch.
      params: per trial, the controller's ``Params`` (None for one without).
    """

    name: str
    scenarios: Sequence[Any]
    trials: np.ndarray
    period_s: float
    layout: Any
    batch: Any
    model: Any
    params: tuple[Any, ...]


@dataclasses.dataclass(frozen=True)
class ControllerInput:
    """What a controller sees every TM, for its trials (views, valid during the call).

    Attributes:
      arm: x̂H, the end-effector in the device frame from the encoders, (k, 3) [m].
      odometry: x̂M, the held odometry pose (x, y, ψ), (k, 3).
      yaw_reference: ψ0, the heading to hold (the operator's, or the start's), (k,).
    """

    arm: np.ndarray
    odometry: np.ndarray
    yaw_reference: np.ndarray


class PlatformController(Protocol):
    """What the loop calls."""

    def reset(self, odometry: np.ndarray) -> None:
        """Start with the first odometry sample (k, 3) (the known start pose)."""
        ...

    def command(self, inputs: ControllerInput) -> np.ndarray:
        """The controls of the platform's three actuators for its trials, (k, 3)."""
        ...


CONTROLLER: ComponentKind[Callable[[ControllerContext], PlatformController]] = ComponentKind(
    name="controller",
    noun="platform controller",
    group="mhi_mujoco.controllers",
    builtins={
        "velocity": "mhi_mujoco.control.controllers:VelocityController",
        "position_on_odometry": "mhi_mujoco.control.controllers:PositionServo.from_context",
    },
    prefix="platform.controller.",
    context=ControllerContext,
    error=ControllerError,
    members=("reset", "command"),
    base="its protocol",
)
CONTROLLERS = CONTROLLER.registry


@dataclasses.dataclass(frozen=True, kw_only=True)
class ControllerCfg(ComponentTable, kind=CONTROLLER):
    """The ``[platform.controller]`` table: which controller, and each one's parameters.

    Attributes:
      name: a registered platform controller; empty (the default) for
        ``platform.control``'s.
      params: each controller's own table, by name.
    """

    name: str = ""
    params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict, hash=False)


class ControllerBank:
    """Each trial's platform controller: one per registered name among the trials,
    each over its own trials.

    Args:
      names: each trial's controller name.
      make_context: ``make_context(name, trials)`` -> its :class:`ControllerContext`.
    """

    def __init__(
        self,
        names: Sequence[str],
        make_context: Callable[[str, np.ndarray], ControllerContext],
    ):
        self.groups: list[tuple[PlatformController, Any]] = []
        names = list(names)
        for name in dict.fromkeys(names):
            trials = np.array([k for k, n in enumerate(names) if n == name], dtype=np.int64)
            rows: Any = slice(None) if len(trials) == len(names) else trials
            self.groups.append((CONTROLLER.build(name, make_context(name, trials)), rows))

    def reset(self, odometry: np.ndarray) -> None:
        for controller, rows in self.groups:
            controller.reset(odometry[rows])

    def command(
        self, arm: np.ndarray, odometry: np.ndarray, yaw_reference: np.ndarray, out: np.ndarray
    ) -> None:
        """Every TM: each controller's command into its trials' rows of ``out``."""
        for controller, rows in self.groups:
            out[rows] = controller.command(
                ControllerInput(arm[rows], odometry[rows], yaw_reference[rows])
            )
