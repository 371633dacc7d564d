import csv
import dataclasses
import math

import mujoco
import numpy as np
import pytest
import scipy.signal

from mhi_mujoco import load_scenario
from mhi_mujoco.analysis.boundary_fit import logistic_boundary, wilson_interval
from mhi_mujoco.analysis.passivity import (
    COUPLED_BOUND,
    DEVICE_PASSIVITY,
    EXACT_BOUNDARY,
    ZwidthTheory,
    abbott_okamura_kmax,
    colgate_schenkel_kmax,
    diolaiti_delay_kmax,
    quantization_kmax,
)
from mhi_mujoco.analysis.sampled_data import (
    closed_loop_matrix,
    exact_kmax,
    exact_kmax_curve,
    growth_rate_per_s,
    mode_frequency_hz,
    spectral_radius,
)
from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.physics.model import MhiLayout, scenario_model
from mhi_mujoco.sensing.sensors import SensingCfg
from mhi_mujoco.sensing.timing import TimingCfg
from mhi_mujoco.studies.zwidth.analysis import (
    boundary_csv,
    format_boundary,
    points_csv,
    points_of,
    zwidth_boundary,
    zwidth_points,
)
from mhi_mujoco.studies.zwidth.figure import zwidth_figure
from mhi_mujoco.studies.zwidth.sweep import (
    effective_mass_kg,
    exact_boundary_for,
    format_zwidth,
    theory_for,
)

K_KEY, B_KEY = "wall.stiffness_n_per_mm", "wall.damping_n_s_per_mm"


# --- the analytic bounds -------------------------------------------------------------


def test_colgate_schenkel_by_hand():
    # b = 10 N·s/m, T = 1 ms, B = 0: K_max = 2·10/0.001 = 20 000 N/m.
    assert float(colgate_schenkel_kmax(10.0, 0.0, 1e-3)) == pytest.approx(20_000.0, rel=1e-12)
    # B = ±4: 2·(10 − 4)/0.001 = 12 000 N/m, whatever B's sign.
    assert float(colgate_schenkel_kmax(10.0, 4.0, 1e-3)) == pytest.approx(12_000.0, rel=1e-12)
    assert float(colgate_schenkel_kmax(10.0, -4.0, 1e-3)) == pytest.approx(12_000.0, rel=1e-12)
    # At T = 10 ms a tenth of that.
    assert float(colgate_schenkel_kmax(10.0, 0.0, 1e-2)) == pytest.approx(2_000.0, rel=1e-12)


@pytest.mark.parametrize("virtual_damping", [10.0, 12.0, 1e3])
def test_colgate_schenkel_is_zero_where_the_virtual_damping_reaches_the_physical(
    virtual_damping,
):
    assert float(colgate_schenkel_kmax(10.0, virtual_damping, 1e-3)) == 0.0


def test_bounds_broadcast_over_arrays():
    damping = np.array([0.0, 2.0, 5.0, 20.0])  # (4,)
    period = np.array([[1e-3], [1e-2]])  # (2, 1)
    k = colgate_schenkel_kmax(10.0, damping, period)
    assert k.shape == (2, 4)
    expected = np.maximum(2 * (10.0 - damping) / period, 0.0)  # the formula, by hand
    np.testing.assert_allclose(k, expected, rtol=1e-12)
    assert diolaiti_delay_kmax(10.0, damping, 1e-3, np.array([[0.0], [1.0]])).shape == (2, 4)


def test_abbott_okamura_picks_quantization_when_friction_is_small():
    # 2 f_c/Δ = 2·0.05/1e-5 = 10 000 N/m, below 2b/T = 20 000 N/m.
    k = abbott_okamura_kmax(10.0, 1e-3, 0.05, 1e-5)
    assert float(k) == pytest.approx(10_000.0, rel=1e-12)
    assert float(quantization_kmax(0.05, 1e-5)) == pytest.approx(10_000.0, rel=1e-12)


def test_abbott_okamura_picks_sampling_when_friction_is_large():
    # 2 f_c/Δ = 2·1/1e-5 = 200 000 N/m, above 2b/T = 20 000 N/m.
    assert float(abbott_okamura_kmax(10.0, 1e-3, 1.0, 1e-5)) == pytest.approx(20_000.0, rel=1e-12)


def test_abbott_okamura_without_quantization_is_colgate_schenkel():
    assert float(quantization_kmax(0.05, 0.0)) == np.inf
    assert float(abbott_okamura_kmax(10.0, 1e-3, 0.05, 0.0, 4.0)) == pytest.approx(12_000.0)


def test_abbott_okamura_with_the_odometry_quantum():
    # δM = 1 mm, f_c = 0.1 N: 2·0.1/0.001 = 200 N/m = 0.2 N/mm, far below 2b/TM = 2000 N/m.
    assert float(abbott_okamura_kmax(10.0, 1e-2, 0.1, 1e-3)) == pytest.approx(200.0, rel=1e-12)


def test_diolaiti_by_hand():
    # b = 10, T = 1 ms: d = 1 → 10/(0.001·1.5) = 6666.7 N/m; d = 2 → 10/0.0025 = 4000.
    assert float(diolaiti_delay_kmax(10.0, 0.0, 1e-3, 1)) == pytest.approx(20_000 / 3, rel=1e-12)
    assert float(diolaiti_delay_kmax(10.0, 0.0, 1e-3, 2)) == pytest.approx(4_000.0, rel=1e-12)
    # |B| = 4, d = 1: 6/(0.0015) = 4000 N/m.
    assert float(diolaiti_delay_kmax(10.0, -4.0, 1e-3, 1)) == pytest.approx(4_000.0, rel=1e-12)
    # With Coulomb friction the quantization cap: min(6666.7, 2·0.01/1e-5 = 2000).
    assert float(diolaiti_delay_kmax(10.0, 0.0, 1e-3, 1, 0.01, 1e-5)) == pytest.approx(2_000.0)
    assert float(diolaiti_delay_kmax(10.0, 12.0, 1e-3, 1)) == 0.0


