import numpy as np
import pytest

from mhi_mujoco.control.platform import (
    PlatformCfg,
    centring_error,
    limit_speed,
    platform_command,
    position_servo,
    velocity_command,
)
from mhi_mujoco.core.errors import ScenarioError


def test_limit_speed_scales_only_fast_rows():
    v = np.array([[3.0, 4.0], [0.1, 0.0]])
    out = limit_speed(v, np.array([0.5, 0.5]))
    np.testing.assert_allclose(out, [[0.3, 0.4], [0.1, 0.0]])


def test_platform_follows_the_end_effector_in_the_world_frame():
    # End-effector 2 cm ahead of the centre along the device's x; platform yawed 90°:
    # the platform must move along world +y at k · 0.02 m/s.
    command = platform_command(
        arm_position=np.array([[0.15, 0.0, -0.13]]),
        workspace_centre=np.array([0.13, 0, -0.13]),
        yaw_estimate=np.array([np.pi / 2]),
        yaw_reference=np.array([np.pi / 2]),
        tracking_gain=np.array([5.0]),
        yaw_gain=np.array([2.0]),
        max_speed=np.array([0.4]),
        max_yaw_rate=np.array([1.0]),
    )
    np.testing.assert_allclose(command, [[0.0, 0.1, 0.0]], atol=1e-12)


def test_the_velocity_law_is_that_of_the_centring_error():
    args = (np.array([[0.15, 0.01, -0.13]]), np.array([0.13, 0, -0.13]))
    yaw = (np.array([0.3]), np.array([0.1]))
    gains = (np.array([5.0]), np.array([2.0]), np.array([0.4]), np.array([1.0]))
    error = centring_error(*args, *yaw)
    np.testing.assert_array_equal(
        velocity_command(error, *gains), platform_command(*args, *yaw, *gains)
    )
    assert error[0, 2] == pytest.approx(-0.2)


def test_heading_error_is_wrapped():
    error = centring_error(
        np.zeros((1, 3)), np.zeros(3), np.array([np.pi - 0.01]), np.array([-np.pi + 0.01])
    )
    assert error[0, 2] == pytest.approx(0.02)


def test_platform_speed_never_exceeds_vm():
    command = platform_command(
        np.array([[0.5, 0.5, 0.0]]),
        np.zeros(3),
        np.zeros(1),
        np.zeros(1),
        np.array([50.0]),
        np.zeros(1),
        np.array([0.4]),
        np.ones(1),
    )
    assert np.linalg.norm(command[0, :2]) == pytest.approx(0.4)


def test_position_servo_is_a_pd_on_the_odometry():
    # 2 Hz, ζ = 0.5, 100 kg: 1 mm of error and 1 cm/s of measured speed along x.
    omega = 2 * np.pi * 2.0
    force = position_servo(
        error=np.array([[1e-3, 0.0, 0.0]]),
        odometry_velocity=np.array([[0.01, 0.0, 0.0]]),
        inertia=np.array([100.0, 100.0, 5.0]),
        bandwidth_hz=np.array([2.0]),
        damping_ratio=np.array([0.5]),
        max_speed=np.array([0.4]),
        max_yaw_rate=np.array([1.0]),
    )
    expected = 100.0 * (omega**2 * 1e-3 - 2 * 0.5 * omega * 0.01)
    np.testing.assert_allclose(force, [[expected, 0.0, 0.0]], rtol=1e-12)


def test_position_servo_error_saturates_at_vm_over_omega():
    omega = 2 * np.pi * 5.0
    force = position_servo(
        np.array([[1.0, 0.0, 3.0]]),  # a metre and 3 rad away
        np.zeros((1, 3)),
        np.array([150.0, 150.0, 7.0]),
        np.array([5.0]),
        np.array([0.7]),
        np.array([0.4]),
        np.array([1.0]),
    )
    np.testing.assert_allclose(force[0], [150.0 * omega * 0.4, 0.0, 7.0 * omega * 1.0])


@pytest.mark.parametrize(
    "field, value",
    [("control", "positon"), ("servo_bandwidth_hz", 0.0), ("servo_bandwidth_hz", 50.0),
     ("servo_damping_ratio", -1.0)],
)  # fmt: skip
def test_bad_platform_control_is_refused(field, value):
    with pytest.raises(ScenarioError, match=f"platform.{field}"):
        PlatformCfg(**{field: value})


def test_the_compiled_velocity_law_is_the_numpy_formula_to_the_bit():
    # The law in numpy (rotation, wrap, norm, limit, clip) against the compiled pass that
    # the controllers and these functions use, NaN rows included.
    rng = np.random.default_rng(5)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        arm, centre = rng.normal(0.0, 0.2, (n, 3)), np.array([0.13, 0.0, -0.13])
        yaw, reference = rng.normal(0.0, 5.0, n), rng.normal(0.0, 5.0, n)
        gains = [rng.uniform(0.0, 50.0, n), rng.uniform(0.0, 5.0, n)]
        limits = [rng.uniform(0.01, 1.0, n), rng.uniform(0.1, 2.0, n)]
        arm[0] = np.nan if rng.random() < 0.2 else arm[0]
        offset = arm - centre
        x = np.cos(yaw) * offset[:, 0] - np.sin(yaw) * offset[:, 1]
        y = np.sin(yaw) * offset[:, 0] + np.cos(yaw) * offset[:, 1]
        heading = yaw - reference
        wrapped = np.where(
            np.abs(heading) < np.pi,
            heading,
            heading - 2 * np.pi * np.ceil((heading - np.pi) / (2 * np.pi)),
        )
        error = np.column_stack([x, y, -wrapped])
        planar = gains[0][:, None] * error[:, :2]
        scale = np.minimum(1.0, limits[0] / np.maximum(np.linalg.norm(planar, axis=1), 1e-12))
        rate = np.clip(gains[1] * error[:, 2], -limits[1], limits[1])
        expected = np.column_stack([planar * scale[:, None], rate])
        np.testing.assert_array_equal(centring_error(arm, centre, yaw, reference), error)
        np.testing.assert_array_equal(velocity_command(error, *gains, *limits), expected)
        np.testing.assert_array_equal(
            platform_command(arm, centre, yaw, reference, *gains, *limits), expected
        )
        np.testing.assert_array_equal(limit_speed(planar, limits[0]), planar * scale[:, None])
