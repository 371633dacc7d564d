"""The population model's parameters and the fit's parameter vector.

``PopulationParams`` is a population as ``population``'s module docstring defines it (the
log-tolerances' means μ_c and spreads σ_c across subjects, their correlation ρ, the
psychometric width w and the lapse rate λ); ``WidthPrior`` the log-normal prior on w for
designs whose reports cannot identify the slope. ``_Model`` says which parameters a fit has
and where they sit in its unconstrained vector theta; ``_unpack`` turns theta back into the
model's own units (``_Values``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Literal

import numpy as np

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import (
    Positive,
    Range,
    check_fields,
    require_finite,
    require_positive,
)

# |ρ| bound: the product grid still integrates it to 3e-9 (see population._joint)
_RHO_MAX = 0.995
LapseModel = Literal["symmetric", "guess_and_lapse", "none"]
_LAPSE_PARAMETERS = {"symmetric": 1, "guess_and_lapse": 2, "none": 0}


@dataclasses.dataclass(frozen=True, kw_only=True)
class PopulationParams:
    """The population model's parameters (see ``population``'s module docstring).

    Attributes:
      mu: per condition, the mean log-tolerance μ_c [ln(N/mm)]; one or two conditions.
      sigma: per condition, the log-tolerances' standard deviation σ_c across subjects
        [ln units], > 0.
      rho: correlation of a subject's two log-tolerances, in [−0.995, 0.995]; unused with
        one condition.
      width: the psychometric function's standard deviation w [ln stiffness], > 0.
      lapse: share λ of stimulus-independent responses, half of them reports, in [0, 1).
    """

    mu: tuple[float, ...]
    sigma: tuple[float, ...]
    rho: Annotated[float, Range(-_RHO_MAX, _RHO_MAX)] = 0.0
    width: Annotated[float, Positive()]
    lapse: Annotated[float, Range(0.0, 1.0)] = 0.0

    def __post_init__(self) -> None:
        if len(self.mu) not in (1, 2):
            raise ScenarioError(f"mu = {list(self.mu)!r}: must hold 1 or 2 values (conditions)")
        if len(self.sigma) != len(self.mu):
            raise ScenarioError(
                f"sigma = {list(self.sigma)!r}: must hold {len(self.mu)} values, one per mu"
            )
        for i, (m, s) in enumerate(zip(self.mu, self.sigma, strict=True)):
            require_finite(f"mu[{i}]", m)
            require_positive(f"sigma[{i}]", s)
        check_fields(self, "")
        if self.lapse == 1.0:
            raise ScenarioError("lapse = 1.0: must be in [0, 1)")

    @property
    def mean_n_per_mm(self) -> tuple[float, ...]:
        """Per condition, the mean tolerance exp(μ + σ²/2) [N/mm]."""
        return tuple(math.exp(m + s**2 / 2) for m, s in zip(self.mu, self.sigma, strict=True))

    @property
    def ratio(self) -> float:
        """mean_2 / mean_1, the ratio of the mean tolerances (NaN with one condition)."""
        means = self.mean_n_per_mm
        return means[1] / means[0] if len(means) == 2 else math.nan


@dataclasses.dataclass(frozen=True, kw_only=True)
class WidthPrior:
    """A weakly informative log-normal prior on the psychometric width w: ln w ~ N(ln
    median_ln, sd_log²), for designs whose reports cannot identify the slope.

    A method-of-limits series stops at its first report (ascending) or first silence
    (descending), so each subject's reports in a condition are a clean step: their
    likelihood grows without end as w → 0, and the slope is left to the prior. The
    default, median 0.25 with sd_log 0.5 (95 % of its mass in w = 0.094–0.67 ln units, a
    25 %–75 % rise of 1.3–9 dB of stiffness), spans the widths reported for stiffness and
    force judgements; its log density (constant dropped) is added to the log-likelihood
    for each fitted width.

    Attributes:
      median_ln: the prior's median of w [ln stiffness], > 0.
      sd_log: the standard deviation of ln w [ln units], > 0.
    """

    median_ln: Annotated[float, Positive()] = 0.25
    sd_log: Annotated[float, Positive()] = 0.5

    def __post_init__(self) -> None:
        check_fields(self, "width_prior.")

    def describe(self) -> str:
        """One line for ``PopulationFit.slope_prior``."""
        return f"log-normal on width: median {self.median_ln:g} ln units, sd of ln {self.sd_log:g}"


DEFAULT_WIDTH_PRIOR = WidthPrior()
NO_PRIOR = "none"


@dataclasses.dataclass(frozen=True)
class _Model:
    """Which parameters the fit has, and where they sit in theta:
    [μ (C), ln σ (C), atanh ρ (C = 2 only), ln w (1 or C), lapse parameters (0–2)]."""

    ncond: int
    width_per_condition: bool = False
    lapse: str = "symmetric"
    prior: WidthPrior | None = None

    @property
    def n_width(self) -> int:
        return self.ncond if self.width_per_condition else 1

    @property
    def width_start(self) -> int:
        return 2 * self.ncond + (1 if self.ncond == 2 else 0)

    @property
    def lapse_start(self) -> int:
        return self.width_start + self.n_width

    @property
    def n_lapse(self) -> int:
        return _LAPSE_PARAMETERS[self.lapse]

    @property
    def size(self) -> int:
        return self.lapse_start + self.n_lapse

    def width_index(self, condition: int) -> int:
        return self.width_start + (condition if self.width_per_condition else 0)


@dataclasses.dataclass(frozen=True)
class _Values:
    """theta in the model's own units."""

    mu: np.ndarray  # (C,) [ln(N/mm)]
    sigma: np.ndarray  # (C,) [ln units]
    rho: float
    widths: tuple[float, ...]  # (C,) [ln stiffness]
    floor: float  # P(report) far below the tolerance: λ/2 or γ
    ceiling_miss: float  # P(silence) far above it: λ/2 or λ
    gain: float  # 1 − floor − ceiling_miss
    lapse: np.ndarray  # the fitted lapse parameters, (0 to 2,)


def _unpack(theta: np.ndarray, model: _Model) -> _Values:
    c = model.ncond
    lapse = theta[model.lapse_start :]
    if model.lapse == "symmetric":
        floor = miss = float(lapse[0]) / 2
        gain = 1 - float(lapse[0])
    elif model.lapse == "guess_and_lapse":
        floor, miss = float(lapse[0]), float(lapse[1])
        gain = 1 - floor - miss
    else:
        floor = miss = 0.0
        gain = 1.0
    return _Values(
        mu=theta[:c],
        sigma=np.exp(theta[c : 2 * c]),
        rho=math.tanh(theta[2 * c]) if c == 2 else 0.0,
        widths=tuple(math.exp(theta[model.width_index(i)]) for i in range(c)),
        floor=floor,
        ceiling_miss=miss,
        gain=gain,
        lapse=lapse,
    )
