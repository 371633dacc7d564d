"""The exact sampled-data boundary of the haptics literature's 1-DoF wall model.

    m ẍ = −b ẋ − k_h x + F(t),   F(t) = F_i on [iT, (i+1)T) (zero-order hold),
    F_i = −K x_{i−d} − B (x_{i−d} − x_{i−d−1})/T.

The state z_i = [x_i, v_i, x_{i−1}, …, x_{i−d−1}], (3 + d,), evolves as z_{i+1} = M z_i
with M exact: the plant's [x, v] over one period by the matrix exponential (Φ, Γ), the
rest a shift register of past samples. The loop is stable iff the spectral radius of M
is below 1; :func:`exact_kmax` is the stiffness at which it reaches 1. For m = 0.6 kg,
T = 1 ms and no hand spring or delay it is 2b/T to 0.3 % (about b·T/6m above it): the
zero-order hold's half-sample delay against the damping. This boundary of the model is
studied by Gil, Avello, Rubio & Flórez, "Stability analysis of a 1 DOF haptic interface
using the Routh–Hurwitz criterion", IEEE Trans. Control Systems Technology 12(4), 2004,
and, with delay, by Hulin, Albu-Schäffer & Hirzinger, "Passivity and stability
boundaries for haptic systems with time delay", IEEE Trans. Control Systems Technology,
2014. tests/test_zwidth.py checks it against the roots of the characteristic polynomial
of the plant's pulse transfer function (scipy.signal.cont2discrete), to 1e-6.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.core.validation import as_array

# The scan of exact_kmax: from _SCAN_FLOOR to _SCAN_CAP times the loop's stiffness scale
# m/T² + (b + |B|)/T + k_h, in steps of _SCAN_STEP (an unstable window narrower than 5 %
# in K between two scanned values could be missed).
_SCAN_FLOOR = 1e-6
_SCAN_CAP = 1e4
_SCAN_STEP = 1.05


def zero_order_hold(a: np.ndarray, b: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact discretisation of ẋ = A x + B u with u held over each period: Φ = e^(AT)
    and Γ = ∫₀ᵀ e^(As) ds B, from Van Loan's block exponential expm([[A, B], [0, 0]]·T).

    Args:
      a: A, (n, n).
      b: B, (n, p).
      period_s: T [s].

    Returns:
      Φ (n, n) and Γ (n, p).
    """
    n, p = a.shape[0], b.shape[1]
    block = np.zeros((n + p, n + p))
    block[:n, :n], block[:n, n:] = a, b
    exp = scipy.linalg.expm(block * period_s)
    return exp[:n, :n], exp[:n, n:]


def _plant_zoh(mass: float, damping: float, hand_stiffness: float, period: float):
    """Φ (2, 2) and Γ (2,) of x_{i+1} = Φ x_i + Γ F_i for the state [x, v] of the mass."""
    a = np.array([[0.0, 1.0], [-hand_stiffness / mass, -damping / mass]])
    phi, gamma = zero_order_hold(a, np.array([[0.0], [1.0 / mass]]), period)
    return phi, gamma[:, 0]


def _loop(mass, damping, period, hand_stiffness, delay, virtual_damping):
    """(M₀, u, w): the closed loop M(K) = M₀ + K·u wᵀ, each (3 + d, 3 + d) or (3 + d,)."""
    mass = float(as_array("mass", mass, "> 0"))
    damping = float(as_array("physical damping", damping, ">= 0"))
    period = float(as_array("period", period, "> 0"))
    hand_stiffness = float(as_array("hand stiffness", hand_stiffness, ">= 0"))
    virtual = float(as_array("virtual damping", virtual_damping, "finite"))
    if isinstance(delay, bool) or not float(delay).is_integer() or delay < 0:
        raise ScenarioError(f"delay samples = {delay!r}: must be an integer >= 0")
    d = int(delay)
    n = 3 + d
    phi, gamma = _plant_zoh(mass, damping, hand_stiffness, period)

    def slot(j: int) -> int:  # where x_{i−j} sits in z_i
        return 0 if j == 0 else j + 1

    base = np.zeros((n, n))
    base[:2, :2] = phi
    base[:2, slot(d)] -= gamma * virtual / period
    base[:2, slot(d + 1)] += gamma * virtual / period
    base[2, 0] = 1.0  # x_i becomes x_{(i+1)−1}
    for j in range(2, d + 2):
        base[j + 1, slot(j - 1)] = 1.0
    u = np.zeros(n)
    u[:2] = gamma
    w = np.zeros(n)
    w[slot(d)] = -1.0
    return base, u, w


