import numpy as np

from mhi_mujoco.pose import compose, rotate_z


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
