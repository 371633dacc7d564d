"""A synthetic subject panel: operators with their own hands, touch and sensitivity.

Each subject is drawn once, from a seed, from documented ranges:

- Hand and arm impedance at the grip. Endpoint stiffness of the human arm in a relaxed
  posture is of the order of 100–1000 N/m, damping 5–30 N·s/m and effective mass a
  fraction of a kilogram to about 2 kg (Dolan, Friedman and Nagurka, IEEE Trans. SMC 23,
  1993; Tsuji, Morasso, Goto and Ito, Biol. Cybern. 72, 1995). A light pinch grip on a
  haptic knob sits at the soft, light end: stiffness 150–600 N/m (log-uniform), damping
  5–20 N·s/m, mass 0.3–0.8 kg.
- The way of touching. Exploration forces on a desktop haptic device are a few newtons
  (the Omega's limit is 12 N): pressing force 2–5 N; approach 3–8 cm/s; walking along the
  wall at 0.1–0.3 m/s, slow walking with a hand on a wall, so that the platform moves
  under the contact at well under its limit VM = 0.4 m/s.
- Vibrotactile sensitivity. Detection thresholds for vibration differ between healthy
  people of one age group by several decibels (see the spread of individual thresholds
  in, e.g., Gescheider, Bolanowski, Hall, Hoffman and Verrillo, Somatosens. Mot. Res. 11,
  1994); the default 4 dB standard deviation is an assumption of that order. Each
  subject's annoyance level is the panel's level times 10^(z·σ/20), z standard normal,
  σ = ``sensitivity_spread_db``.
- The report. A report is a seeded random event (``annoyance.report_probability``): its
  probability rises with the felt measure along a psychometric function of the measure's
  level in dB above the subject's own, 50 % at the subject's level. ``psychometric``
  picks its shape: ``"normal"`` (a cumulative normal in log felt vibration, the
  yes–no observer of signal-detection theory), ``"weibull"`` (1 − exp(−ln 2·x^β) of the
  linear measure x relative to the subject's level, the usual fit to detection data) or
  ``"step"`` (the hard threshold: reported exactly when the measure exceeds the level).
  ``psychometric_width_db`` is its slope, given as the rise from 25 % to 75 % in dB: for
  the Weibull β = 20·log10(ln 4 / ln(4/3)) / width = 13.7 dB / width. Detection
  psychometric functions have Weibull slopes β of about 2 to 5 (Wichmann and Hill,
  Percept. Psychophys. 63, 2001, on the fits of such data; Gescheider, *Psychophysics:
  The Fundamentals*, 3rd ed., 1997, ch. 3, for yes–no vibrotactile detection); the
  default 4 dB (β ≈ 3.4) is an assumption in that range, varied by the sensitivity study
  from 2.7 to 6.8 dB (β 5 to 2). An annoyance report is a judgement above detection, so
  its function may well be shallower: the prior study (``scenarios/sweeps/prior.toml``)
  draws it from 2.7 to 12 dB.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import Choice, Range, check_fields, require_range

PSYCHOMETRIC_SHAPES = ("normal", "weibull", "step")


def _require_interval(field: str, value: tuple[float, float], low: float, high: float) -> None:
    a, b = value
    require_range(f"{field}[0]", a, low, high)
    require_range(f"{field}[1]", b, low, high)
    if a > b:
        raise ScenarioError(f"{field} = {list(value)!r}: the lower end must not exceed the upper")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PanelCfg:
    """Ranges the subjects are drawn from (see the module docstring for the sources).

    Attributes:
      hand_mass_kg: uniform range [kg].
      arm_stiffness_n_per_m: log-uniform range [N/m].
      arm_damping_n_s_per_m: uniform range [N·s/m].
      approach_speed_m_per_s: uniform range [m/s].
      press_force_n: uniform range [N].
      slide_speed_m_per_s: uniform range of the walk along the wall [m/s].
      sensitivity_spread_db: standard deviation of the subjects' thresholds [dB].
      trial_variability: seeded spread of each touch around the subject's own (relative).
      psychometric: shape of the report probability, ``"normal"``, ``"weibull"`` or
        ``"step"`` (see the module docstring).
      psychometric_width_db: its rise from 25 % to 75 % report probability [dB of the
        felt measure]; unused by ``"step"``.
    """

    hand_mass_kg: tuple[float, float] = (0.3, 0.8)
    arm_stiffness_n_per_m: tuple[float, float] = (150.0, 600.0)
    arm_damping_n_s_per_m: tuple[float, float] = (5.0, 20.0)
    approach_speed_m_per_s: tuple[float, float] = (0.03, 0.08)
    press_force_n: tuple[float, float] = (2.0, 5.0)
    slide_speed_m_per_s: tuple[float, float] = (0.1, 0.3)
    sensitivity_spread_db: Annotated[float, Range(0.0, 30.0)] = 4.0
    trial_variability: Annotated[float, Range(0.0, 0.9)] = 0.05
    psychometric: Annotated[str, Choice(PSYCHOMETRIC_SHAPES)] = "normal"
    psychometric_width_db: Annotated[float, Range(0.01, 60.0)] = 4.0

    def __post_init__(self) -> None:
        _require_interval("panel.hand_mass_kg", self.hand_mass_kg, 0.01, 20.0)
        _require_interval("panel.arm_stiffness_n_per_m", self.arm_stiffness_n_per_m, 1.0, 1e5)
        _require_interval("panel.arm_damping_n_s_per_m", self.arm_damping_n_s_per_m, 0.0, 1e3)
        _require_interval("panel.approach_speed_m_per_s", self.approach_speed_m_per_s, 1e-4, 5)
        _require_interval("panel.press_force_n", self.press_force_n, 0.1, 1e3)
        _require_interval("panel.slide_speed_m_per_s", self.slide_speed_m_per_s, -5.0, 5.0)
        check_fields(self, "panel.")


@dataclasses.dataclass(frozen=True)
class Subject:
    """One synthetic subject."""

    index: int
    hand_mass_kg: float
    arm_stiffness_n_per_m: float
    arm_damping_n_s_per_m: float
    approach_speed_m_per_s: float
    press_force_n: float
    slide_speed_m_per_s: float
    sensitivity: float  # multiplies the panel's annoyance level (1: the median subject)


def sensitivity_of(z: float, spread_db: float) -> float:
    """A subject's sensitivity factor from its standard normal draw ``z``: 10^(z·σ/20),
    σ = ``spread_db`` (module docstring)."""
    return float(10 ** (z * spread_db / 20))


def draw_panel(cfg: PanelCfg, count: int, seed: int) -> list[Subject]:
    """Draw ``count`` subjects; subject i depends only on (seed, i)."""
    subjects = []
    for i in range(count):
        rng = np.random.default_rng([int(seed), 7, i])
        k_low, k_high = np.log(cfg.arm_stiffness_n_per_m)
        subjects.append(
            Subject(
                index=i,
                hand_mass_kg=float(rng.uniform(*cfg.hand_mass_kg)),
                arm_stiffness_n_per_m=float(np.exp(rng.uniform(k_low, k_high))),
                arm_damping_n_s_per_m=float(rng.uniform(*cfg.arm_damping_n_s_per_m)),
                approach_speed_m_per_s=float(rng.uniform(*cfg.approach_speed_m_per_s)),
                press_force_n=float(rng.uniform(*cfg.press_force_n)),
                slide_speed_m_per_s=float(rng.uniform(*cfg.slide_speed_m_per_s)),
                sensitivity=sensitivity_of(rng.standard_normal(), cfg.sensitivity_spread_db),
            )
        )
    return subjects