def test_diolaiti_without_delay_is_colgate_schenkel():
    damping = np.linspace(-12.0, 12.0, 25)
    np.testing.assert_allclose(
        diolaiti_delay_kmax(10.0, damping, 1e-3, 0.0),
        colgate_schenkel_kmax(10.0, damping, 1e-3),
        rtol=1e-12,
    )


def _colgate_theorem_kmax(b: float, damping: float, period: float, delay: int) -> float:
    """The largest K meeting Colgate & Schenkel's theorem, on a frequency grid, for the
    delayed wall H(z) = z^(−d)·(K + B(1 − z⁻¹)/T): the passivity reference.

    The condition b > (T/2)·Re{(1 − e^(−jθ)) H(e^(jθ))}/(1 − cos θ), 0 < θ ≤ π, is
    b > K·p(θ) + q(θ); so K_max = min over θ with p > 0 of (b − q)/p."""
    theta = np.linspace(1e-3, np.pi, 200_001)  # θ = ωT; θ → 0 is approached, not reached
    back = 1 - np.exp(-1j * theta)  # (1 − z⁻¹) on the unit circle
    delay_z = np.exp(-1j * delay * theta)
    scale = (period / 2) / (1 - np.cos(theta))
    p = scale * np.real(back * delay_z)
    q = scale * np.real(back * delay_z * back * damping / period)
    positive = p > 0
    return float(np.min((b - q[positive]) / p[positive]))


@pytest.mark.parametrize("delay", [0, 1, 2, 3])
@pytest.mark.parametrize("damping", [-4.0, 0.0, 4.0])
def test_delay_bound_against_colgate_schenkels_theorem(delay, damping):
    closed = float(diolaiti_delay_kmax(10.0, damping, 1e-3, delay))
    exact = _colgate_theorem_kmax(10.0, damping, 1e-3, delay)
    # The grid starts at θ = 1e-3, where the delayed spring's factor falls short of its
    # limit 2d + 1 by O(d³·θ²) ≈ 3e-5 relative: 1e-4 covers it.
    if delay == 0 or damping <= 0:
        assert closed == pytest.approx(exact, rel=1e-4)  # exact: the bound is the theorem's
    else:
        # A delayed damper's worst frequency is not the spring's: adding |B| is
        # sufficient (closed below exact), not necessary.
        assert closed < exact * (1 - 1e-3)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: colgate_schenkel_kmax(10.0, 0.0, 0.0), "period = 0.0"),
        (lambda: colgate_schenkel_kmax(-1.0, 0.0, 1e-3), "physical damping = -1.0"),
        (lambda: colgate_schenkel_kmax(10.0, np.nan, 1e-3), "virtual damping"),
        (lambda: quantization_kmax(-0.1, 1e-5), "Coulomb friction = -0.1"),
        (lambda: diolaiti_delay_kmax(10.0, 0.0, 1e-3, -1), "delay samples = -1.0"),
        (lambda: colgate_schenkel_kmax(10.0, 0.0, [1e-3, -1e-3]), "period = -0.001"),
    ],
)
def test_bounds_reject_invalid_arguments(call, match):
    with pytest.raises(ScenarioError, match=match):
        call()


# --- the exact sampled-data boundary -------------------------------------------------

MASS, PERIOD = 0.6, 1e-3  # kg, s: the handle's mass and TH


def _polynomial_radius(num, den, period, stiffness, delay, damping) -> float:
    """The spectral radius from the characteristic polynomial, the reference: the plant's
    pulse transfer function G(z) = N/D closed by z^(−d)·(K + B(1 − z⁻¹)/T):
    z^(d+1)·D(z) + ((K + B/T)·z − B/T)·N(z) = 0."""
    shifted = np.polymul(np.r_[1.0, np.zeros(delay + 1)], den)
    loop = np.polymul([stiffness + damping / period, -damping / period], num)
    return float(np.abs(np.roots(np.polyadd(shifted, loop))).max())


def _polynomial_kmax(m, b, period, hand, delay, damping) -> float:
    """The reference's own boundary, G(z) from scipy's zero-order-hold discretisation of
    1/(m s² + b s + k_h): the first unstable K of a scan from 1 N/m, then bisection in
    log K."""
    num, den, _ = scipy.signal.cont2discrete(([1.0], [m, b, hand]), period, method="zoh")
    num, den = np.ravel(num), np.ravel(den)

    def unstable(k: float) -> bool:
        return _polynomial_radius(num, den, period, k, delay, damping) >= 1

    grid = np.geomspace(1.0, 1e8, 1500)
    first = next(i for i, k in enumerate(grid) if unstable(k))
    low, high = grid[first - 1], grid[first]
    for _ in range(50):
        mid = math.sqrt(low * high)
        low, high = (low, mid) if unstable(mid) else (mid, high)
    return math.sqrt(low * high)


@pytest.mark.slow
@pytest.mark.parametrize("damping", [0.0, 3.0])
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("hand", [0.0, 300.0])
@pytest.mark.parametrize("b", [1.0, 4.0, 10.0])
def test_exact_kmax_matches_the_characteristic_polynomial(b, hand, delay, damping):
    exact = exact_kmax(
        MASS, b, PERIOD, hand_stiffness_n_per_m=hand, delay_samples=delay,
        virtual_damping_n_s_per_m=damping,
    )  # fmt: skip
    reference = _polynomial_kmax(MASS, b, PERIOD, hand, delay, damping)
    # Two exact computations (state matrix by expm and eigenvalues; pulse transfer
    # function and polynomial roots): they differ by root-finding tolerances, ~1e-9
    # here; 1e-6 still catches a hold or a delay counted one sample off (≥ 30 %).
    assert exact == pytest.approx(reference, rel=1e-6)


