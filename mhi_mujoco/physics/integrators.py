"""MuJoCo's integrators as a scenario names them, and what each does to a sampled wall.

The physics moves stability boundaries. A wall's force is computed every TH and held
(a zero-order hold), which delays it by TH/2 on average: the exact sampled-data
boundary of a mass–damper with a held spring is K ≈ 2b/TH. MuJoCo's semi-implicit
integrators (``euler``, ``implicit``, ``implicitfast``) update the velocity first and
integrate the position with the new velocity, which leads the force by dt/2 and cancels
part of the hold's delay: their boundary is 2b/(TH − dt) (:func:`boundary_bias`;
measured by ``mhi-mujoco convergence``: +100 % at dt = TH/2, +11 % at TH/10, a
1 ms step with one physics step per tick cancels the hold's delay entirely). RK4 has no
such lead and gives the exact boundary at dt = TH. That is the default
(``physics_integrator = "rk4"``, ``physics_timestep_s = TH``), the cheapest setting
within 3 % of the exact boundary and 2 % of the finest physics on the headline metrics
(see the documentation's Physics page, docs/concepts/physics.md, for the study and
its costs).
"""

from __future__ import annotations

import math
import typing
from typing import Literal

import mujoco

Integrator = Literal["rk4", "implicitfast", "implicit", "euler"]
INTEGRATORS: tuple[str, ...] = typing.get_args(Integrator)
# The integrators whose velocity-first update leads a held force by dt/2.
SEMI_IMPLICIT: frozenset[str] = frozenset({"implicitfast", "implicit", "euler"})
# The largest shift of a stability boundary a scenario's physics may make unwarned [1].
BOUNDARY_BIAS_TOLERANCE = 0.03

# The scenario's integrator names (INTEGRATORS), as MuJoCo's enum.
INTEGRATOR_ENUM = {
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
}


def boundary_bias(integrator: str, timestep_s: float, haptic_period_s: float) -> float:
    """How far the physics moves a held spring's stability boundary, relative [1].

    A semi-implicit step leads the force by dt/2 and cancels that much of the
    zero-order hold's TH/2 delay: the critical stiffness of a mass–damper becomes
    2b/(TH − dt) instead of 2b/TH, a bias of dt/(TH − dt) (infinite at dt = TH, where
    the lead cancels the hold's delay entirely). RK4 evaluates the held force at
    its stages without that lead: 0 (checked against the exact discrete-time boundary
    by tests/test_convergence.py, within 3 % at dt = TH and TH/2).

    Args:
      integrator: one of INTEGRATORS.
      timestep_s: the physics step dt [s].
      haptic_period_s: TH [s].
    """
    if integrator not in SEMI_IMPLICIT:
        return 0.0
    if timestep_s >= haptic_period_s:
        return float("inf")
    return timestep_s / (haptic_period_s - timestep_s)


def finest_divisor() -> int:
    """The smallest n for which a semi-implicit step TH/n, a step that divides TH, is
    within BOUNDARY_BIAS_TOLERANCE: dt/(TH − dt) = 1/(n − 1) ≤ tol."""
    return math.ceil(1.0 + 1.0 / BOUNDARY_BIAS_TOLERANCE)
