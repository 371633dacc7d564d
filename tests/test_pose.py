import numpy as np
import pytest

from mhi_mujoco.core.pose import compose, rotate_cs, rotate_z, wrap_angle


def test_rotate_z_quarter_turn():
    np.testing.assert_allclose(
        rotate_z(np.array([[1.0, 0.0, 2.0]]), np.array([np.pi / 2])), [[0.0, 1.0, 2.0]], atol=1e-15
    )


def test_compose_rotates_before_translating():
    # A point 0.3 m ahead of a platform at (1, 2) facing +y lies at (1, 2.3).
    world = compose(np.array([[1.0, 2.0, np.pi / 2]]), 0.05, np.array([[0.3, 0.0, 0.8]]))
    np.testing.assert_allclose(world, [[1.0, 2.3, 0.85]], atol=1e-12)


def test_heading_error_moves_the_estimate_by_lever_times_angle():
    local = np.array([[0.33, 0.0, 0.0]])
    a = compose(np.zeros((1, 3)), 0.0, local)
    b = compose(np.array([[0.0, 0.0, 1e-3]]), 0.0, local)
    np.testing.assert_allclose(np.linalg.norm(b - a), 0.33e-3, rtol=1e-6)


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (np.pi, np.pi),  # (−π, π]: π stays, −π becomes π
        (-np.pi, np.pi),
        (np.pi + 0.1, -np.pi + 0.1),
        (-np.pi - 0.1, np.pi - 0.1),
        (7 * np.pi / 2, -np.pi / 2),
    ],
)
def test_wrap_angle_lands_in_minus_pi_to_pi(angle, wrapped):
    assert wrap_angle(np.array([angle]))[0] == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angle_leaves_angles_inside_untouched_to_the_bit():
    angles = np.linspace(-3.1, 3.1, 1001)
    np.testing.assert_array_equal(wrap_angle(angles), angles)


def test_rotate_cs_with_the_negated_sine_is_the_inverse_rotation():
    rng = np.random.default_rng(1)
    vector, yaw = rng.normal(size=(5, 3)), rng.uniform(-4, 4, 5)
    turned = rotate_z(vector, yaw)
    back = rotate_cs(turned, np.cos(yaw), -np.sin(yaw))
    np.testing.assert_allclose(back, vector, atol=1e-12)


def test_rotate_cs_takes_one_angle_for_every_vector():
    vectors = np.array([[1.0, 0.0, 3.0], [0.0, 2.0, -1.0]])
    turned = rotate_cs(vectors, np.cos(np.pi / 2), np.sin(np.pi / 2))
    np.testing.assert_allclose(turned, [[0.0, 1.0, 3.0], [-2.0, 0.0, -1.0]], atol=1e-15)


def test_compose_takes_one_pose_for_every_point():
    local = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.5]])
    world = compose(np.array([[1.0, 2.0, np.pi / 2]]), 0.1, local)
    np.testing.assert_allclose(world, [[1.0, 3.0, 0.1], [0.0, 2.0, 0.6]], atol=1e-15)