@pytest.mark.parametrize("b_t_over_m", [1e-4, 1e-3, 1e-2])
@pytest.mark.parametrize("share", [0.0, 0.5])
def test_exact_kmax_tends_to_2_b_plus_damping_over_t(b_t_over_m, share):
    # The first-order limit for small b·T/m: b + B > K·T/2. The exact boundary departs
    # from it by O((b + B)·T/m) (b·T/6m for B = 0): bounded here by (b + B)·T/m.
    b = b_t_over_m * MASS / PERIOD
    damping = share * b
    limit = 2 * (b + damping) / PERIOD
    exact = exact_kmax(MASS, b, PERIOD, virtual_damping_n_s_per_m=damping)
    assert exact == pytest.approx(limit, rel=(b + damping) * PERIOD / MASS)


def test_the_issues_example_is_close_to_2b_over_t():
    # m = 0.6 kg, T = 1 ms, b = 4.06 N·s/m: 2b/T = 8.12 N/mm; exact 8.129 N/mm, 0.11 %
    # above (b·T/6m = 0.11 %): within 0.2 %.
    assert exact_kmax(MASS, 4.06, PERIOD) == pytest.approx(8120.0, rel=2e-3)


@pytest.mark.parametrize(("hand", "delay"), [(0.0, 0), (300.0, 0), (300.0, 1)])
def test_the_growth_rate_changes_sign_at_exact_kmax(hand, delay):
    kwargs = {"hand_stiffness_n_per_m": hand, "delay_samples": delay}
    k = exact_kmax(MASS, 4.0, PERIOD, **kwargs)
    below, above = growth_rate_per_s(MASS, 4.0, PERIOD, [k * 0.999, k * 1.001], **kwargs)
    assert below < 0 < above
    assert float(spectral_radius(MASS, 4.0, PERIOD, k, **kwargs)) == pytest.approx(1.0, abs=1e-9)


def test_growth_rate_and_frequency_of_a_soft_wall_match_the_continuous_model():
    # Well inside the boundary the loop is m ẍ + (b − K·T/2) ẋ + K x = 0 to first order:
    # envelope −(b − K·T/2)/2m, frequency √(K/m)/2π. The neglected terms are O((ωT)²),
    # ωT = 0.08 here: 1 %.
    k, b = 4000.0, 4.06
    rate = float(growth_rate_per_s(MASS, b, PERIOD, k))
    frequency = float(mode_frequency_hz(MASS, b, PERIOD, k))
    assert rate == pytest.approx(-(b - k * PERIOD / 2) / (2 * MASS), rel=1e-2)
    assert frequency == pytest.approx(math.sqrt(k / MASS) / (2 * math.pi), rel=1e-2)


def test_an_undamped_mass_is_unstable_at_any_stiffness():
    # b = 0: the hold's negative damping −K·T/2 has nothing to beat.
    assert exact_kmax(MASS, 0.0, PERIOD) == 0.0
    # A free mass at K = 0 keeps its position: an eigenvalue at exactly 1.
    eigenvalues = np.linalg.eigvals(closed_loop_matrix(MASS, 1.0, PERIOD, 0.0))
    assert np.min(np.abs(eigenvalues - 1.0)) < 1e-12


def test_the_closed_loop_stacks_over_stiffness_and_grows_with_the_delay():
    assert closed_loop_matrix(MASS, 1.0, PERIOD, np.zeros((4, 2))).shape == (4, 2, 3, 3)
    assert closed_loop_matrix(MASS, 1.0, PERIOD, 1.0, delay_samples=2).shape == (5, 5)


