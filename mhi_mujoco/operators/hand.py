"""The scripted operator: a hand with its own mass, driven towards a scripted reference.

The hand grips the end-effector rigidly; the operator's arm impedance (stiffness
K_h, damping B_h, the MJCF's ``hand_*`` actuators) pulls it towards a reference
r(t) that a small state machine moves through phases:

- ``approach``: towards the wall along its normal until the reference reaches it;
- ``press``: on into the wall, slower, to the depth at which the target force holds
  in static equilibrium: F (1/Kve + 1/K_h) beyond the surface (wall and arm springs
  in series);
- ``hold``: still, for a while;
- ``slide``: along the wall's tangent while keeping the pressing depth, so that the
  platform re-centres under the pressing hand (the case odometry steps hurt);
- ``release``: back out of the wall;
- ``walk``: through free space in a given direction;
- ``tap``: repeated taps from the surface, ``tap_count`` of them: in to the pressing
  depth at the approach speed (``tap_in``), a dwell of ``tap_dwell_s`` (``tap_dwell``),
  out to ``tap_gap_m`` off the surface (``tap_out``) and back to the surface
  (``tap_back``), so that the platform re-centres along the wall's normal at every tap
  (the motion of the paper's one-dimensional model, its Fig. 2 and 3). The script names
  the four segments of each tap as its phases.

All trials of a batch share the phase sequence; speeds, forces and durations are
per trial, each scaled by a seeded factor in [1 − v, 1 + v] (``variability`` v).

The script is open loop, a function of time alone: the operator does not react to the
force it feels. Two trials with the same operator and seed therefore follow the same
reference whatever their estimators render, which is what a comparison of estimators
needs (and what a subject asked to repeat one movement approximates).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

import numpy as np

from mhi_mujoco.core.components import ComponentTable
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import (
    Range,
    check_fields,
    require_choice,
)
from mhi_mujoco.operators.base import (
    DONE,
    OPERATOR,
    OperatorBase,
    OperatorContext,
    piecewise_script,
)

Phase = Literal["approach", "press", "hold", "slide", "release", "walk", "tap"]
PHASES: tuple[str, ...] = ("approach", "press", "hold", "slide", "release", "walk", "tap")
# The segments one ``tap`` expands into, in order.
TAP_SEGMENTS: tuple[str, ...] = ("tap_in", "tap_dwell", "tap_out", "tap_back")

# Smallest press force [N]: below it there is no contact to speak of.
MIN_PRESS_FORCE_N = 0.1


@dataclasses.dataclass(frozen=True, kw_only=True)
class OperatorCfg(ComponentTable, kind=OPERATOR):
    """The operator's hand and script.

    Attributes:
      phases: the script, in order (see the module docstring).
      hand_mass_kg: mass of the hand gripping the end-effector [kg].
      arm_stiffness_n_per_m: K_h, human-arm stiffness towards the reference [N/m].
      arm_damping_n_s_per_m: B_h, human-arm damping [N·s/m].
      approach_speed_m_per_s: reference speed towards the wall, and away in ``release``.
      press_speed_m_per_s: reference speed into the wall while pressing.
      press_force_n: target force of ``press`` [N] (static equilibrium).
      hold_s: duration of ``hold`` [s].
      slide_speed_m_per_s: reference speed along the wall (sign picks the direction).
      slide_s: duration of ``slide`` [s].
      release_s: duration of ``release`` [s].
      walk_speed_m_per_s: reference speed in ``walk``.
      walk_direction_deg: direction of ``walk`` from the world x axis [deg].
      walk_s: duration of ``walk`` [s].
      tap_count: taps of a ``tap`` phase (the same for every trial of a batch).
      tap_dwell_s: time held at the pressing depth in each tap [s].
      tap_gap_m: how far off the surface the reference goes between taps [m].
      variability: relative spread of the speeds, force and durations across seeds.
      name: the operator (a registered one): ``script`` (this table's phases), ``tour``
        (the legs of ``[[tour.leg]]``) or a plug-in's; empty (the default) picks
        ``tour`` when the scenario has legs, else ``script``.
      params: each operator's own table, ``[operator.<name>]``, by name.
    """

    phases: tuple[Phase, ...] = ("approach", "press", "hold", "slide", "release")
    hand_mass_kg: Annotated[float, Range(0.01, 20.0)] = 0.5
    arm_stiffness_n_per_m: Annotated[float, Range(1.0, 1e5)] = 300.0
    arm_damping_n_s_per_m: Annotated[float, Range(0.0, 1e3)] = 10.0
    approach_speed_m_per_s: Annotated[float, Range(1e-6, 5.0)] = 0.05
    press_speed_m_per_s: Annotated[float, Range(1e-6, 5.0)] = 0.02
    press_force_n: Annotated[float, Range(MIN_PRESS_FORCE_N, 1e3)] = 4.0
    hold_s: Annotated[float, Range(0.0, 3600.0)] = 0.5
    slide_speed_m_per_s: Annotated[float, Range(-5.0, 5.0)] = 0.15
    slide_s: Annotated[float, Range(0.0, 3600.0)] = 3.0
    release_s: Annotated[float, Range(0.0, 3600.0)] = 0.5
    walk_speed_m_per_s: Annotated[float, Range(0.0, 5.0)] = 0.3
    walk_direction_deg: Annotated[float, Range(-360.0, 360.0)] = 0.0
    walk_s: Annotated[float, Range(0.0, 3600.0)] = 3.0
    tap_count: int = 3
    tap_dwell_s: Annotated[float, Range(0.0, 3600.0)] = 0.1
    tap_gap_m: Annotated[float, Range(0.0, 1.0)] = 0.01
    variability: Annotated[float, Range(0.0, 0.9)] = 0.1
    name: str = ""
    params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        super().__post_init__()  # the operator's name and each operator's table
        if not self.phases:
            raise ScenarioError(f"operator.phases = []: give at least one of {', '.join(PHASES)}")
        for phase in self.phases:
            require_choice("operator.phases", phase, PHASES)
        check_fields(self, "operator.")
        if not 1 <= self.tap_count <= 10_000:
            raise ScenarioError(f"operator.tap_count = {self.tap_count}: must be in [1, 10000]")

    def script(self) -> tuple[str, ...]:
        """The phases as the script runs them: each ``tap`` as its segments."""
        out: list[str] = []
        for phase in self.phases:
            out.extend(TAP_SEGMENTS * self.tap_count if phase == "tap" else (phase,))
        return tuple(out)


class ScriptedOperator(OperatorBase):
    """The phase machine of every trial, vectorised over trials.

    Args:
      cfgs: one configuration per trial; all share ``phases``.
      normals: inward wall normal per trial, (nsim, 3).
      start: initial reference (the end-effector's start), (nsim, 3) [m].
      wall_distance_m: distance from the start to the wall surface, (nsim,) [m].
      wall_stiffness_n_per_m: Kve per trial, (nsim,) [N/m].
      seeds: one seed per trial, (nsim,).
    """

    @classmethod
    def from_context(cls, context: OperatorContext) -> ScriptedOperator:
        """``script``: each trial's ``[operator]`` phases towards its flat wall."""
        return cls(
            [s.operator for s in context.scenarios],
            context.normal,
            context.start,
            context.wall_distance_m,
            context.stiffness_n_per_m,
            context.seeds,
        )

    def __init__(
        self,
        cfgs: list[OperatorCfg],
        normals: np.ndarray,
        start: np.ndarray,
        wall_distance_m: np.ndarray,
        wall_stiffness_n_per_m: np.ndarray,
        seeds: np.ndarray,
    ):
        script = cfgs[0].script()
        for i, cfg in enumerate(cfgs):
            if cfg.script() != script:
                raise ScenarioError(
                    f"trial {i}: operator.phases or operator.tap_count differ from trial 0's; "
                    "trials of one batch share the script"
                )
        self.phases: tuple[str, ...] = (*script, DONE)
        nsim, nphase = len(cfgs), len(self.phases)
        tangents = np.stack([-normals[:, 1], normals[:, 0], np.zeros(nsim)], axis=1)
        self.velocity = np.zeros((nsim, nphase, 3))  # reference velocity per phase [m/s]
        self.duration = np.full((nsim, nphase), np.inf)  # [s]; `done` lasts for ever
        for i, (cfg, seed) in enumerate(zip(cfgs, seeds, strict=True)):
            rng = np.random.default_rng([int(seed), 0])
            # Drawn in this order, so that adding a phase leaves the others' draws as
            # they were: the first six phases, the force, then ``tap``.
            jitter = dict(
                zip(PHASES[:6], 1.0 + cfg.variability * rng.uniform(-1, 1, 6), strict=True)
            )
            force = cfg.press_force_n * (1.0 + cfg.variability * rng.uniform(-1, 1))
            jitter["tap"] = 1.0 + cfg.variability * rng.uniform(-1, 1)
            walk = np.deg2rad(cfg.walk_direction_deg)
            approach = cfg.approach_speed_m_per_s * jitter["approach"]
            press = cfg.press_speed_m_per_s * jitter["press"]
            depth = force * (1.0 / wall_stiffness_n_per_m[i] + 1.0 / cfg.arm_stiffness_n_per_m)
            table = {  # phase: (velocity [m/s], duration [s])
                "approach": (approach * normals[i], wall_distance_m[i] / approach),
                "press": (press * normals[i], depth / press),
                "hold": (np.zeros(3), cfg.hold_s * jitter["hold"]),
                "slide": (cfg.slide_speed_m_per_s * jitter["slide"] * tangents[i], cfg.slide_s),
                "release": (-approach * normals[i], cfg.release_s * jitter["release"]),
                "walk": (
                    cfg.walk_speed_m_per_s
                    * jitter["walk"]
                    * np.array([np.cos(walk), np.sin(walk), 0.0]),
                    cfg.walk_s,
                ),
                # One tap: in to the pressing depth, dwell, out past the surface, back.
                "tap_in": (approach * normals[i], depth / approach),
                "tap_dwell": (np.zeros(3), cfg.tap_dwell_s * jitter["tap"]),
                "tap_out": (-approach * normals[i], (depth + cfg.tap_gap_m) / approach),
                "tap_back": (approach * normals[i], cfg.tap_gap_m / approach),
            }
            for k, phase in enumerate(self.phases[:-1]):
                self.velocity[i, k], self.duration[i, k] = table[phase]
        self._start = np.array(start, dtype=float)
        # Phase k runs from starts[:, k] to starts[:, k + 1], from origins[:, k] on.
        ends = np.cumsum(self.duration, axis=1)  # (nsim, nphase); `done` ends at inf
        self._starts = np.concatenate([np.zeros((nsim, 1)), ends[:, :-1]], axis=1)
        travel = self.velocity[:, :-1] * self.duration[:, :-1, None]  # (nsim, nphase-1, 3)
        self._origins = self._start[:, None] + np.concatenate(
            [np.zeros((nsim, 1, 3)), np.cumsum(travel, axis=1)], axis=1
        )
        self.phase = np.zeros(nsim, dtype=np.int64)

    def references(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The script at many instants at once.

        Args:
          times_s: instants [s], (B,).

        Returns:
          reference (nsim, B, 3) [m], its velocity (nsim, B, 3) [m/s] and the phase
          index (nsim, B).
        """
        return piecewise_script(times_s, self._starts, self._origins, self.velocity)

    def update(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The script at one instant: reference (nsim, 3) [m] and velocity (nsim, 3) [m/s].

        Also sets ``phase`` (nsim,), the index into ``phases`` at that instant.
        """
        reference, velocity, phase = self.references(np.array([time_s]))
        self.phase = phase[:, 0]
        return reference[:, 0], velocity[:, 0]
