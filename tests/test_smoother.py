import math

import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.estimators.gain import smoother_gain, validate_gain
from mhi_mujoco.estimators.smoothing import Smoother, smoother_step

TABLE_1 = dict(haptic_period_s=0.001, platform_period_s=0.01, max_speed_m_per_s=0.4)
DELTA_H = 1e-5  # the paper's encoder quantum, 0.01 mm


def test_gain_matches_table_1():
    # Equation 3 with Table 1: 1 − (1e-5 / 4e-3)^(1/10) = 0.45072...; the paper prints 0.45.
    gain = smoother_gain(**TABLE_1, encoder_quantum_m=DELTA_H)
    assert gain == pytest.approx(0.4507197, abs=1e-6)
    assert round(gain, 2) == 0.45


def test_gain_uses_floor_of_period_ratio():
    # TM/TH = 10.9 gives m = 10, the same K as TM/TH = 10 with the same VM·TM.
    k_10 = smoother_gain(0.001, 0.01, 0.4, DELTA_H)
    k_109 = smoother_gain(0.001, 0.0109, 0.4 * 0.01 / 0.0109, DELTA_H)
    assert k_109 == pytest.approx(k_10, rel=1e-12)


def test_step_is_equation_2_by_hand():
    # y(i+1) = y(i) + K (x(i) − y(i)) with y = 1, x = 3, K = 0.25: 1 + 0.5 = 1.5.
    assert smoother_step(np.array([1.0]), np.array([3.0]), 0.25) == pytest.approx([1.5])


def test_free_evolution_reaches_encoder_quantum_after_m_steps():
    # From an error of VM·TM the error after m = 10 steps is (1 − K)^m VM TM = δH.
    gain = smoother_gain(**TABLE_1, encoder_quantum_m=DELTA_H)
    smoother = Smoother(np.array([gain]))
    smoother.reset(np.array([[0.4 * 0.01, 0.0, 0.0]]))  # y(0) = VM·TM, target 0
    for _ in range(10):
        y = smoother.update(np.zeros((1, 3)))
    assert y[0, 0] == pytest.approx(DELTA_H, rel=1e-9)
    assert y[0, 1] == 0.0


def test_smoother_with_unit_gain_is_the_held_odometry():
    smoother = Smoother(np.ones(2))
    smoother.reset(np.zeros((2, 3)))
    odometry = np.array([[0.001, -0.002, 0.01], [0.003, 0.0, -0.02]])
    np.testing.assert_array_equal(smoother.update(odometry), odometry)


def test_smoother_gains_are_per_trial():
    smoother = Smoother(np.array([0.5, 0.1]))
    smoother.reset(np.zeros((2, 3)))
    y = smoother.update(np.ones((2, 3)))
    np.testing.assert_allclose(y[:, 0], [0.5, 0.1])


@pytest.mark.parametrize(
    ("th", "tm", "vm", "dh", "match"),
    [
        (0.01, 0.001, 0.4, 1e-5, "shorter than TH"),
        (0.001, 0.01, 0.4, 0.004, "not below VM·TM"),
        (0.001, 0.01, 0.4, 0.01, "not below VM·TM"),
        (0.0, 0.01, 0.4, 1e-5, "TH.*must be a finite number > 0"),
        (0.001, -0.01, 0.4, 1e-5, "TM.*must be a finite number > 0"),
        (0.001, 0.01, 0.0, 1e-5, "VM.*must be a finite number > 0"),
        (0.001, 0.01, 0.4, -1e-5, "δH.*must be a finite number > 0"),
        (0.001, 0.01, math.nan, 1e-5, "VM.*must be a finite number > 0"),
    ],
)
def test_impossible_gain_parameters_are_errors(th, tm, vm, dh, match):
    with pytest.raises(ScenarioError, match=match):
        smoother_gain(th, tm, vm, dh)


@pytest.mark.parametrize("gain", [0.0, -0.1, 1.0001, 2.5, math.inf, math.nan])
def test_gain_outside_unit_interval_is_rejected(gain):
    with pytest.raises(ScenarioError, match=r"K must be in \(0, 1\]"):
        validate_gain(gain)


@pytest.mark.parametrize("gain", [1e-6, 0.45, 1.0])
def test_gain_inside_unit_interval_is_accepted(gain):
    assert validate_gain(gain) == gain