def test_the_exact_curve_is_exact_kmax_per_element():
    damping = np.array([0.0, 1.0, 2.0])
    curve = exact_kmax_curve(MASS, 4.0, PERIOD, virtual_damping_n_s_per_m=damping)
    expected = [exact_kmax(MASS, 4.0, PERIOD, virtual_damping_n_s_per_m=d) for d in damping]
    np.testing.assert_allclose(curve, expected, rtol=1e-12)  # the same computation
    assert np.all(np.diff(curve) > 0)  # virtual damping widens the coupled boundary


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"delay_samples": 1.5}, "delay samples = 1.5"),
        ({"delay_samples": -1}, "delay samples = -1"),
        ({"hand_stiffness_n_per_m": -1.0}, "hand stiffness = -1.0"),
    ],
)
def test_the_exact_boundary_rejects_invalid_arguments(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        exact_kmax(MASS, 1.0, PERIOD, **kwargs)
    with pytest.raises(ScenarioError, match=r"mass = 0\.0"):
        exact_kmax(0.0, 1.0, PERIOD)


# --- the theory a figure draws -------------------------------------------------------


def _theory(**change) -> ZwidthTheory:
    return ZwidthTheory(
        physical_damping_n_s_per_m=10.0, coulomb_friction_n=0.1, delay_samples=1, **change
    )


def _coupled(**change) -> ZwidthTheory:
    """A device of its own 0.06 N·s/m held by a hand of 10 N·s/m and 300 N/m, TM = 10 ms
    and no odometry delay."""
    fields = {
        "device_damping_n_s_per_m": 0.06,
        "hand_damping_n_s_per_m": 10.0,
        "hand_stiffness_n_per_m": 300.0,
        "mass_kg": 0.6,
        "coulomb_friction_n": 0.1,
        "delay_samples": 0.0,
        "delay_period_s": 0.01,
    }
    return ZwidthTheory(**(fields | change))


def test_theory_curves_at_zero_damping():
    # The old form: one b for both questions (no hand given, no mass: no exact curve).
    curves = _theory().curves(np.array([0.0]))
    values = {label: float(k[0]) for label, k in curves.items()}
    assert values == pytest.approx(
        {
            DEVICE_PASSIVITY: 20_000.0,  # 2·10/0.001
            COUPLED_BOUND: 20_000.0,  # the same b
            "Abbott–Okamura, TH and δH (b = device + hand)": 20_000.0,  # min(20 000, 2·0.1/1e-5)
            "Abbott–Okamura, TM and δM (b = device + hand)": 200.0,  # min(2000, 2·0.1/1e-3)
            "Colgate–Schenkel, T = TM (b = device + hand)": 2_000.0,  # 2·10/0.01
            "Diolaiti, T = TH, delay d = 1 × TH (b = device + hand)": 20_000.0 / 3,  # 10/0.0015
        },
        rel=1e-12,
    )


def test_theory_separates_the_device_from_the_hand():
    curves = _coupled().curves(np.array([0.0, 0.05]))
    assert {DEVICE_PASSIVITY, COUPLED_BOUND, EXACT_BOUNDARY} <= set(curves)
    # Device passivity: 2·0.06/0.001 = 120 N/m, and 0 once B ≥ 0.06.
    np.testing.assert_allclose(curves[DEVICE_PASSIVITY], [120.0, 20.0], rtol=1e-12)
    # Coupled: 2·10.06/0.001 = 20 120 N/m, less 2|B|/T.
    np.testing.assert_allclose(curves[COUPLED_BOUND], [20_120.0, 20_020.0], rtol=1e-12)
    exact = [
        exact_kmax(0.6, 10.06, 1e-3, hand_stiffness_n_per_m=300.0, virtual_damping_n_s_per_m=d)
        for d in (0.0, 0.05)
    ]
    np.testing.assert_allclose(curves[EXACT_BOUNDARY], exact, rtol=1e-12)
    # No delay in the scenario: Diolaiti's line says so and is Colgate–Schenkel's at TM.
    (label,) = [k for k in curves if k.startswith("Diolaiti")]
    assert "d = 0: no delay in this scenario" in label and "T = TM" in label
    np.testing.assert_allclose(
        curves[label], curves["Colgate–Schenkel, T = TM (b = device + hand)"], rtol=1e-12
    )


def test_theory_damping_from_parts_or_from_the_total():
    coupled = _coupled()
    assert coupled.coupled_damping_n_s_per_m == pytest.approx(10.06, rel=1e-12)
    old = _theory(hand_damping_n_s_per_m=4.0)
    assert (old.coupled_damping_n_s_per_m, old.own_damping_n_s_per_m) == (10.0, 6.0)
    # dataclasses.replace keeps the parts apart.
    assert dataclasses.replace(coupled, hand_damping_n_s_per_m=1.0).coupled_damping_n_s_per_m == (
        pytest.approx(1.06, rel=1e-12)
    )


def test_theory_delay_may_be_counted_in_tm():
    curves = _theory(delay_period_s=0.01).curves(np.array([0.0]))
    label = "Diolaiti, T = TM, delay d = 1 × TM (b = device + hand)"
    assert float(curves[label][0]) == pytest.approx(10 / 0.015)


def test_theory_for_a_scenarios_rates():
    timing = TimingCfg(physics_timestep_s=0.0005, haptic_period_s=0.0005, platform_period_s=0.02)
    theory = ZwidthTheory.for_rates(
        timing,
        SensingCfg(odometry_quantum_m=2e-3),
        physical_damping_n_s_per_m=10.0,
        coulomb_friction_n=0.1,
        delay_samples=0,
    )
    assert (theory.haptic_period_s, theory.platform_period_s) == (0.0005, 0.02)
    assert (theory.encoder_quantum_m, theory.odometry_quantum_m) == (1e-5, 2e-3)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("physical_damping_n_s_per_m", -1.0, "physical_damping_n_s_per_m = -1.0"),
        ("coulomb_friction_n", float("nan"), "coulomb_friction_n"),
        ("delay_samples", -0.5, "delay_samples = -0.5"),
        ("haptic_period_s", 0.0, "haptic_period_s = 0.0"),
        ("odometry_quantum_m", -1e-3, "odometry_quantum_m"),
        ("delay_period_s", 0.0, "delay_period_s = 0.0"),
        ("hand_damping_n_s_per_m", 12.0, "hand_damping_n_s_per_m = 12.0: must not exceed"),
        ("device_damping_n_s_per_m", 3.0, r"must be device_damping_n_s_per_m \+ hand"),
        ("mass_kg", 0.0, "mass_kg = 0.0"),
        ("hand_stiffness_n_per_m", -1.0, "hand_stiffness_n_per_m = -1.0"),
    ],
)
def test_theory_rejects_invalid_fields(field, value, match):
    with pytest.raises(ScenarioError, match=match):
        dataclasses.replace(_theory(), **{field: value})


def test_theory_needs_some_damping():
    with pytest.raises(ScenarioError, match="give physical_damping_n_s_per_m"):
        ZwidthTheory(coulomb_friction_n=0.1)


# --- a scenario's theory -------------------------------------------------------------


def _heavy_platform_mass(scenario) -> float:
    """The reference effective mass: the whole tree with the platform's dofs given an
    armature of 1e12 (held fixed in all but name) and M⁻¹ by mj_solveM over every dof."""
    model = scenario_model(scenario)
    layout = MhiLayout.of(model)
    platform = [d for d in range(model.nv) if d not in set(layout.arm_dofs)]
    model.dof_armature[platform] = 1e12
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    jacobian = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacobian, None, model.site("ee").id)
    along = jacobian.T @ scenario.wall.normal  # (nv,)
    solved = np.zeros(model.nv)
    mujoco.mj_solveM(model, data, solved.reshape(1, -1), along.reshape(1, -1))
    return 1.0 / float(along @ solved)


