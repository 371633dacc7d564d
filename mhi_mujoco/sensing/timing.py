"""The multirate clock: physics step and integrator, haptic period TH and platform period
TM.

Periods are given in seconds once and converted once to integer step counts: the
haptic period must be an integer multiple of the physics timestep, and the platform
period an integer multiple of the haptic period, so that every platform tick falls
on a haptic tick and every haptic tick on a physics step.

The physics step and integrator are set here with the clock (``timing.physics_*``); what
they do to a sampled wall is :mod:`mhi_mujoco.physics.integrators`.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import (
    Choice,
    Positive,
    Range,
    check_fields,
)
from mhi_mujoco.physics.integrators import (
    BOUNDARY_BIAS_TOLERANCE,
    INTEGRATORS,
    Integrator,
    boundary_bias,
    finest_divisor,
)

# Relative tolerance on "is an integer multiple": periods typed in decimal seconds
# (0.001, 0.0005) are not exact in binary floating point.
_MULTIPLE_RTOL = 1e-9


@dataclasses.dataclass(frozen=True, kw_only=True)
class TimingCfg:
    """Sampling periods of the three loops.

    Attributes:
      physics_timestep_s: MuJoCo integration step [s]; must divide the haptic period.
      haptic_period_s: TH, encoder sampling and impedance control period [s]
        (Table 1 of the paper: 0.001 s).
      platform_period_s: TM, odometry sampling and platform control period [s]
        (Table 1: 0.01 s); an integer multiple of TH.
      physics_integrator: MuJoCo's integrator (``rk4``, ``implicitfast``, ``implicit``,
        ``euler``); it replaces the model file's.
    """

    physics_timestep_s: Annotated[float, Positive(), Range(1e-6, 0.01)] = 0.001
    haptic_period_s: Annotated[float, Positive(), Range(1e-5, 0.1)] = 0.001
    platform_period_s: Annotated[float, Positive(), Range(1e-5, 1.0)] = 0.01
    physics_integrator: Annotated[Integrator, Choice(INTEGRATORS)] = "rk4"

    def __post_init__(self) -> None:
        check_fields(self, "timing.")
        integer_ratio(
            "timing.haptic_period_s",
            self.haptic_period_s,
            "timing.physics_timestep_s",
            self.physics_timestep_s,
        )
        integer_ratio(
            "timing.platform_period_s",
            self.platform_period_s,
            "timing.haptic_period_s",
            self.haptic_period_s,
        )

    @property
    def substeps_per_tick(self) -> int:
        """Physics steps per haptic tick."""
        return round(self.haptic_period_s / self.physics_timestep_s)

    @property
    def ticks_per_platform_tick(self) -> int:
        """Haptic ticks per odometry sample: the paper's m = floor(TM / TH)."""
        return round(self.platform_period_s / self.haptic_period_s)

    def ticks(self, duration_s: float) -> int:
        """Number of haptic ticks in ``duration_s`` [s] (rounded to the nearest)."""
        return max(1, round(duration_s / self.haptic_period_s))

    @property
    def boundary_bias(self) -> float:
        """:func:`boundary_bias` of this clock's physics."""
        return boundary_bias(self.physics_integrator, self.physics_timestep_s, self.haptic_period_s)

    def physics_warning(self) -> str | None:
        """A one-line warning when the physics shifts a sampled wall's stability boundary
        by more than BOUNDARY_BIAS_TOLERANCE, or None."""
        bias = self.boundary_bias
        if bias <= BOUNDARY_BIAS_TOLERANCE:
            return None
        return (
            f"timing.physics_timestep_s = {self.physics_timestep_s:g} s with "
            f"timing.physics_integrator = {self.physics_integrator!r} raises a sampled "
            f"wall's stability boundary by {bias:+.0%} (2b/(TH − dt) against the exact "
            f"2b/TH, TH = {self.haptic_period_s:g} s); use physics_integrator = 'rk4' or "
            f"a step of at most TH/{finest_divisor()} "
            f"({self.haptic_period_s / finest_divisor():.3g} s)"
        )


def integer_ratio(name: str, period: float, base_name: str, base: float) -> int:
    """Return ``period / base`` as an int, or raise if it is not an integer >= 1.

    Args:
      name: field name of ``period``, for the message.
      period: the longer period [s].
      base_name: field name of ``base``.
      base: the shorter period [s].
    """
    ratio = period / base
    n = round(ratio)
    if n < 1 or abs(ratio - n) > _MULTIPLE_RTOL * max(1.0, ratio):
        raise ScenarioError(
            f"{name} = {period!r} is not an integer multiple of {base_name} = {base!r} "
            f"(ratio {ratio:.6g}); choose {base_name} so that it divides {name}"
        )
    return n
