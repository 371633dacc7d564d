"""A tour of an environment: the operator walks a path of waypoints and touches things.

``[[tour.leg]]`` tables list the legs in order. Each moves the hand's reference in a
straight line from where the last one ended to its point ``to`` (world frame [m]) at a
human speed, then holds it ``hold_s``; the platform follows the hand (its centring
controller, under VM) and turns to the leg's ``heading_deg`` under its yaw-rate limit.

- ``walk``: through free space (default 0.8 m/s, a slow walk: people walk at about
  1.2–1.4 m/s, slower when they reach out to touch);
- ``approach``, ``leave``: slowly towards or away from a surface (0.15 m/s);
- ``touch``: into the surface at ``to`` (0.1 m/s), to the depth at which the press force
  holds against the wall's and the arm's springs, F (1/K + 1/K_h), as in the operator's
  ``press``;
- ``slide``: along the surface to ``to`` at that depth (0.2 m/s);
- ``corner``: like ``touch``, pressed into every surface within 1 cm of ``to`` (two walls
  of a corner, the edge of a table);
- ``turn``: the hand stays while the platform turns to ``heading_deg``.

The surfaces a pressed leg (``touch``, ``slide``, ``corner``) pushes into are those
within 1 cm of its ``to`` in the environment: one for a point in the middle of a face,
two at a corner (``corner`` names the intent; a ``touch`` there presses both too). Speeds,
the force and the holds are scaled per trial by a seeded factor in [1 − v, 1 + v]
(``operator.variability``). The script is open loop, like the operator's, so that trials
with different estimators follow the same path.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.pose import wrap_angle
from mhi_mujoco.core.validation import Range, check_fields, require_range
from mhi_mujoco.operators.base import (
    DONE,
    OperatorBase,
    OperatorContext,
    piecewise_script,
    script_phase,
)
from mhi_mujoco.rendering.environment import Primitives, outward_normal, primitives_near

if TYPE_CHECKING:
    from mhi_mujoco.operators.hand import OperatorCfg

Action = Literal["walk", "approach", "touch", "slide", "corner", "leave", "turn"]
ACTIONS: tuple[str, ...] = ("walk", "approach", "touch", "slide", "corner", "leave", "turn")
PRESSED = ("touch", "slide", "corner")
DEFAULT_SPEED_M_PER_S = {
    "walk": 0.8,
    "approach": 0.15,
    "touch": 0.1,
    "slide": 0.2,
    "corner": 0.1,
    "leave": 0.15,
    "turn": 0.0,
}
# A pressed leg pushes into the surfaces this close to its point [m].
CONTACT_RADIUS_M = 0.01
# How long a ``turn`` waits beyond the time the yaw-rate limit needs [s].
TURN_MARGIN_S = 0.3


@dataclasses.dataclass(frozen=True, kw_only=True)
class LegCfg:
    """One leg of a tour.

    Attributes:
      action: what the hand does (see the module docstring).
      to: the hand's target, world frame [m]; on the surface for a pressed leg.
      speed_m_per_s: the reference's speed (0: the action's default).
      hold_s: time held at the end of the leg [s] (a ``hold`` phase).
      heading_deg: the platform's heading from this leg on [deg] (None: unchanged).
    """

    action: Action
    to: tuple[float, float, float] = (0.0, 0.0, 0.0)
    speed_m_per_s: Annotated[float, Range(0.0, 3.0)] = 0.0
    hold_s: Annotated[float, Range(0.0, 600.0)] = 0.0
    heading_deg: float | None = None

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise ScenarioError(
                f"tour.leg.action = {self.action!r}: must be one of {', '.join(ACTIONS)}"
            )
        for i, value in enumerate(self.to):
            require_range(f"tour.leg.to[{i}]", value, -1e3, 1e3)
        check_fields(self, "tour.leg.")
        if self.heading_deg is not None:
            require_range("tour.leg.heading_deg", self.heading_deg, -720.0, 720.0)

    @property
    def speed(self) -> float:
        return self.speed_m_per_s or DEFAULT_SPEED_M_PER_S[self.action]


@dataclasses.dataclass(frozen=True, kw_only=True)
class TourCfg:
    """``[tour]``: the legs (``[[tour.leg]]``) and the force pressed legs hold.

    Attributes:
      leg: the legs, in order (none: the operator's ``phases`` script runs instead).
      press_force_n: the force a pressed leg holds in static equilibrium [N].
    """

    leg: tuple[LegCfg, ...] = ()
    press_force_n: Annotated[float, Range(0.1, 100.0)] = 3.0

    def __post_init__(self) -> None:
        check_fields(self, "tour.")

    @property
    def enabled(self) -> bool:
        return bool(self.leg)

    def script(self) -> tuple[str, ...]:
        """The phase names the tour runs through (a leg, and its hold when it has one)."""
        out: list[str] = []
        for leg in self.leg:
            out.append(leg.action)
            if leg.hold_s > 0:
                out.append("hold")
        return tuple(out)


def inward_normals(primitives: Primitives, point: np.ndarray, radius: float) -> np.ndarray:
    """The inward unit normals, (k, 3), of the primitives whose surface lies within
    ``radius`` of ``point`` (3,): the directions a hand at ``point`` presses into."""
    near = primitives_near(primitives, point, radius)
    return np.array([-outward_normal(primitives, j, point) for j in near]).reshape(-1, 3)


class TourOperator(OperatorBase):
    """The tour's script for every trial, with the interface of
    :class:`~mhi_mujoco.operators.hand.ScriptedOperator` (``phases``, ``references``) and the
    platform's heading reference (``headings``).

    Args:
      tour: the tour.
      cfgs: the trials' operator sections (hand, arm, variability).
      start: the hand's start, (nsim, 3) [m].
      start_heading: the platform's start heading, (nsim,) [rad].
      primitives: the environment's primitives (shared by the trials).
      wall_stiffness_n_per_m: K per trial, (nsim,), for the press depth.
      max_yaw_rate: the platform's yaw-rate limit per trial, (nsim,) [rad/s].
      seeds: one per trial, (nsim,).
    """

    @classmethod
    def from_context(cls, context: OperatorContext) -> TourOperator:
        """``tour``: the legs of ``[[tour.leg]]`` on the environment's primitives."""
        if context.environment is None:
            raise ScenarioError("operator.name = 'tour': a tour needs environment.file")
        return cls(
            context.scenarios[0].tour,
            [s.operator for s in context.scenarios],
            context.start,
            context.start_pose[:, 2],
            context.environment.primitives,
            context.stiffness_n_per_m,
            context.column(lambda s: s.platform.max_yaw_rate_rad_per_s),
            context.seeds,
        )

    def __init__(
        self,
        tour: TourCfg,
        cfgs: list[OperatorCfg],
        start: np.ndarray,
        start_heading: np.ndarray,
        primitives: Primitives,
        wall_stiffness_n_per_m: np.ndarray,
        max_yaw_rate: np.ndarray,
        seeds: np.ndarray,
    ):
        self.phases: tuple[str, ...] = (*tour.script(), DONE)
        nsim, nphase = len(cfgs), len(self.phases)
        self.velocity = np.zeros((nsim, nphase, 3))
        self.duration = np.full((nsim, nphase), np.inf)
        self.heading = np.zeros((nsim, nphase))
        self._origins = np.zeros((nsim, nphase, 3))
        # The press directions at each pressed leg's point (the same for every trial).
        pushes = [
            inward_normals(primitives, np.array(leg.to), CONTACT_RADIUS_M).sum(axis=0)
            if leg.action in PRESSED
            else np.zeros(3)
            for leg in tour.leg
        ]
        for k, (leg, push) in enumerate(zip(tour.leg, pushes, strict=True)):
            if leg.action in PRESSED and not push.any():
                raise ScenarioError(
                    f"tour.leg[{k}] ({leg.action}): no haptic surface within "
                    f"{CONTACT_RADIUS_M * 1e3:g} mm of to = {list(leg.to)}"
                )
        for i, (cfg, seed) in enumerate(zip(cfgs, seeds, strict=True)):
            rng = np.random.default_rng([int(seed), 7])
            jitter = 1.0 + cfg.variability * rng.uniform(-1, 1, (len(tour.leg), 2))
            force = tour.press_force_n * (1.0 + cfg.variability * rng.uniform(-1, 1))
            depth = force * (1.0 / wall_stiffness_n_per_m[i] + 1.0 / cfg.arm_stiffness_n_per_m)
            here, heading, p = np.array(start[i], dtype=float), float(start_heading[i]), 0
            for k, (leg, push) in enumerate(zip(tour.leg, pushes, strict=True)):
                target = np.array(leg.to, dtype=float) + depth * push
                before = heading
                if leg.heading_deg is not None:
                    heading = np.deg2rad(leg.heading_deg)
                if leg.action == "turn":
                    target = here
                    # The platform turns the short way (its heading error is wrapped).
                    turn = abs(float(wrap_angle(heading - before)))
                    duration = turn / max_yaw_rate[i] + TURN_MARGIN_S
                    velocity = np.zeros(3)
                else:
                    travel = target - here
                    speed = leg.speed * jitter[k, 0]
                    duration = max(float(np.linalg.norm(travel)) / speed, 1e-3)
                    velocity = travel / duration
                self._origins[i, p], self.velocity[i, p] = here, velocity
                self.duration[i, p], self.heading[i, p] = duration, heading
                p += 1
                here = here + velocity * duration
                if leg.hold_s > 0:
                    self._origins[i, p], self.heading[i, p] = here, heading
                    self.duration[i, p] = leg.hold_s * jitter[k, 1]
                    p += 1
            self._origins[i, p], self.heading[i, p] = here, heading
        ends = np.cumsum(self.duration, axis=1)
        self._starts = np.concatenate([np.zeros((nsim, 1)), ends[:, :-1]], axis=1)
        self._rows = np.arange(nsim)
        self.end_s = ends[:, -2] if nphase > 1 else np.zeros(nsim)

    def references(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The script at many instants: reference (nsim, B, 3), velocity (nsim, B, 3),
        phase index (nsim, B)."""
        return piecewise_script(times_s, self._starts, self._origins, self.velocity)

    def headings(self, times_s: np.ndarray) -> np.ndarray:
        """The platform's heading reference at many instants, (nsim, B) [rad]."""
        return self.heading[self._rows[:, None], script_phase(times_s, self._starts)]
