import numpy as np
import pytest

from mhi_mujoco.sensing.sensors import Odometry, SampleHold, SensingCfg, quantize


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


def test_encoders_quantize_the_current_arm_position_into_the_same_buffer():
    from mhi_mujoco.sensing.sensors import Encoders

    source = np.array([[0.0123456, -0.0000049, 0.0000051]])
    encoders = Encoders(source, 1e-5)
    reading = encoders.read()
    # 0.0123456 → 1235 quanta; −0.0000049 → −0 (under half a quantum); 0.0000051 → 1.
    np.testing.assert_allclose(reading, [[0.01235, 0.0, 0.00001]], atol=1e-15)
    source[0, 0] = 0.02
    assert encoders.read() is reading and reading[0, 0] == pytest.approx(0.02, abs=1e-15)


def test_odometry_reports_the_heading_wrapped_and_says_when_samples_are_new():
    cfg = SensingCfg()
    odometry = Odometry(cfg, np.array([0]), np.array([[0.0, 0.0, np.pi - 1e-4]]), 4)
    # π − 1e-4 rounds to 1800 heading quanta of 0.1°, i.e. exactly π: inside (−π, π].
    assert odometry.held[0, 2] == pytest.approx(np.pi, abs=1e-12)
    odometry.sample(np.array([[0.0, 0.0, np.pi + 0.002]]), 0.01)
    # π + 0.002 rounds to 1801 quanta = 180.1°, reported as −179.9°.
    assert odometry.held[0, 2] == pytest.approx(-np.pi + np.deg2rad(0.1), abs=1e-12)
    assert odometry.new[0] and odometry.time_s[0] == 0.01
    odometry.sample(np.array([[1.0, 0.0, 0.0]]), 0.02, missed=np.array([True]))
    assert not odometry.new[0] and odometry.time_s[0] == 0.01  # the held one stays
    assert odometry.held[0, 0] == 0.0


def test_odometry_without_wrap_reports_the_heading_as_it_is():
    cfg = SensingCfg(odometry_yaw_wrap=False)
    odometry = Odometry(cfg, np.array([0]), np.array([[0.0, 0.0, 4.0]]), 2)
    assert odometry.held[0, 2] == pytest.approx(4.0, abs=np.deg2rad(0.05))


def test_wheel_velocity_is_the_counted_travel_over_the_period():
    from mhi_mujoco.sensing.sensors import WheelVelocity

    cfg = SensingCfg(wheel_encoder_quantum_m=1e-5, wheel_encoder_yaw_quantum_rad=1e-4)
    start = np.array([[0.0, 0.0, 0.0]])
    wheel = WheelVelocity(cfg, 0.01, np.array([0]), start, 4)
    # 1.234 mm in 10 ms is 123 whole counts of 0.01 mm (the 0.004 mm rest is not yet
    # counted): 1.23 mm / 10 ms = 0.123 m/s; the heading 0.00123 rad is 12 counts.
    v = wheel.sample(np.array([[0.001234, -0.0005, 0.00123]]))
    np.testing.assert_allclose(v, [[0.123, -0.05, 0.12]], rtol=1e-9)
    assert wheel.new[0]
    # The rest is counted with the next period: 2.000 mm in all is 200 counts, 77 more.
    v = wheel.sample(np.array([[0.002, -0.0005, 0.00123]]))
    np.testing.assert_allclose(v, [[0.077, 0.0, 0.0]], atol=1e-12)


def test_wheel_period_defaults_to_the_odometry_period():
    from mhi_mujoco.sensing.timing import TimingCfg

    assert SensingCfg().wheel_period_s(TimingCfg()) == 0.01
    assert SensingCfg(wheel_velocity_period_s=0.002).wheel_period_s(TimingCfg()) == 0.002


def test_quantize_rounds_to_the_nearest_multiple_halves_to_even():
    from mhi_mujoco.sensing.sensors import quantize

    q = 0.5
    values = np.array([[0.24, 0.25, 0.26], [0.75, -0.25, -0.76]])
    # 0.25 / 0.5 = 0.5 and -0.25 / 0.5 = -0.5 round to 0 (even); 0.75 / 0.5 = 1.5 to 2.
    expected = np.array([[0.0, 0.0, 0.5], [1.0, -0.0, -1.0]])
    np.testing.assert_array_equal(quantize(values, q), expected)
    out = np.empty_like(values)
    assert quantize(values, q, out=out) is out
    np.testing.assert_array_equal(out, expected)


def test_the_encoders_read_what_quantize_gives_from_a_strided_view():
    from mhi_mujoco.sensing.sensors import Encoders, quantize

    data = np.random.default_rng(0).normal(size=(4, 7)) * 1e-2
    source = data[:, 2:5]  # a view into the simulator's sensor data, not contiguous
    reading = Encoders(source, 1e-5).read()
    np.testing.assert_array_equal(reading, quantize(source, 1e-5))
    assert np.abs(reading - source).max() <= 0.5e-5 + 1e-15


def test_dead_reckoned_odometry_errors_grow_with_distance_whatever_the_delay():
    # Straight along x at 1 m/s for 10 m, 0.01 rad of heading error per metre: the heading
    # is 0.1 rad off at the end and the position κL²/2 = 0.5 m to the side, whether the
    # samples report the pose now or a jittered 0–30 ms earlier.
    from mhi_mujoco.sensing.sensors import Odometry, SensingCfg

    cfg = SensingCfg(odometry_yaw_drift_rad_per_m=0.01, odometry_quantum_m=1e-6)
    rng = np.random.default_rng(1)
    ends = []
    for jitter in (0.0, 0.03):
        odometry = Odometry(cfg, np.array([0]), np.zeros((1, 3)), 1001, history_samples=6)
        odometry.reset(np.zeros((1, 3)))
        for i in range(1, 1001):
            t = i * 0.01
            odometry.advance(np.array([[t, 0.0, 0.0]]), t)
            age = rng.uniform(0, jitter)
            source = max(round((t - age) / 0.01), 0) * 0.01
            held = odometry.sample(np.array([[source, 0.0, 0.0]]), np.array([source]))
        ends.append(held[0].copy())
    for end in ends:
        assert end[2] == pytest.approx(0.1, abs=2e-3)
        assert end[1] == pytest.approx(0.5, rel=0.02)
        assert end[0] == pytest.approx(10.0 * np.sinc(0.1 / np.pi), abs=0.05)
