"""The physics against the exact discrete-time analysis: a 1-DoF MuJoCo loop with a held
spring goes unstable where the eigenvalues say it must, at the default physics."""

import pytest

from mhi_mujoco.analysis.sampled_data import exact_kmax
from mhi_mujoco.physics.integrators import boundary_bias
from mhi_mujoco.sensing.timing import TimingCfg
from mhi_mujoco.studies.convergence import ONE_DOF_MASS_KG, OneDofCfg, one_dof_critical_stiffness


@pytest.mark.slow
@pytest.mark.parametrize("damping", [1.0, 4.0, 10.0])
def test_the_default_physics_puts_a_held_springs_boundary_where_the_theory_does(damping):
    # RK4 at TH (one physics step per haptic tick) against the exact sampled-data
    # boundary of m ẍ = −b ẋ + F, F = −K x(iT) held: within 3 % (measured: 0.5 % at
    # b = 1, 0.02 % at 4 and 10, the interpolation of the growth rate's zero crossing).
    cfg = OneDofCfg(damping_n_s_per_m=damping, timing=TimingCfg())
    exact = exact_kmax(ONE_DOF_MASS_KG, damping, cfg.timing.haptic_period_s)
    assert one_dof_critical_stiffness(cfg) == pytest.approx(exact, rel=0.03)


@pytest.mark.parametrize("timestep", [0.0005, pytest.param(0.0002, marks=pytest.mark.slow)])
def test_a_semi_implicit_step_moves_the_boundary_by_its_predicted_bias(timestep):
    # implicitfast leads the held force by dt/2: the boundary is 2b/(TH − dt), +100 % at
    # TH/2 and +25 % at TH/5 (measured: +98.8 % and +24.6 % at b = 4 N·s/m). 3 %: the
    # bias law is first order in the mass's damping time, b·T/m, as 2b/T itself is.
    timing = TimingCfg(physics_timestep_s=timestep, physics_integrator="implicitfast")
    cfg = OneDofCfg(damping_n_s_per_m=4.0, timing=timing)
    exact = exact_kmax(ONE_DOF_MASS_KG, 4.0, timing.haptic_period_s)
    bias = boundary_bias("implicitfast", timestep, timing.haptic_period_s)
    assert one_dof_critical_stiffness(cfg) == pytest.approx(exact * (1 + bias), rel=0.03)
    assert timing.physics_warning() is not None and TimingCfg().physics_warning() is None
