"""The multirate clock: physics timestep, haptic period TH and platform period TM.

Periods are given in seconds once and converted once to integer step counts: the
haptic period must be an integer multiple of the physics timestep, and the platform
period an integer multiple of the haptic period, so that every platform tick falls
on a haptic tick and every haptic tick on a physics step.
"""

from __future__ import annotations

import dataclasses

from mhi_mujoco.errors import ScenarioError
from mhi_mujoco.validation import require_positive, require_range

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
    """

    physics_timestep_s: float = 0.0005
    haptic_period_s: float = 0.001
    platform_period_s: float = 0.01

    def __post_init__(self) -> None:
        require_positive("timing.physics_timestep_s", self.physics_timestep_s)
        require_positive("timing.haptic_period_s", self.haptic_period_s)
        require_positive("timing.platform_period_s", self.platform_period_s)
        require_range("timing.physics_timestep_s", self.physics_timestep_s, 1e-6, 0.01)
        require_range("timing.haptic_period_s", self.haptic_period_s, 1e-5, 0.1)
        require_range("timing.platform_period_s", self.platform_period_s, 1e-5, 1.0)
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