@pytest.mark.parametrize(("name", "mass"), [("wall_press", 0.6117), ("wall_tap", 0.6016)])
def test_the_effective_mass_of_the_bundled_scenarios(name, mass):
    scenario = load_scenario(name)
    found = effective_mass_kg(scenario)
    # The platform held by a 1e12 armature instead of dropped from M: 1e-9 apart.
    assert found == pytest.approx(_heavy_platform_mass(scenario), rel=1e-9)
    assert found == pytest.approx(mass, abs=1e-4)  # the value the docstring quotes
    # The hand (0.5 kg) and the knob (0.03 kg) move with the handle; the links add some.
    assert 0.53 < found < 0.7


def test_theory_for_a_scenario_keeps_device_and_hand_apart():
    scenario = load_scenario("wall_tap")
    theory = theory_for(scenario)
    # Along x (wall_tap's normal) at the workspace centre, the end-effector sits 0.13 m
    # below the elbow and 0.13·√2 m from the shoulder: a pure x motion turns the elbow
    # alone (the shoulder's would move it in z too), at v/0.13 rad/s, so the device's
    # damping along n is 0.002 N·m·s/rad / 0.13² m², twice the weakest joint's
    # 0.002/(0.13·√2)² that the theory used to take.
    assert theory.own_damping_n_s_per_m == pytest.approx(0.002 / 0.13**2, rel=1e-6)
    assert theory.hand_damping_n_s_per_m == scenario.operator.arm_damping_n_s_per_m
    assert theory.hand_stiffness_n_per_m == scenario.operator.arm_stiffness_n_per_m
    # No odometry delay by default: Diolaiti's line has none (the hold is not counted twice).
    assert theory.delay_samples == 0.0 and scenario.faults.odometry_delay_s == 0.0
    faulty = dataclasses.replace(
        scenario, faults=dataclasses.replace(scenario.faults, odometry_delay_s=0.02)
    )
    assert theory_for(faulty).delay_samples == pytest.approx(2.0)  # 20 ms / TM


@pytest.mark.parametrize("hand", [1.0, 4.0, 10.0])
def test_exact_boundary_for_a_scenario(hand):
    base = load_scenario("wall_tap")
    scenario = dataclasses.replace(
        base, operator=dataclasses.replace(base.operator, arm_damping_n_s_per_m=hand)
    )
    b = 0.002 / 0.13**2 + hand  # the device's own along n (the elbow's) and the hand's
    found = exact_boundary_for(scenario)
    assert found == pytest.approx(
        exact_kmax(effective_mass_kg(scenario), b, 1e-3, hand_stiffness_n_per_m=300.0), rel=1e-9
    )
    # ≈ 2b/T, within b·T/m = 1.7 % at most (b·T/6m and k_h's share are far smaller).
    assert found == pytest.approx(2 * b / 1e-3, rel=b * 1e-3 / 0.6)


# --- the simulated boundary ----------------------------------------------------------

GRID = [0.3, 0.5, 0.7, 0.9]


def _table(trials) -> dict[str, list]:
    """Columns from (estimator, damping, stiffness, unstable, failed) per trial."""
    columns = {"estimator.name": [], B_KEY: [], K_KEY: [], "unstable": [], "failed": [], "seed": []}
    for seed, (name, damping, stiffness, unstable, failed) in enumerate(trials):
        for key, value in zip(
            columns, (name, damping, stiffness, unstable, failed, seed), strict=True
        ):
            columns[key].append(value)
    return columns


def _one(verdicts, name="raw", damping=0.0, seeds=1):
    """A grid of GRID with the verdicts (True unstable), each repeated over seeds."""
    return [
        (name, damping, k, u, False)
        for k, u in zip(GRID, verdicts, strict=True)
        for _ in range(seeds)
    ]


def test_a_bracketed_boundary():
    (row,) = zwidth_boundary(_table(_one([False, False, True, True], seeds=2)), K_KEY, B_KEY)
    assert (row["stable_max"], row["unstable_min"], row["status"]) == (0.5, 0.7, "bracketed")
    assert (row["n_trials"], row["n_stiffness"], row["non_monotone"]) == (8, 4, 0)
    assert row[B_KEY] == 0.0 and row["stiffness_key"] == K_KEY


def test_a_boundary_below_the_grid_has_no_stable_max():
    (row,) = zwidth_boundary(_table(_one([True, True, True, True])), K_KEY, B_KEY)
    assert (row["stable_max"], row["unstable_min"], row["status"]) == (None, 0.3, "below_grid")


def test_a_boundary_above_the_grid_has_no_unstable_min():
    (row,) = zwidth_boundary(_table(_one([False, False, False, False])), K_KEY, B_KEY)
    assert (row["stable_max"], row["unstable_min"], row["status"]) == (0.9, None, "above_grid")


def test_a_non_monotone_grid_keeps_the_first_unstable_stiffness_and_counts():
    # stable, unstable, stable, unstable: the boundary is at the first unstable value;
    # the unstable 0.5 below the stable 0.7 is one non-monotone value.
    (row,) = zwidth_boundary(_table(_one([False, True, False, True])), K_KEY, B_KEY)
    assert (row["stable_max"], row["unstable_min"], row["status"]) == (0.3, 0.5, "bracketed")
    assert row["non_monotone"] == 1
    (row,) = zwidth_boundary(_table(_one([True, False, True, False])), K_KEY, B_KEY)
    assert (row["status"], row["unstable_min"], row["non_monotone"]) == ("below_grid", 0.3, 2)


