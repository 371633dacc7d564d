import numpy as np
import pytest

from mhi_mujoco.core.errors import ScenarioError
from mhi_mujoco.rendering.wall import WallCfg, penetration, wall_force

N = np.array([[0.0, 1.0, 0.0]])


def force(depth, rate=0.0, k=500.0, b=0.0, limit=12.0):
    return wall_force(
        np.array([depth]), np.array([rate]), N, np.array([k]), np.array([b]), np.array([limit])
    )


def test_penetration_is_positive_inside_the_wall():
    wall_point = np.array([[0.0, 1.0, 0.0]])
    assert penetration(np.array([[5.0, 1.002, 3.0]]), wall_point, N) == pytest.approx([0.002])
    assert penetration(np.array([[0.0, 0.99, 0.0]]), wall_point, N) == pytest.approx([-0.01])


def test_no_force_outside_the_wall():
    np.testing.assert_array_equal(force(-0.001), [[0.0, 0.0, 0.0]])


def test_force_is_stiffness_times_penetration_against_the_normal():
    # 0.5 N/mm × 4 mm = 2 N, pushing out (−n).
    np.testing.assert_allclose(force(0.004), [[0.0, -2.0, 0.0]])


def test_damping_adds_to_the_spring():
    # 500 N/m × 2 mm + 20 N·s/m × 0.05 m/s = 1 + 1 = 2 N.
    np.testing.assert_allclose(force(0.002, rate=0.05, b=20.0), [[0.0, -2.0, 0.0]])


def test_a_wall_never_pulls():
    np.testing.assert_array_equal(force(0.001, rate=-1.0, b=20.0), [[0.0, 0.0, 0.0]])


def test_force_saturates_at_the_device_limit():
    np.testing.assert_allclose(force(0.1), [[0.0, -12.0, 0.0]])


def test_paper_units_convert_to_si():
    wall = WallCfg(stiffness_n_per_mm=0.863, damping_n_s_per_mm=0.002)
    assert wall.stiffness_n_per_m == pytest.approx(863.0)
    assert wall.damping_n_s_per_m == pytest.approx(2.0)
    np.testing.assert_allclose(WallCfg(normal_angle_deg=90).normal, [0, 1, 0], atol=1e-15)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("stiffness_n_per_mm", -0.5),
        ("stiffness_n_per_mm", 0.0),
        ("damping_n_s_per_mm", -1.0),
        ("force_limit_n", 0.0),
        ("distance_m", -0.1),
    ],
)
def test_bad_wall_values_name_the_field(field, value):
    with pytest.raises(ScenarioError, match=rf"wall\.{field} = "):
        WallCfg(**{field: value})


def test_the_renderer_applies_the_wall_law_to_the_estimate():
    from mhi_mujoco.rendering.wall import WallRenderer

    normal = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    renderer = WallRenderer(
        np.zeros((2, 3)), normal, np.array([500.0, 500.0]), np.array([0.0, 0.0]),
        np.array([12.0, 1.0]), 0.001,
    )  # fmt: skip
    renderer.reset(np.zeros((2, 3)))
    # 2 mm inside at 500 N/m: 1 N against the normal; the second is 4 mm in, 2 N, but
    # saturates at its 1 N limit.
    force = renderer.render(np.array([[0.002, 5.0, 0.0], [0.0, 0.004, 0.0]]))
    np.testing.assert_allclose(force, [[-1.0, 0, 0], [0, -1.0, 0]], atol=1e-12)
    np.testing.assert_allclose(renderer.depth, [0.002, 0.004], atol=1e-15)


def test_the_renderer_damps_with_the_penetration_rate():
    from mhi_mujoco.rendering.wall import WallRenderer

    renderer = WallRenderer(
        np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]]), np.array([500.0]), np.array([100.0]),
        np.array([12.0]), 0.001,
    )  # fmt: skip
    renderer.reset(np.array([[0.001, 0.0, 0.0]]))
    # From 1 mm to 1.1 mm in 1 ms: 0.1 m/s × 100 N·s/m = 10 N, plus 500 × 0.0011 = 0.55 N.
    force = renderer.render(np.array([[0.0011, 0.0, 0.0]]))
    np.testing.assert_allclose(force, [[-10.55, 0, 0]], rtol=1e-9)
