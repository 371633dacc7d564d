import numpy as np
import pytest

from mhi_mujoco.platform import limit_speed, platform_command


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