def test_a_failed_trial_counts_as_unstable():
    # At 0.7 one of two seeds diverged (unstable None, failed): 1/2 ≥ 0.5, unstable.
    trials = _one([False, False, False, False], seeds=2)
    trials[4] = ("raw", 0.0, 0.7, None, True)
    (row,) = zwidth_boundary(_table(trials), K_KEY, B_KEY)
    assert (row["stable_max"], row["unstable_min"], row["n_failed"]) == (0.5, 0.7, 1)
    # A failed trial is unstable even where its metric says stable.
    trials[4] = ("raw", 0.0, 0.7, False, True)
    assert zwidth_boundary(_table(trials), K_KEY, B_KEY)[0]["unstable_min"] == 0.7


def test_the_unstable_fraction_decides_a_split_stiffness():
    # 1 of 3 seeds unstable at 0.5: stable at fraction 0.5, unstable at 0.3.
    trials = _one([False, False, True, True], seeds=3)
    trials[3] = ("raw", 0.0, 0.5, True, False)
    table = _table(trials)
    assert zwidth_boundary(table, K_KEY, B_KEY)[0]["unstable_min"] == 0.7
    assert zwidth_boundary(table, K_KEY, B_KEY, unstable_fraction=0.3)[0]["unstable_min"] == 0.5
    assert zwidth_boundary(table, K_KEY, B_KEY, unstable_fraction=1.0)[0]["unstable_min"] == 0.7


def test_a_trial_without_a_verdict_does_not_vote():
    trials = _one([False, False, True, True], seeds=2)
    trials[2] = ("raw", 0.0, 0.5, None, False)  # 0.5: one stable vote left
    trials[3] = ("raw", 0.0, 0.5, float("nan"), False)  # ... and a NaN: none
    (row,) = zwidth_boundary(_table(trials), K_KEY, B_KEY)
    # 0.5 has no verdict and leaves the grid: the bracket is 0.3 to 0.7.
    assert (row["stable_max"], row["unstable_min"], row["n_undefined"]) == (0.3, 0.7, 2)
    assert row["n_stiffness"] == 3


def test_several_groups_and_damping_values():
    trials = (
        _one([False, True, True, True], name="smoother", damping=0.01)
        + _one([False, False, True, True], name="raw", damping=0.0)
        + _one([False, False, False, True], name="smoother", damping=0.0)
        + _one([True, True, True, True], name="raw", damping=0.01)
    )
    rows = zwidth_boundary(_table(trials), K_KEY, B_KEY, group_keys=("estimator.name",))
    got = [
        (r["estimator.name"], r[B_KEY], r["stable_max"], r["unstable_min"], r["status"])
        for r in rows
    ]
    # Groups in order of first appearance, damping ascending within each.
    assert got == [
        ("smoother", 0.0, 0.7, 0.9, "bracketed"),
        ("smoother", 0.01, 0.3, 0.5, "bracketed"),
        ("raw", 0.0, 0.5, 0.7, "bracketed"),
        ("raw", 0.01, None, 0.3, "below_grid"),
    ]


def test_numeric_groups_are_in_ascending_order():
    table = _table(_one([False, True, True, True]) + _one([False, False, True, True]))
    table["timing.platform_period_s"] = [0.02] * 4 + [0.01] * 4
    rows = zwidth_boundary(table, K_KEY, B_KEY, group_keys=("timing.platform_period_s",))
    assert [(r["timing.platform_period_s"], r["unstable_min"]) for r in rows] == [
        (0.01, 0.7),
        (0.02, 0.5),
    ]


def test_a_missing_failed_column_means_none_failed():
    table = _table(_one([False, False, True, True]))
    del table["failed"]
    assert zwidth_boundary(table, K_KEY, B_KEY)[0]["unstable_min"] == 0.7


def test_a_missing_column_is_named_with_those_that_exist():
    with pytest.raises(
        ScenarioError, match=r"no column 'wall\.damping'; columns: .*wall\.damping_n_s"
    ):
        zwidth_boundary(_table(_one([False] * 4)), K_KEY, "wall.damping")


@pytest.mark.parametrize("fraction", [0.0, 1.5, float("nan")])
def test_the_unstable_fraction_must_be_a_fraction(fraction):
    with pytest.raises(ScenarioError, match="unstable_fraction"):
        zwidth_boundary(_table(_one([False] * 4)), K_KEY, B_KEY, unstable_fraction=fraction)


def _mixed_rows():
    trials = (
        _one([False, False, True, True], name="raw", damping=0.0, seeds=2)
        + _one([True, True, True, True], name="raw", damping=0.005, seeds=2)
        + _one([False, False, False, False], name="smoother", damping=0.0, seeds=2)
        + _one([False, True, False, True], name="smoother", damping=0.005, seeds=2)
    )
    return zwidth_boundary(_table(trials), K_KEY, B_KEY, group_keys=("estimator.name",))


def test_the_text_table_never_shows_a_grid_edge_as_the_boundary():
    text = format_boundary(_mixed_rows())
    lines = text.splitlines()
    assert lines[0].split()[:3] == ["estimator.name", B_KEY, "boundary"]
    assert "[N/mm]" in lines[0]
    assert "0.5 – 0.7" in lines[2]
    assert "< 0.3 (below grid)" in lines[3]
    assert "> 0.9 (above grid)" in lines[4]
    assert lines[5].split()[-3:] == ["1", "8", "0"]  # non-monotone, trials, failed
    assert format_boundary([]) == "(no boundary rows)"