def closed_loop_matrix(
    mass_kg: float,
    damping_n_s_per_m: float,
    period_s: float,
    stiffness_n_per_m: Any,
    *,
    hand_stiffness_n_per_m: float = 0.0,
    delay_samples: int = 0,
    virtual_damping_n_s_per_m: float = 0.0,
) -> np.ndarray:
    """The exact discrete-time closed loop z_{i+1} = M z_i of the sampled 1-DoF wall.

    The plant m ẍ = −b ẋ − k_h x + F is discretised exactly under the zero-order hold
    (the matrix exponential); the controller renders
    F_i = −K x_{i−d} − B (x_{i−d} − x_{i−d−1})/T; the state is
    z_i = [x_i, v_i, x_{i−1}, …, x_{i−d−1}].

    Args:
      mass_kg: m [kg].
      damping_n_s_per_m: b, the physical damping (device plus hand) [N·s/m].
      period_s: T, the sampling period [s].
      stiffness_n_per_m: K [N/m]; an array gives a stack of matrices.
      hand_stiffness_n_per_m: k_h, the hand's spring to ground [N/m].
      delay_samples: d, whole samples between the sample and the force it sets.
      virtual_damping_n_s_per_m: B [N·s/m].

    Returns:
      M, (*K.shape, 3 + d, 3 + d).
    """
    base, u, w = _loop(
        mass_kg, damping_n_s_per_m, period_s, hand_stiffness_n_per_m, delay_samples,
        virtual_damping_n_s_per_m,
    )  # fmt: skip
    stiffness = as_array("stiffness", stiffness_n_per_m, "finite")
    return base + stiffness[..., None, None] * np.outer(u, w)


def _eigenvalues(mass, damping, period, stiffness, hand, delay, virtual) -> np.ndarray:
    """The eigenvalues of :func:`closed_loop_matrix`, (*K.shape, 3 + d)."""
    matrix = closed_loop_matrix(
        mass, damping, period, stiffness, hand_stiffness_n_per_m=hand, delay_samples=delay,
        virtual_damping_n_s_per_m=virtual,
    )  # fmt: skip
    return np.linalg.eigvals(matrix)


def _dominant(eigenvalues: np.ndarray) -> np.ndarray:
    """The eigenvalue of largest modulus along the last axis, (...,)."""
    index = np.argmax(np.abs(eigenvalues), axis=-1)
    return np.take_along_axis(eigenvalues, index[..., None], axis=-1)[..., 0]


def spectral_radius(
    mass_kg: float,
    damping_n_s_per_m: float,
    period_s: float,
    stiffness_n_per_m: Any,
    *,
    hand_stiffness_n_per_m: float = 0.0,
    delay_samples: int = 0,
    virtual_damping_n_s_per_m: float = 0.0,
) -> np.ndarray:
    """ρ(M), the largest eigenvalue modulus of :func:`closed_loop_matrix` (same
    arguments): the loop is asymptotically stable iff ρ < 1. Shape of K."""
    eigenvalues = _eigenvalues(
        mass_kg, damping_n_s_per_m, period_s, stiffness_n_per_m, hand_stiffness_n_per_m,
        delay_samples, virtual_damping_n_s_per_m,
    )  # fmt: skip
    return np.abs(eigenvalues).max(axis=-1)


def growth_rate_per_s(
    mass_kg: float,
    damping_n_s_per_m: float,
    period_s: float,
    stiffness_n_per_m: Any,
    *,
    hand_stiffness_n_per_m: float = 0.0,
    delay_samples: int = 0,
    virtual_damping_n_s_per_m: float = 0.0,
) -> np.ndarray:
    """ln ρ(M)/T [1/s]: the envelope growth rate of the least-damped mode (negative: it
    decays, as e^(rate·t)). Arguments as :func:`closed_loop_matrix`; shape of K."""
    radius = spectral_radius(
        mass_kg, damping_n_s_per_m, period_s, stiffness_n_per_m,
        hand_stiffness_n_per_m=hand_stiffness_n_per_m, delay_samples=delay_samples,
        virtual_damping_n_s_per_m=virtual_damping_n_s_per_m,
    )  # fmt: skip
    with np.errstate(divide="ignore"):  # ρ = 0 (a deadbeat loop): −inf, decays at once
        return np.log(radius) / float(period_s)


