"""The operator contract: who moves the hand, and where the platform should face.

An operator is made once per run by calling its registered factory (a class, or a
``from_context`` classmethod) with an :class:`OperatorContext`; the loop asks it for its
script a block of ticks at a time (``references``), and pulls the hand's servos towards
the reference it gives. It is chosen by name, ``operator.name`` (built-ins: ``script``,
the phase script of ``[operator]``, and ``tour``, the legs of ``[[tour.leg]]``; empty
picks ``tour`` when the scenario has legs), its parameters are ``[operator.<name>]``, and
installed packages join through the entry-point group ``mhi_mujoco.operators``. The kind
is declared once, in :data:`OPERATOR` (its registry :data:`OPERATORS`; its table is
``operators.hand.OperatorCfg``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from mhi_mujoco.core.components import ComponentKind, TrialColumns
from mhi_mujoco.core.errors import MhiError

if TYPE_CHECKING:
    from mhi_mujoco.rendering.environment import Environment


# The phase after an operator's last one: the reference stays where it is.
DONE = "done"


class OperatorError(MhiError):
    """An operator is unknown, badly configured, or broke its contract."""


@dataclasses.dataclass(frozen=True)
class OperatorContext(TrialColumns):
    """What an operator is made from, for the trials of one batch.

    Attributes:
      name: the operator's registered name.
      scenarios: the trials' scenarios (their ``[operator]`` and ``[tour]`` tables).
      start: the end-effector's start, where the hand is at t = 0, (n, 3) [m].
      start_pose: the platform's start pose (x, y, ψ), (n, 3).
      normal: each flat wall's inward unit normal, (n, 3).
      wall_distance_m: from the start to each flat wall's surface, (n,) [m].
      stiffness_n_per_m: each wall's stiffness, (n,) [N/m] (for a press's depth).
      environment: the loaded environment, or None for the flat wall.
      seeds: one per trial, (n,).
      params: per trial, the operator's ``Params`` (None for one without).
    """

    name: str
    scenarios: Sequence[Any]
    start: np.ndarray
    start_pose: np.ndarray
    normal: np.ndarray
    wall_distance_m: np.ndarray
    stiffness_n_per_m: np.ndarray
    environment: Environment | None
    seeds: np.ndarray
    params: tuple[Any, ...]


class Operator(Protocol):
    """What the loop asks of an operator.

    Attributes:
      phases: the names of its phases, the last one ``done``; the trace's ``phase``
        indexes them, and the metrics hold still in those named ``hold``.
    """

    phases: tuple[str, ...]

    def references(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The script at many instants (B,): the hand's reference (n, B, 3) [m], its
        velocity (n, B, 3) [m/s] and the phase index (n, B)."""
        ...

    def headings(self, times_s: np.ndarray) -> np.ndarray | None:
        """The platform's heading reference at those instants, (n, B) [rad]; None to
        hold the start's."""
        ...


class OperatorBase:
    """Defaults for an operator: the platform holds its start heading."""

    def headings(self, times_s: np.ndarray) -> np.ndarray | None:
        del times_s
        return None


OPERATOR: ComponentKind[Callable[[OperatorContext], Operator]] = ComponentKind(
    name="operator",
    group="mhi_mujoco.operators",
    builtins={
        "script": "mhi_mujoco.operators.hand:ScriptedOperator.from_context",
        "tour": "mhi_mujoco.operators.tour:TourOperator.from_context",
    },
    prefix="operator.",
    context=OperatorContext,
    error=OperatorError,
    members=("phases", "references", "headings"),
    base="operators.base.OperatorBase",
)
OPERATORS = OPERATOR.registry


def script_phase(times_s: np.ndarray, starts_s: np.ndarray) -> np.ndarray:
    """Each trial's phase at each instant, (n, B): the last phase started by then.

    Args:
      times_s: instants [s], (B,).
      starts_s: when each trial's phases start [s], (n, P), the first at 0, increasing.
    """
    t = np.asarray(times_s, dtype=float)
    # Counted one phase at a time: an (n, B) array at a time, not (n, B, P).
    phase = np.zeros((len(starts_s), len(t)), dtype=np.int64)
    for starts in starts_s[:, 1:].T:
        phase += t[None, :] >= starts[:, None]
    return phase


def piecewise_script(
    times_s: np.ndarray, starts_s: np.ndarray, origins: np.ndarray, velocity: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A script of constant-velocity phases at many instants: each trial's phase p runs
    from ``starts_s[:, p]`` on, from ``origins[:, p]`` at ``velocity[:, p]``.

    Args:
      times_s: instants [s], (B,).
      starts_s: (n, P) [s]; origins: (n, P, 3) [m]; velocity: (n, P, 3) [m/s].

    Returns:
      reference (n, B, 3) [m], its velocity (n, B, 3) [m/s] and the phase (n, B).
    """
    t = np.asarray(times_s, dtype=float)
    phase = script_phase(t, starts_s)
    # Each (trial, phase) pair as one flat index: a take of rows, not a two-array index.
    flat = np.arange(len(starts_s))[:, None] * starts_s.shape[1] + phase
    speed = np.take(velocity.reshape(-1, 3), flat, axis=0)
    elapsed = t[None, :] - np.take(starts_s.ravel(), flat)
    origin = np.take(origins.reshape(-1, 3), flat, axis=0)
    return origin + speed * elapsed[..., None], speed, phase
