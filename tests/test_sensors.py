import numpy as np
import pytest

from mhi_mujoco.sensors import Odometry, SampleHold, SensingCfg, quantize


def test_quantize_rounds_to_multiples_with_half_quantum_error():
    rng = np.random.default_rng(0)
    values = rng.uniform(-0.1, 0.1, size=1000)
    q = 1e-3
    out = quantize(values, q)
    np.testing.assert_allclose(out / q, np.round(out / q), atol=1e-9)
    assert np.abs(out - values).max() <= q / 2 + 1e-15


def test_quantize_is_idempotent():
    values = quantize(np.linspace(-0.01, 0.01, 77), 1e-5)
    np.testing.assert_array_equal(quantize(values, 1e-5), values)


def test_encoder_reading_quantizes_to_delta_h():
    reading = quantize(np.array([[0.123456789, -0.0000049, 0.0000051]]), 1e-5)
    np.testing.assert_allclose(reading, [[0.12346, 0.0, 0.00001]], atol=1e-12)


def test_sample_hold_keeps_the_last_sample():
    hold = SampleHold(np.zeros(2))
    hold.sample(np.array([1.0, 2.0]))
    np.testing.assert_array_equal(hold.value, [1.0, 2.0])
    hold.reset(np.array([5.0, 6.0]))
    np.testing.assert_array_equal(hold.value, [5.0, 6.0])


def test_odometry_is_quantized_and_held_between_samples():
    cfg = SensingCfg()
    odometry = Odometry(cfg, np.array([0]), np.zeros((1, 3)), nsamples=4)
    held = odometry.sample(np.array([[0.0126, -0.0004, 0.0]]), 0.0).copy()
    np.testing.assert_allclose(held, [[0.013, 0.0, 0.0]], atol=1e-12)
    # Between samples the haptic loop sees the same value, whatever the platform does.
    np.testing.assert_array_equal(odometry.held, held)


def test_odometry_noise_is_seeded_per_trial():
    cfg = SensingCfg(odometry_noise_m=0.002, odometry_quantum_m=1e-6)
    pose = np.zeros((2, 3))
    a = Odometry(cfg, np.array([3, 4]), pose, nsamples=10)
    b = Odometry(cfg, np.array([3, 9]), pose, nsamples=10)
    sa, sb = a.sample(pose, 0.0).copy(), b.sample(pose, 0.0).copy()
    np.testing.assert_array_equal(sa[0], sb[0])  # same seed, same noise, other trials aside
    assert not np.array_equal(sa[1], sb[1])
    assert 0 < np.abs(sa[:, :2]).max() < 5 * 0.002


def test_odometry_drift_grows_linearly():
    cfg = SensingCfg(odometry_drift_m_per_s=0.01, odometry_quantum_m=1e-9)
    odometry = Odometry(cfg, np.array([1]), np.zeros((1, 3)), nsamples=2)
    drifted = odometry.sample(np.zeros((1, 3)), 2.0)
    assert np.hypot(*drifted[0, :2]) == pytest.approx(0.02, abs=1e-8)
