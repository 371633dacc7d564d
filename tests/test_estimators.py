import numpy as np
import pytest

from mhi_mujoco.errors import ScenarioError
from mhi_mujoco.estimators import EstimatorBank, EstimatorCfg


def test_raw_passes_the_held_odometry_through():
    bank = EstimatorBank(["raw"], np.array([np.nan]))
    bank.reset(np.zeros((1, 3)))
    odometry = np.array([[0.001, 0.002, 0.003]])
    np.testing.assert_array_equal(bank.update(odometry), odometry)


def test_mixed_bank_equals_each_estimator_alone():
    names = ["smoother", "raw", "smoother"]
    gains = np.array([0.45, np.nan, 0.2])
    mixed = EstimatorBank(names, gains)
    alone = [EstimatorBank([n], gains[[i]]) for i, n in enumerate(names)]
    start = np.zeros((3, 3))
    mixed.reset(start)
    for i, bank in enumerate(alone):
        bank.reset(start[[i]])
    rng = np.random.default_rng(0)
    for _ in range(20):
        odometry = rng.normal(size=(3, 3))
        out = mixed.update(odometry).copy()
        for i, bank in enumerate(alone):
            np.testing.assert_allclose(out[i], bank.update(odometry[[i]])[0])


def test_unknown_estimator_is_rejected():
    with pytest.raises(ScenarioError, match="must be one of raw, smoother"):
        EstimatorCfg(name="kalman")  # type: ignore[arg-type]