def test_the_csv_has_a_row_per_boundary_and_empty_cells_for_none(tmp_path):
    rows = _mixed_rows()
    path = tmp_path / "zwidth.csv"
    boundary_csv(rows, path)
    with path.open(encoding="utf-8") as handle:
        read = list(csv.DictReader(handle))
    assert len(read) == 4
    assert read[0]["estimator.name"] == "raw" and float(read[0]["unstable_min"]) == 0.7
    assert read[1]["stable_max"] == "" and read[1]["status"] == "below_grid"
    assert read[2]["unstable_min"] == "" and read[2]["status"] == "above_grid"
    assert read[3]["non_monotone"] == "1"


# --- the boundary's uncertainty ------------------------------------------------------

Z95 = 1.959963984540054  # the normal distribution's 97.5 % quantile


def test_wilson_interval_by_hand():
    low, high = wilson_interval([0, 1, 2], [2, 2, 2])
    # 0 of 2: [0, z²/(n + z²)] = [0, 3.8415/5.8415]; 2 of 2 its mirror image.
    upper = Z95**2 / (2 + Z95**2)
    np.testing.assert_allclose(low, [0.0, 0.0945312, 1 - upper], atol=1e-7)
    # 1 of 2: ½ ± (z/(1 + z²/2))·√(1/8 + z²/16) = 0.5 ± 0.4054688.
    np.testing.assert_allclose(high, [upper, 0.9054688, 1.0], atol=1e-7)


@pytest.mark.parametrize(("k", "n"), [(3, 10), (1, 4), (7, 8), (13, 40)])
def test_wilson_bounds_solve_the_score_equation(k, n):
    # The bounds are the roots p of (k/n − p)² = z²·p(1 − p)/n (Wilson 1927), taken
    # here from the quadratic by numpy.roots.
    share = k / n
    a = 1 + Z95**2 / n  # (1 + z²/n) p² − (2 k/n + z²/n) p + (k/n)² = 0
    roots = np.sort(np.roots([a, -(2 * share + Z95**2 / n), share**2]).real)
    low, high = wilson_interval(k, n)
    np.testing.assert_allclose([float(low), float(high)], roots, rtol=1e-12)


def test_wilson_without_verdicts_is_the_whole_range():
    low, high = wilson_interval(0, 0)
    assert (float(low), float(high)) == (0.0, 1.0)
    with pytest.raises(ScenarioError, match="at most the verdicts"):
        wilson_interval(3, 2)


@pytest.mark.slow
def test_the_logistic_fit_recovers_a_known_boundary():
    # Votes drawn from a known logistic: K₅₀ = 2 N/mm, β = 4 per unit of ln K, 10 seeds
    # at 9 stiffness values from 0.5 to 8 N/mm, 200 repetitions.
    rng = np.random.default_rng(20240611)
    grid = np.geomspace(0.5, 8.0, 9)
    truth, slope, seeds = 2.0, 4.0, 10
    p = 1 / (1 + np.exp(-slope * (np.log(grid) - math.log(truth))))
    covered, estimates = 0, []
    for _ in range(200):
        fit = logistic_boundary(grid, np.full(grid.size, seeds), rng.binomial(seeds, p))
        assert fit.fit == "logistic"
        assert fit.low <= fit.boundary <= fit.high  # the estimate within its interval
        covered += fit.low <= truth <= fit.high
        estimates.append(fit.boundary)
    # A 95 % interval: 190 of 200 expected, binomial sd 3; 180 is 3 sd below.
    assert covered >= 180
    # Unbiased on the log scale: the mean ln K₅₀ within 3 % of the truth (its standard
    # error over 200 repetitions is about 0.5 %).
    assert math.exp(np.mean(np.log(estimates))) == pytest.approx(truth, rel=0.03)


def test_separated_votes_give_the_bracket():
    fit = logistic_boundary([0.3, 0.5, 0.7, 0.9], [2, 2, 2, 2], [0, 0, 2, 2])
    assert (fit.fit, fit.low, fit.high) == ("separated", 0.5, 0.7)
    assert fit.boundary == pytest.approx(math.sqrt(0.5 * 0.7), rel=1e-12)  # geometric mean


@pytest.mark.parametrize(
    ("unstable", "fit", "low", "high"),
    [([0, 0, 0, 0], "above_grid", 0.9, None), ([2, 2, 2, 2], "below_grid", None, 0.3)],
)
def test_unanimous_votes_lie_beyond_the_grid(unstable, fit, low, high):
    found = logistic_boundary([0.3, 0.5, 0.7, 0.9], [2, 2, 2, 2], unstable)
    assert (found.fit, found.boundary, found.low, found.high) == (fit, None, low, high)


def test_one_split_stiffness_puts_the_boundary_on_it():
    # 1 of 2 unstable at 0.5, unanimous elsewhere: the likelihood is largest with
    # P(0.5) = ½ and a step; the interval stays between the unanimous neighbours.
    fit = logistic_boundary([0.3, 0.5, 0.7, 0.9], [2, 2, 2, 2], [0, 1, 2, 2])
    assert fit.fit == "logistic"
    assert fit.boundary == pytest.approx(0.5, rel=1e-6)
    assert 0.3 < fit.low < 0.5 < fit.high < 0.7


def test_votes_that_do_not_rise_with_stiffness_have_no_boundary():
    fit = logistic_boundary([0.3, 0.5, 0.7, 0.9], [2, 2, 2, 2], [2, 2, 0, 0])
    assert (fit.fit, fit.boundary) == ("undefined", None)


