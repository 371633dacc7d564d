"""The full model's linearised closed loop against independent computations: MuJoCo's own
finite differences, a long simulation of the linear loop, the nonlinear MuJoCo model
stepped with the wall's law, the 1-DoF reduction, and the engine's measured growth."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from mhi_mujoco.analysis.linearized import (
    exact_boundary,
    linearise,
    operating_point,
    reduced_1dof,
    transition,
    trial_model,
)
from mhi_mujoco.analysis.sampled_data import exact_kmax
from mhi_mujoco.loop.engine import simulate
from mhi_mujoco.loop.scenario import load_scenario

# zwidth_exact's set-up: wall_press, the oracle, 1 µm odometry, a 3 s hold.
SETUP = [
    "estimator.name=oracle",
    "sensing.odometry_quantum_m=1e-6",
    "operator.hold_s=3.0",
    "duration_s=6.0",
]


def _scenario(hand_damping: float, *extra: str):
    return load_scenario(
        "wall_press", [*SETUP, f"operator.arm_damping_n_s_per_m={hand_damping}", *extra]
    )


@pytest.fixture(scope="module")
def medium():
    """wall_press with the medium grip (4 N·s/m): its operating point and loop."""
    scenario = _scenario(4.0)
    point = operating_point(scenario)
    return scenario, point, linearise(scenario, point)


def test_the_tick_s_differences_are_mujocos_own_where_it_has_them(medium):
    # mjd_transitionFD refuses RK4; with the Euler integrator both exist.
    scenario, point, _ = medium
    euler = dataclasses.replace(
        scenario, timing=dataclasses.replace(scenario.timing, physics_integrator="euler")
    )
    model, layout = trial_model(euler)
    data = mujoco.MjData(model)
    data.qpos[layout.platform_qpos] = point.pose
    mujoco.mj_forward(model, data)
    a, b, c = transition(model, data, np.arange(model.nu), 1)
    nx = 2 * model.nv
    a_ref, b_ref = np.zeros((nx, nx)), np.zeros((nx, model.nu))
    c_ref = np.zeros((model.nsensordata, nx))
    mujoco.mjd_transitionFD(model, data, 1e-6, True, a_ref, b_ref, c_ref, None)
    assert np.abs(a - a_ref).max() < 1e-6
    assert np.abs(b - b_ref).max() < 1e-6 * max(1.0, np.abs(b_ref).max())
    assert np.abs(c - c_ref).max() < 1e-6


def test_the_eigenvalues_give_a_long_linear_simulation_s_growth_and_frequency(medium):
    _, _, loop = medium
    for stiffness in (6000.0, 8245.0, 9000.0):
        matrix = loop.matrix(stiffness)
        # Start on the contact: a penetration offset, nothing else.
        row = loop.normal @ loop.estimate  # dΔ per dx
        z = np.zeros(len(matrix))
        z[: len(row)] = 1e-4 * row / (row @ row)
        depth = np.empty(6000)
        for i in range(depth.size):
            depth[i] = row @ z[: len(row)]
            z = matrix @ z
        # The envelope's slope from its peaks over the last two thirds (the faster modes
        # have died out there).
        tail = np.abs(depth[2000:])
        peaks = np.flatnonzero((tail[1:-1] > tail[:-2]) & (tail[1:-1] >= tail[2:])) + 1
        slope = np.polyfit(peaks * loop.period_s, np.log(tail[peaks]), 1)[0]
        assert slope == pytest.approx(loop.growth_rate_per_s(stiffness), abs=0.01)
        # Two peaks of |Δ| per period.
        period = 2.0 * np.median(np.diff(peaks)) * loop.period_s
        assert 1.0 / period == pytest.approx(loop.frequency_hz(stiffness), rel=0.02)


def _nonlinear_depth(scenario, point, stiffness: float, kick_m_per_s: float, ticks: int):
    """The MuJoCo model stepped tick by tick with the wall's law on the exact pose (the
    oracle), from the operating point with the end-effector kicked along n: Δ per tick."""
    model, layout = trial_model(scenario)
    data = mujoco.MjData(model)
    qadr = model.jnt_qposadr[model.dof_jntid[layout.arm_dofs]]
    data.qpos[layout.platform_qpos] = point.pose
    data.qpos[qadr] = point.arm_q
    data.ctrl[layout.hand_actuators] = point.reference
    mujoco.mj_forward(model, data)
    normal = np.asarray(scenario.wall.normal)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, site)
    dofs = layout.arm_dofs
    data.qvel[dofs] = np.linalg.solve(jacp[:, dofs], kick_m_per_s * normal)
    # The wall where the held force balances: Δ = |F|/K at the operating point.
    wall = data.site_xpos[site] - point.force_n / stiffness * normal
    depth = np.empty(ticks)
    for i in range(ticks):
        mujoco.mj_forward(model, data)
        x, y, psi = data.qpos[layout.platform_qpos]
        local = layout.arm_base_in_platform + data.sensordata[layout.ee_in_arm_base]
        cos, sin = math.cos(psi), math.sin(psi)
        estimate = np.array(
            [
                x + cos * local[0] - sin * local[1],
                y + sin * local[0] + cos * local[1],
                layout.platform_height_m + local[2],
            ]
        )
        depth[i] = normal @ (estimate - wall)
        force = -stiffness * depth[i] * normal
        data.ctrl[layout.arm_actuators] = [
            cos * force[0] + sin * force[1],
            -sin * force[0] + cos * force[1],
            force[2],
        ]
        mujoco.mj_step(model, data)
    return depth


def test_the_linear_loop_predicts_the_nonlinear_mujoco_model(medium):
    scenario, point, loop = medium
    for stiffness in (7000.0, 9000.0):
        depth = _nonlinear_depth(scenario, point, stiffness, 0.01, 3000)
        ring = np.abs(depth - np.median(depth[-500:]))
        peaks = np.flatnonzero((ring[1:-1] > ring[:-2]) & (ring[1:-1] >= ring[2:])) + 1
        peaks = peaks[peaks > 500]
        slope = np.polyfit(peaks * loop.period_s, np.log(ring[peaks]), 1)[0]
        assert slope == pytest.approx(loop.growth_rate_per_s(stiffness), abs=0.02)


@pytest.mark.parametrize(("hand", "full"), [(1.0, 2218.4), (4.0, 8245.3), (10.0, 20328.5)])
def test_the_full_model_s_boundary_and_its_1dof_reduction(hand, full):
    scenario = _scenario(hand)
    exact = exact_boundary(scenario)
    # The values the module's docstring and the stability page quote.
    assert exact.full == pytest.approx(full, rel=2e-4)
    # The reduction: 0.6118 kg, the device's 0.118 N·s/m along the 30° normal plus the
    # hand's; its boundary within 1 % of the full model's.
    assert exact.mass_kg == pytest.approx(0.6118, abs=2e-4)
    assert exact.damping_n_s_per_m == pytest.approx(hand + 0.1181, abs=2e-4)
    assert exact.one_dof == pytest.approx(
        exact_kmax(exact.mass_kg, exact.damping_n_s_per_m, 1e-3, hand_stiffness_n_per_m=300.0)
    )
    assert exact.one_dof == pytest.approx(exact.full, rel=0.01)
    # Holding the platform moves it by under 1 %.
    assert exact.locked == pytest.approx(exact.full, rel=0.01)


@pytest.mark.parametrize("damping", [2.0, 5.0])
def test_the_renderer_s_damper_in_the_full_model(damping):
    # The wall's law is read from the registered renderer, its damper's memory (the
    # last penetration) included: with B = 2 and 5 N·s/m (zwidth.toml's 0.002 and
    # 0.005 N·s/mm) the full model stays within 1 % of its 1-DoF reduction.
    scenario = _scenario(4.0, f"wall.damping_n_s_per_mm={damping / 1e3}")
    exact = exact_boundary(scenario)
    assert exact.one_dof == pytest.approx(
        exact_kmax(
            exact.mass_kg,
            exact.damping_n_s_per_m,
            1e-3,
            hand_stiffness_n_per_m=300.0,
            virtual_damping_n_s_per_m=damping,
        )
    )
    assert exact.full == pytest.approx(exact.one_dof, rel=0.01)
    # A damper widens the coupled boundary: b + B > K·TH/2.
    assert exact.full > exact_boundary(_scenario(4.0)).full * 1.2


def test_the_device_s_damping_along_n_is_the_jacobian_s():
    # Along x at the workspace centre a pure x motion turns the elbow alone, at v/0.13.
    model, layout = trial_model(load_scenario("wall_tap"))
    mass, damping = reduced_1dof(model, layout, np.array([1.0, 0.0, 0.0]), np.zeros(3))
    assert damping == pytest.approx(0.002 / 0.13**2, rel=1e-9)
    assert 0.53 < mass < 0.7


def test_the_engine_s_growth_rates_are_the_linear_loop_s(medium):
    """The stability measure's growth rate of real runs at two stiffness values below the
    boundary: the mean of 2 seeds within 0.05 /s of the linearisation's (one seed's
    scatters by about ±0.05 /s: −0.43 to −0.54 /s over 4 seeds at 7 N/mm)."""
    scenario, _, loop = medium
    stiffness = (7000.0, 8000.0)
    trials = [
        dataclasses.replace(
            scenario, seed=seed, wall=dataclasses.replace(scenario.wall, stiffness_n_per_mm=k / 1e3)
        )
        for k in stiffness
        for seed in (0, 1)
    ]
    trace = simulate(trials, nthread=1, keep=("force",), metrics=True)
    assert trace.metrics is not None
    growth = np.array([m["growth_rate_per_s"] for m in trace.metrics]).reshape(2, 2)
    for k, measured in zip(stiffness, growth.mean(axis=1), strict=True):
        assert measured == pytest.approx(loop.growth_rate_per_s(k), abs=0.05)
