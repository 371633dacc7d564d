"""The passivity of a sampled virtual wall: the stiffness bounds of the literature and the
theory a Z-width figure draws (the exact boundary of its 1-DoF model beside them).

The model is the haptics literature's 1-DoF one: a mass m with viscous damping b whose
position is sampled every T, with quantum Δ, by a controller that renders a spring K
and a backward-difference damper B through a zero-order hold. Two questions are kept
apart, because they take different b:

- **Passivity of the device** (b = the device's own damping at the handle): the wall
  is then stable against any passive user. The bounds below are asymptotic
  (sufficient) conditions; each returns the largest K [N/m] it allows; all take and
  return numpy arrays and broadcast.

  - Colgate & Schenkel, "Passivity of a class of sampled-data systems: application to
    haptic interfaces", J. Robotic Systems 14(1), 1997 (and Colgate & Brown, "Factors
    affecting the Z-width of a haptic display", ICRA 1994): passive iff
    b > K·T/2 + |B|.
  - Abbott & Okamura, "Effects of position quantization and sampling rate on
    virtual-wall passivity", IEEE Trans. Robotics 21(5), 2005: with Coulomb friction
    and quantization, passive if K < min(2b/T, 2 f_c/Δ).
  - Diolaiti, Niemeyer, Barbagli & Salisbury, "Stability of haptic rendering:
    discretization, quantization, time delay, and Coulomb effects", IEEE Trans.
    Robotics 22(2), 2006: with d samples of delay, b > K·T·(1/2 + d).

- **Stability of the device coupled to one hand** (b = device + hand, and the hand's
  stiffness k_h to ground): the same bounds with the hand's damping added to b are a
  coupled-stability *estimate*; the exact answer for the linear model is
  :func:`mhi_mujoco.analysis.sampled_data.exact_kmax`, from the eigenvalues of the sampled-data
  closed loop with the plant discretised exactly.

Passivity is sufficient for stability against any passive user, not necessary: a wall
beyond the passivity bounds may still be stable with a given hand, so a simulated
boundary is expected to lie at or above the device-passivity line, and near the exact
boundary where the 1-DoF model describes the trial.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Annotated, Any

import numpy as np

from mhi_mujoco.analysis.sampled_data import exact_kmax_curve
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import (
    NonNegative,
    Positive,
    as_array,
    check_fields,
    require_non_negative,
    require_positive,
)


def colgate_schenkel_kmax(
    physical_damping_n_s_per_m: Any, virtual_damping_n_s_per_m: Any, period_s: Any
) -> np.ndarray:
    """The largest passive stiffness of a sampled spring-damper wall [N/m].

    Colgate & Schenkel (1997): the sampled wall K + B(1 − z⁻¹)/T behind a zero-order hold
    on a device of viscous damping b is passive if and only if

        b > K·T/2 + |B|,   so   K_max = 2(b − |B|)/T,

    and 0 where b ≤ |B| (no stiffness is passive). The condition follows from their
    frequency-domain theorem, b > (T/2)·Re{(1 − e^(−jωT)) H(e^(jωT))}/(1 − cos ωT) for
    0 ≤ ω ≤ π/T, with H the wall's pulse transfer function; Colgate & Brown (1994) name
    the range of passive (K, B) the Z-width.

    Args:
      physical_damping_n_s_per_m: b, the device's viscous damping at the handle [N·s/m].
      virtual_damping_n_s_per_m: B, the rendered damping [N·s/m] (its sign is ignored).
      period_s: T, the sampling period [s].

    Returns:
      K_max [N/m], broadcast over the arguments.
    """
    b = as_array("physical damping", physical_damping_n_s_per_m, ">= 0")
    damping = np.abs(as_array("virtual damping", virtual_damping_n_s_per_m, "finite"))
    period = as_array("period", period_s, "> 0")
    return np.maximum(2.0 * (b - damping) / period, 0.0)


def quantization_kmax(coulomb_friction_n: Any, quantum_m: Any) -> np.ndarray:
    """Abbott & Okamura's (2005) quantization bound K_max = 2 f_c/Δ [N/m].

    Within one quantum Δ the rendered force cannot follow the position, and the energy
    that creates, at most K·Δ²/2 per crossing, must be dissipated by the Coulomb
    friction f_c over that Δ. Infinite where Δ = 0 (no quantization).

    Args:
      coulomb_friction_n: f_c, the device's Coulomb friction [N].
      quantum_m: Δ, the position quantum [m].
    """
    friction = as_array("Coulomb friction", coulomb_friction_n, ">= 0")
    quantum = as_array("position quantum", quantum_m, ">= 0")
    safe = np.where(quantum > 0, quantum, 1.0)
    return np.where(quantum > 0, 2.0 * friction / safe, np.inf)


def abbott_okamura_kmax(
    physical_damping_n_s_per_m: Any,
    period_s: Any,
    coulomb_friction_n: Any,
    quantum_m: Any,
    virtual_damping_n_s_per_m: Any = 0.0,
) -> np.ndarray:
    """Abbott & Okamura's (2005) passive stiffness with quantization [N/m].

    A virtual wall on a device with viscous damping b and Coulomb friction f_c, sampled
    every T with position quantum Δ, is passive if

        K < min(2b/T, 2 f_c/Δ).

    They analyse a spring (B = 0). For B ≠ 0 the sampling term is taken as
    Colgate–Schenkel's 2(b − |B|)/T and the quantization term is left as it is: that
    combination is this module's, not the paper's.

    Args:
      physical_damping_n_s_per_m: b [N·s/m].
      period_s: T [s].
      coulomb_friction_n: f_c [N].
      quantum_m: Δ [m]; 0 for none.
      virtual_damping_n_s_per_m: B [N·s/m] (0: the paper's case).

    Returns:
      K_max [N/m], broadcast over the arguments.
    """
    sampling = colgate_schenkel_kmax(
        physical_damping_n_s_per_m, virtual_damping_n_s_per_m, period_s
    )
    return np.minimum(sampling, quantization_kmax(coulomb_friction_n, quantum_m))


def diolaiti_delay_kmax(
    physical_damping_n_s_per_m: Any,
    virtual_damping_n_s_per_m: Any,
    period_s: Any,
    delay_samples: Any,
    coulomb_friction_n: Any = None,
    quantum_m: Any = None,
) -> np.ndarray:
    """The passive stiffness with d samples of loop delay [N/m].

    Diolaiti et al. (2006, Sec. III-D) write the viscous condition with β = b/(K·T) and
    the delay τ_D = d in samples as β > 1/2 + τ_D: the delay adds in full to the
    zero-order hold's half sample. With the rendered damping's |B| added as in
    Colgate–Schenkel,

        b > K·T·(1/2 + d) + |B|,   so   K_max = (b − |B|)/(T·(1/2 + d)),

    0 where b ≤ |B|; for d = 0 it is :func:`colgate_schenkel_kmax`. With f_c and Δ given,
    K_max is also capped by Abbott & Okamura's quantization term 2 f_c/Δ, the line
    σ = f_c/(K·Δ) = 1/2 of Diolaiti et al.'s (β, σ) plane.

    Verification: the form β > 1/2 + τ_D (the paper's eq. 19, Sec. III-D, as cited by
    secondary sources) is unverified against the paper itself. Independently, Colgate &
    Schenkel's frequency-domain theorem applied to the delayed spring z^(−d)·K gives
    exactly b > K·T·(1/2 + d) for integer d: the factor is a Dirichlet kernel whose
    maximum, 2d + 1, lies at ω = 0. For a delayed damper, adding |B| is sufficient but
    not exact: for B > 0 and d ≥ 1 the exact passive K_max is larger (twice at d = 1,
    B = 0.4 b; see tests/test_zwidth.py). Whether the paper's Coulomb term changes with
    delay is unverified.

    Args:
      physical_damping_n_s_per_m: b [N·s/m].
      virtual_damping_n_s_per_m: B [N·s/m] (its sign is ignored).
      period_s: T, the sampling period the delay is counted in [s].
      delay_samples: d ≥ 0, the loop delay in samples of T (may be fractional).
      coulomb_friction_n: f_c [N], or None for no quantization term.
      quantum_m: Δ [m], or None for no quantization term.

    Returns:
      K_max [N/m], broadcast over the arguments.
    """
    b = as_array("physical damping", physical_damping_n_s_per_m, ">= 0")
    damping = np.abs(as_array("virtual damping", virtual_damping_n_s_per_m, "finite"))
    period = as_array("period", period_s, "> 0")
    delay = as_array("delay samples", delay_samples, ">= 0")
    kmax = np.maximum((b - damping) / (period * (0.5 + delay)), 0.0)
    if coulomb_friction_n is None or quantum_m is None:
        return kmax
    return np.minimum(kmax, quantization_kmax(coulomb_friction_n, quantum_m))


# --- the theory a figure draws -----------------------------------------------------------

DEVICE_PASSIVITY = "device passivity (Colgate–Schenkel, b = device)"
COUPLED_BOUND = "coupled stability bound (Colgate–Schenkel, b = device + hand)"
EXACT_BOUNDARY = "exact boundary (1-DoF, sampled-data eigenvalues)"


@dataclasses.dataclass(frozen=True, kw_only=True)
class ZwidthTheory:
    """The device, the hand and the rates the analytic curves are drawn for.

    The damping is given either as one b (``physical_damping_n_s_per_m``, the old form:
    the device's own damping is then b − ``hand_damping_n_s_per_m``) or by its parts
    (``device_damping_n_s_per_m`` and ``hand_damping_n_s_per_m``; b is their sum);
    giving all three requires b = device + hand. Read the resolved values from
    :attr:`coupled_damping_n_s_per_m` and :attr:`own_damping_n_s_per_m`.

    Attributes:
      physical_damping_n_s_per_m: b, device plus hand at the handle [N·s/m]; None: the
        sum of the parts.
      coulomb_friction_n: f_c, the arm's Coulomb friction at the handle [N].
      delay_samples: d, the loop delay in samples of ``delay_period_s`` (Diolaiti).
      haptic_period_s: TH [s] (Table 1: 1 ms).
      platform_period_s: TM [s] (Table 1: 10 ms).
      encoder_quantum_m: δH [m] (Table 1: 0.01 mm).
      odometry_quantum_m: δM [m] (1 mm).
      delay_period_s: the period d counts, and Diolaiti's T [s]; None for TH.
      device_damping_n_s_per_m: the device's own viscous damping at the handle
        [N·s/m]; None: b − the hand's.
      hand_damping_n_s_per_m: the hand's damping B_h [N·s/m].
      hand_stiffness_n_per_m: the hand's stiffness k_h to ground [N/m] (the exact
        boundary only: the bounds ignore it).
      mass_kg: the mass m moving with the handle along the wall's normal [kg]; None:
        no exact boundary is drawn.
    """

    physical_damping_n_s_per_m: float | None = None
    coulomb_friction_n: Annotated[float, NonNegative()] = 0.0
    delay_samples: Annotated[float, NonNegative()] = 0.0
    haptic_period_s: Annotated[float, Positive()] = 0.001
    platform_period_s: Annotated[float, Positive()] = 0.01
    encoder_quantum_m: Annotated[float, NonNegative()] = 1e-5
    odometry_quantum_m: Annotated[float, NonNegative()] = 1e-3
    delay_period_s: float | None = None
    device_damping_n_s_per_m: float | None = None
    hand_damping_n_s_per_m: Annotated[float, NonNegative()] = 0.0
    hand_stiffness_n_per_m: Annotated[float, NonNegative()] = 0.0
    mass_kg: float | None = None

    def __post_init__(self) -> None:
        total, own = self.physical_damping_n_s_per_m, self.device_damping_n_s_per_m
        if total is None and own is None:
            raise ScenarioError(
                "ZwidthTheory: give physical_damping_n_s_per_m (device + hand) or "
                "device_damping_n_s_per_m (the device's own)"
            )
        if total is not None:
            require_non_negative("physical_damping_n_s_per_m", total)
        if own is not None:
            require_non_negative("device_damping_n_s_per_m", own)
        check_fields(self, "")
        hand = self.hand_damping_n_s_per_m
        if total is not None and own is None and hand > total:
            raise ScenarioError(
                f"hand_damping_n_s_per_m = {hand!r}: must not exceed "
                f"physical_damping_n_s_per_m = {total!r} (device + hand)"
            )
        if (
            total is not None
            and own is not None
            and not math.isclose(total, own + hand, rel_tol=1e-9, abs_tol=1e-12)
        ):
            raise ScenarioError(
                f"physical_damping_n_s_per_m = {total!r}: must be device_damping_n_s_per_m "
                f"+ hand_damping_n_s_per_m = {own + hand!r} (or leave it out)"
            )
        if self.delay_period_s is not None:
            require_positive("delay_period_s", self.delay_period_s)
        if self.mass_kg is not None:
            require_positive("mass_kg", self.mass_kg)

    @property
    def coupled_damping_n_s_per_m(self) -> float:
        """b of the coupled question: the device's own damping plus the hand's [N·s/m]."""
        if self.physical_damping_n_s_per_m is not None:
            return self.physical_damping_n_s_per_m
        assert self.device_damping_n_s_per_m is not None  # one of the two (__post_init__)
        return float(self.device_damping_n_s_per_m) + self.hand_damping_n_s_per_m

    @property
    def own_damping_n_s_per_m(self) -> float:
        """b of the device-passivity question: the device's own damping [N·s/m]."""
        if self.device_damping_n_s_per_m is not None:
            return self.device_damping_n_s_per_m
        assert self.physical_damping_n_s_per_m is not None  # one of the two (__post_init__)
        return float(self.physical_damping_n_s_per_m) - self.hand_damping_n_s_per_m

    @classmethod
    def for_rates(cls, timing: Any, sensing: Any, **device: Any) -> ZwidthTheory:
        """The theory for a scenario's ``TimingCfg`` and ``SensingCfg``.

        Args:
          timing: its ``timing`` (TH, TM).
          sensing: its ``sensing`` (δH, δM).
          **device: the other fields (``device_damping_n_s_per_m``,
            ``hand_damping_n_s_per_m``, ``coulomb_friction_n``, ``mass_kg``, ...).
        """
        return cls(
            haptic_period_s=timing.haptic_period_s,
            platform_period_s=timing.platform_period_s,
            encoder_quantum_m=sensing.encoder_quantum_m,
            odometry_quantum_m=sensing.odometry_quantum_m,
            **device,
        )

    def _delay_name(self) -> str:
        period = self.delay_period_s
        if period is None or math.isclose(period, self.haptic_period_s):
            return "TH"
        if math.isclose(period, self.platform_period_s):
            return "TM"
        return f"{period * 1e3:g} ms"

    def exact(self, virtual_damping_n_s_per_m: Any) -> np.ndarray:
        """:func:`exact_kmax` [N/m] over B [N·s/m] for this device and hand: m, b =
        device + hand, k_h, T = TH, no delay. Requires ``mass_kg``."""
        if self.mass_kg is None:
            raise ScenarioError("ZwidthTheory.exact: mass_kg is None; give the mass [kg]")
        return exact_kmax_curve(
            self.mass_kg,
            self.coupled_damping_n_s_per_m,
            self.haptic_period_s,
            hand_stiffness_n_per_m=self.hand_stiffness_n_per_m,
            virtual_damping_n_s_per_m=virtual_damping_n_s_per_m,
        )

    def curves(self, virtual_damping_n_s_per_m: Any) -> dict[str, np.ndarray]:
        """Each curve's K_max [N/m] over the rendered damping B [N·s/m], by label.

        - ``DEVICE_PASSIVITY``: Colgate–Schenkel with the device's own b at TH (the
          wall is then stable with any passive hand);
        - ``COUPLED_BOUND``: the same with b = device + hand, an estimate for this hand;
        - ``EXACT_BOUNDARY``: :meth:`exact` (only when ``mass_kg`` is given);
        - Abbott–Okamura at (TH, δH) and at (TM, δM), Colgate–Schenkel at TM and
          Diolaiti with the scenario's delay at T = ``delay_period_s``, each with
          b = device + hand, as the labels say.

        Each sensor is paired with its own period: the arm's encoders (TH, δH) and the
        platform's odometry (TM, δM), the latter as if the odometry were the wall's
        only position sensor (it enters x̂E directly; the platform's own dynamics are
        not in these 1-DoF bounds).
        """
        damping = np.asarray(virtual_damping_n_s_per_m, dtype=float)
        own, b = self.own_damping_n_s_per_m, self.coupled_damping_n_s_per_m
        friction = self.coulomb_friction_n
        th, tm = self.haptic_period_s, self.platform_period_s
        delay_period, d = self.delay_period_s or th, self.delay_samples
        name = self._delay_name()
        curves = {
            DEVICE_PASSIVITY: colgate_schenkel_kmax(own, damping, th),
            COUPLED_BOUND: colgate_schenkel_kmax(b, damping, th),
        }
        if self.mass_kg is not None:
            curves[EXACT_BOUNDARY] = self.exact(damping)
        delay = f"delay d = {d:g} × {name}" if d > 0 else "d = 0: no delay in this scenario"
        curves |= {
            "Abbott–Okamura, TH and δH (b = device + hand)": abbott_okamura_kmax(
                b, th, friction, self.encoder_quantum_m, damping
            ),
            "Abbott–Okamura, TM and δM (b = device + hand)": abbott_okamura_kmax(
                b, tm, friction, self.odometry_quantum_m, damping
            ),
            "Colgate–Schenkel, T = TM (b = device + hand)": colgate_schenkel_kmax(b, damping, tm),
            f"Diolaiti, T = {name}, {delay} (b = device + hand)": diolaiti_delay_kmax(
                b, damping, delay_period, d
            ),
        }
        return curves