def test_boundary_rows_carry_the_fit_and_the_fewest_seeds():
    (row,) = zwidth_boundary(_table(_one([False, False, True, True], seeds=2)), K_KEY, B_KEY)
    assert (row["fit"], row["boundary_low"], row["boundary_high"]) == ("separated", 0.5, 0.7)
    assert row["boundary"] == pytest.approx(math.sqrt(0.35), rel=1e-12)
    assert row["n_seeds_min"] == 2
    assert row["votes"] == [
        [0.3, 2, 0, 2, 0],
        [0.5, 2, 0, 2, 0],
        [0.7, 2, 0, 2, 2],
        [0.9, 2, 0, 2, 2],
    ]


def test_the_fewest_seeds_counts_a_stiffness_without_verdicts():
    trials = _one([False, False, True, True], seeds=2)
    trials[2] = ("raw", 0.0, 0.5, None, False)  # 0.5: one verdict left
    (row,) = zwidth_boundary(_table(trials), K_KEY, B_KEY)
    assert row["n_seeds_min"] == 1


def test_the_points_table_marks_a_pocket():
    # stable, unstable, stable, unstable: 0.5's share (1) is above 0.7's (0).
    points = zwidth_points(_table(_one([False, True, False, True], seeds=2)), K_KEY, B_KEY)
    assert [p[K_KEY] for p in points] == GRID
    assert [p["pocket"] for p in points] == [False, True, False, False]
    assert [p["share"] for p in points] == [0.0, 1.0, 0.0, 1.0]
    low, high = wilson_interval(2, 2)
    assert (points[1]["share_low"], points[1]["share_high"]) == (float(low), float(high))
    assert points[1]["n"] == 2 and points[1]["n_unstable"] == 2 and points[1]["n_trials"] == 2


def test_a_monotone_grid_has_no_pocket_and_the_points_csv_has_its_rows(tmp_path):
    rows = zwidth_boundary(_table(_one([False, False, True, True], seeds=3)), K_KEY, B_KEY)
    points = points_of(rows)
    assert not any(p["pocket"] for p in points)
    path = tmp_path / "zwidth_points.csv"
    points_csv(points, path)
    with path.open(encoding="utf-8") as handle:
        read = list(csv.DictReader(handle))
    assert [float(r[K_KEY]) for r in read] == GRID
    assert [r["share"] for r in read] == ["0.0", "0.0", "1.0", "1.0"]
    assert read[0]["pocket"] == "false" and read[0]["stiffness_key"] == K_KEY


def test_format_zwidth_warns_of_few_seeds():
    rows = zwidth_boundary(_table(_one([False, False, True, True], seeds=2)), K_KEY, B_KEY)
    assert "fewer than 8 seeds per point: the interval is wide" in format_zwidth(rows)
    many = zwidth_boundary(_table(_one([False, False, True, True], seeds=8)), K_KEY, B_KEY)
    assert "seeds per point" not in format_zwidth(many)
    # The table shows the estimate and its interval beside the grid's bracket.
    assert "0.5916 (0.5 – 0.7)" in format_boundary(many)


def test_a_large_study_prints_a_line_per_group_not_the_whole_table():
    """The bundled Z-width sweep has 96 boundary rows: the terminal gets one line per
    group (here 8 estimators × 6 dampings = 48 rows), each short, and where the table is."""
    names = [f"estimator_{i}" for i in range(8)]
    trials = [
        t
        for name in names
        for damping in (0.0, 0.001, 0.002, 0.003, 0.004, 0.005)
        for t in _one([False, False, True, True], name=name, damping=damping, seeds=8)
    ]
    rows = zwidth_boundary(_table(trials), K_KEY, B_KEY, group_keys=("estimator.name",))
    assert len(rows) == 48
    lines = format_zwidth(rows).splitlines()
    assert len(lines) == 1 + 8
    assert "the table is in zwidth.csv" in lines[0]
    assert max(map(len, lines)) <= 120
    assert lines[1].startswith("  estimator.name=estimator_0: boundary 0.592–0.592 N/mm over ")
    assert lines[1].endswith("; 6 of 6 bracketed")
    assert len(format_zwidth(rows[:6]).splitlines()) == 2 + 6  # a small one: the table


# --- the figure ----------------------------------------------------------------------


def _is_png(path) -> bool:
    return path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_figure_writes_a_png(tmp_path):
    path = tmp_path / "zwidth.png"
    zwidth_figure(_mixed_rows(), _theory(), path)
    assert _is_png(path)


def test_the_figure_with_one_damping_value_and_no_groups(tmp_path):
    path = tmp_path / "zwidth.png"
    rows = zwidth_boundary(_table(_one([False, False, True, True])), K_KEY, B_KEY)
    zwidth_figure(rows, _theory(), path, stiffness_label="K [N/mm]", damping_label="B [N·s/mm]")
    assert _is_png(path)


def test_the_figure_needs_a_unit_in_the_key(tmp_path):
    table = _table(_one([False, False, True, True]))
    table["stiffness"] = table.pop(K_KEY)
    rows = zwidth_boundary(table, "stiffness", B_KEY)
    with pytest.raises(ScenarioError, match="unit cannot be read"):
        zwidth_figure(rows, _theory(), tmp_path / "zwidth.png")


def test_float_verdicts_as_the_results_table_stores_them():
    # results.parquet keeps metrics as floats: 1.0 unstable, 0.0 stable, NaN undefined.
    trials = [
        ("raw", 0.0, k, u, f)
        for k, u, f in zip(GRID, [0.0, 0.0, 1.0, np.nan], [0, 0, 0, 1], strict=True)
    ]
    table = _table(trials)
    table["label.imperfection"] = ["friction"] * 4
    (row,) = zwidth_boundary(
        table, K_KEY, B_KEY, group_keys=("estimator.name", "label.imperfection")
    )
    assert (row["stable_max"], row["unstable_min"], row["n_failed"]) == (0.5, 0.7, 1)
    assert (row["estimator.name"], row["label.imperfection"]) == ("raw", "friction")