def mode_frequency_hz(
    mass_kg: float,
    damping_n_s_per_m: float,
    period_s: float,
    stiffness_n_per_m: Any,
    *,
    hand_stiffness_n_per_m: float = 0.0,
    delay_samples: int = 0,
    virtual_damping_n_s_per_m: float = 0.0,
) -> np.ndarray:
    """|arg λ|/(2πT) [Hz] of the dominant eigenvalue λ (the least-damped mode): 0 for a
    real positive λ, 1/(2T) (Nyquist) for a real negative one. Arguments as
    :func:`closed_loop_matrix`; shape of K."""
    eigenvalues = _eigenvalues(
        mass_kg, damping_n_s_per_m, period_s, stiffness_n_per_m, hand_stiffness_n_per_m,
        delay_samples, virtual_damping_n_s_per_m,
    )  # fmt: skip
    return np.abs(np.angle(_dominant(eigenvalues))) / (2 * np.pi * float(period_s))


def exact_kmax(
    mass_kg: float,
    damping_n_s_per_m: float,
    period_s: float,
    *,
    hand_stiffness_n_per_m: float = 0.0,
    delay_samples: int = 0,
    virtual_damping_n_s_per_m: float = 0.0,
) -> float:
    """The exact stability boundary of the sampled 1-DoF wall [N/m].

    The smallest K > 0 at which the spectral radius of :func:`closed_loop_matrix`
    reaches 1: a geometric scan up from 1e-6 × s to the cap 1e4 × s, with
    s = m/T² + (b + |B|)/T + k_h the loop's stiffness scale, in 5 % steps, then Brent's
    method on ρ(K) − 1 in the first bracket (to 1e-10 relative).

    For small b·T/m and d = 0 it tends to 2(b + B)/T: to first order in T the hold
    lags K by half a sample (damping −K·T/2) and the backward difference adds B, so
    b + B > K·T/2. Unlike passivity (b > K·T/2 + |B|), virtual damping widens the
    coupled boundary; with d samples of delay K's lag grows to (1/2 + d)·T.

    Args:
      mass_kg: m [kg].
      damping_n_s_per_m: b, device plus hand [N·s/m].
      period_s: T [s].
      hand_stiffness_n_per_m: k_h [N/m].
      delay_samples: d ≥ 0, an integer.
      virtual_damping_n_s_per_m: B [N·s/m].

    Returns:
      K_max [N/m]; 0.0 where the loop is already unstable at the scan's floor (e.g.
      b = 0, or B beyond what the mass allows); inf where it is stable up to the cap.
    """
    base, u, w = _loop(
        mass_kg, damping_n_s_per_m, period_s, hand_stiffness_n_per_m, delay_samples,
        virtual_damping_n_s_per_m,
    )  # fmt: skip
    rank_one = np.outer(u, w)
    scale = (
        mass_kg / period_s**2
        + (damping_n_s_per_m + abs(virtual_damping_n_s_per_m)) / period_s
        + hand_stiffness_n_per_m
    )
    count = math.ceil(math.log(_SCAN_CAP / _SCAN_FLOOR) / math.log(_SCAN_STEP)) + 1
    grid = np.geomspace(_SCAN_FLOOR * scale, _SCAN_CAP * scale, count)
    radius = np.abs(np.linalg.eigvals(base + grid[:, None, None] * rank_one)).max(axis=-1)
    unstable = np.flatnonzero(radius >= 1.0)
    if not unstable.size:
        return math.inf
    first = int(unstable[0])
    if first == 0:
        return 0.0

    def excess(stiffness: float) -> float:
        return float(np.abs(np.linalg.eigvals(base + stiffness * rank_one)).max()) - 1.0

    return float(scipy.optimize.brentq(excess, grid[first - 1], grid[first], rtol=1e-10))


def exact_kmax_curve(
    mass_kg: float,
    damping_n_s_per_m: Any,
    period_s: float,
    *,
    hand_stiffness_n_per_m: float = 0.0,
    delay_samples: int = 0,
    virtual_damping_n_s_per_m: Any = 0.0,
) -> np.ndarray:
    """:func:`exact_kmax` [N/m] over arrays of b and B [N·s/m], broadcast together (one
    boundary per element: a few milliseconds each)."""
    damping, virtual = np.broadcast_arrays(
        as_array("physical damping", damping_n_s_per_m, ">= 0"),
        as_array("virtual damping", virtual_damping_n_s_per_m, "finite"),
    )
    out = np.empty(damping.shape)
    for index in np.ndindex(damping.shape):
        out[index] = exact_kmax(
            mass_kg, float(damping[index]), period_s,
            hand_stiffness_n_per_m=hand_stiffness_n_per_m, delay_samples=delay_samples,
            virtual_damping_n_s_per_m=float(virtual[index]),
        )  # fmt: skip
    return out
