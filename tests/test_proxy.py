"""The proxy (god-object) renderer against cases computed by hand: a plane (where it is
the wall's law), a box's face and its convex edge, the concave edge and the corner where
two and three surfaces meet, a thin wall crossed at speed, curved surfaces, friction
and the force limit."""

from __future__ import annotations

import numpy as np
import pytest

from mhi_mujoco.environment import Primitives, wall_plane
from mhi_mujoco.kernels import BOX, CAPSULE, CYLINDER, PLANE
from mhi_mujoco.proxy import ProxyRenderer, signed_distance
from mhi_mujoco.wall import WallRenderer

K = 1000.0  # [N/m]
TH = 1e-3


def _primitives(*solids) -> Primitives:
    """Primitives from (kind, centre, half sizes) with their axes along the world's."""
    kinds = np.array([s[0] for s in solids])
    return Primitives(
        kinds=kinds,
        pos=np.array([s[1] for s in solids], dtype=float),
        rot=np.tile(np.eye(3), (len(solids), 1, 1)),
        size=np.array([s[2] for s in solids], dtype=float),
        names=tuple(f"p{i}" for i in range(len(solids))),
        rgba=np.ones((len(solids), 4)),
    )


def _renderer(primitives, limit=100.0, damping=0.0, mu_s=0.0, mu_k=0.0) -> ProxyRenderer:
    return ProxyRenderer([primitives], [K], [damping], [limit], TH, [mu_s], [mu_k])


def _walk(renderer, start, end, steps):
    """Move the device point in a straight line; return the last force."""
    renderer.reset(np.array([start], dtype=float))
    force = None
    for x in np.linspace(start, end, steps):
        force = renderer.render(np.array([x], dtype=float)).copy()
    return force[0]


def test_on_one_plane_the_proxy_is_the_walls_law_to_1e_9():
    rng = np.random.default_rng(3)
    n = 6
    angle = rng.uniform(-np.pi, np.pi, n)
    normal = np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=1)
    point = rng.uniform(-3, 3, (n, 3))
    stiffness = rng.uniform(300, 1500, n)
    damping = np.array([0.0, 0.0, 1.0, 2.0, 5.0, 0.5])  # [N·s/m]
    limit = np.array([12.0, 3.0, 12.0, 12.0, 4.0, 12.0])
    wall = WallRenderer(point, normal, stiffness, damping, limit, TH)
    proxy = ProxyRenderer(
        [wall_plane(p, v) for p, v in zip(point, normal, strict=True)],
        stiffness, damping, limit, TH,
    )  # fmt: skip
    x = point - 0.01 * normal
    wall.reset(x)
    proxy.reset(x)
    worst_force = worst_depth = 0.0
    in_contact = 0
    for i in range(4000):  # in and out of the wall, and along it
        x = x + 4e-4 * np.sin(i / 60.0) * normal + rng.normal(0, 2e-4, (n, 3))
        f_wall, f_proxy = wall.render(x).copy(), proxy.render(x).copy()
        worst_force = max(worst_force, np.abs(f_wall - f_proxy).max())
        worst_depth = max(worst_depth, np.abs(wall.depth - proxy.depth).max())
        in_contact += int((wall.depth > 0).sum())
    assert in_contact > 2000  # the comparison covered contact, saturation included
    assert worst_force < 1e-9
    assert worst_depth < 1e-12


def test_a_box_face_holds_the_proxy_and_its_convex_edge_lets_it_go():
    box = _primitives((BOX, [0, 0, 0], [0.1, 0.1, 0.1]))  # top face z = 0.1
    renderer = _renderer(box)
    # From above into the top face, 10 mm deep: the proxy on the face above x.
    force = _walk(renderer, [0.05, 0.0, 0.12], [0.05, 0.0, 0.09], 20)
    np.testing.assert_allclose(renderer.proxy[0], [0.05, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(force, [0.0, 0.0, K * 0.01], atol=1e-9)
    assert renderer.contacts[0] == 1
    # Sideways beyond the side face x = 0.1 (still below the top): out of the box, so no
    # force, and the proxy rejoins x (no sticking to the top face's extended plane).
    for x in np.linspace(0.05, 0.12, 30):
        force = renderer.render(np.array([[x, 0.0, 0.09]])).copy()[0]
    np.testing.assert_allclose(force, 0.0, atol=1e-12)
    np.testing.assert_allclose(renderer.proxy[0], [0.12, 0.0, 0.09], atol=1e-12)
    assert renderer.contacts[0] == 0


def test_two_walls_meeting_hold_the_proxy_on_their_edge():
    # Two walls, solid for x > 0 and for y > 0: the room's corner line is the z axis.
    walls = _primitives((BOX, [0.5, 0, 0], [0.5, 1, 1]), (BOX, [0, 0.5, 0], [1, 0.5, 1]))
    renderer = _renderer(walls)
    x = np.array([0.01, 0.02, 0.3])
    force = _walk(renderer, [-0.05, -0.04, 0.3], x, 40)
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(force, K * (np.array([0.0, 0.0, 0.3]) - x), atol=1e-9)
    assert renderer.contacts[0] == 2
    # Back out of one wall only: the other keeps pushing, the proxy slides off the edge.
    force = renderer.render(np.array([[-0.02, 0.02, 0.3]])).copy()[0]
    np.testing.assert_allclose(renderer.proxy[0], [-0.02, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(force, [0.0, -K * 0.02, 0.0], atol=1e-9)
    assert renderer.contacts[0] == 1


def test_three_surfaces_pin_the_proxy_in_the_corner():
    # Two walls and a floor (a plane, solid below z = 0): a corner of the room.
    corner = _primitives(
        (BOX, [0.5, 0, 0.5], [0.5, 1, 1]),
        (BOX, [0, 0.5, 0.5], [1, 0.5, 1]),
        (PLANE, [0, 0, 0], [0, 0, 0]),
    )
    renderer = _renderer(corner)
    x = np.array([0.01, 0.015, -0.02])
    force = _walk(renderer, [-0.05, -0.05, 0.05], x, 50)
    np.testing.assert_allclose(renderer.proxy[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(force, -K * x, atol=1e-9)
    assert renderer.contacts[0] == 3


def test_a_thin_wall_crossed_at_speed_is_not_popped_through():
    # A 10 mm wall (faces x = 0 and x = 0.01); x goes 30 mm beyond it at 2 m/s, 2 mm a tick.
    wall = _primitives((BOX, [0.005, 0, 0], [0.005, 1, 1]))
    renderer = _renderer(wall)
    renderer.reset(np.array([[-0.02, 0.0, 0.0]]))
    for x in np.arange(-0.02, 0.0401, 0.002):
        force = renderer.render(np.array([[x, 0.0, 0.0]])).copy()[0]
        assert renderer.proxy[0, 0] <= 0.0  # never past the front face
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(force, [-K * 0.04, 0.0, 0.0], atol=1e-9)
    # A penalty renderer pushing out of the nearest face would push x out at the back,
    # the wrong way: the signed distance there is that of the back face.
    distance, _ = signed_distance(wall, np.array([0.008, 0.0, 0.0]))
    assert distance == pytest.approx(-0.002)
    # And in one jump from in front to behind: stopped at the front face too.
    renderer.reset(np.array([[-0.02, 0.0, 0.0]]))
    force = renderer.render(np.array([[0.03, 0.0, 0.0]])).copy()[0]
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(force, [-K * 0.03, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("kind", [CYLINDER, CAPSULE])
def test_on_a_curved_surface_the_proxy_is_the_nearest_surface_point(kind):
    # A vertical cylinder (or capsule) of radius 0.1 about the z axis; x 10 mm inside it.
    solid = _primitives((kind, [0, 0, 0], [0.1, 0.5, 0]))
    renderer = _renderer(solid)
    direction = np.array([np.cos(0.7), np.sin(0.7), 0.0])
    x = 0.09 * direction
    force = _walk(renderer, 0.15 * direction, x, 30)
    np.testing.assert_allclose(renderer.proxy[0], 0.1 * direction, atol=1e-9)
    np.testing.assert_allclose(force, K * 0.01 * direction, atol=1e-6)
    # Sliding round it, still 10 mm deep: the proxy follows the curved surface.
    for angle in np.linspace(0.7, 1.2, 200):
        x = 0.09 * np.array([np.cos(angle), np.sin(angle), 0.0])
        renderer.render(x[None])
    distance, _ = signed_distance(solid, renderer.proxy[0])
    assert abs(distance) < 1e-7
    np.testing.assert_allclose(renderer.proxy[0], x / 0.9, atol=1e-6)


def test_friction_sticks_within_the_static_cone_then_slips_at_the_kinetic_one():
    floor = _primitives((PLANE, [0, 0, 0], [0, 0, 0]))
    renderer = _renderer(floor, mu_s=0.5, mu_k=0.3)
    _walk(renderer, [0.0, 0.0, 0.01], [0.0, 0.0, -0.01], 20)  # 10 mm deep
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.0, 0.0], atol=1e-12)
    # 4 mm sideways: inside the static cone (0.5 × 10 mm): the proxy stays, the force
    # pulls back along the surface.
    for y in np.linspace(0.0, 0.004, 10):
        force = renderer.render(np.array([[0.0, y, -0.01]])).copy()[0]
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(force, [0.0, -K * 0.004, K * 0.01], atol=1e-9)
    # On to 40 mm: stick–slip. The proxy sticks until the offset reaches the static cone
    # (5 mm), then slips to the kinetic one (3 mm) behind, and sticks again.
    offsets, moved = [], []
    for y in np.linspace(0.004, 0.04, 90)[1:]:
        before = renderer.proxy[0, 1]
        force = renderer.render(np.array([[0.0, y, -0.01]])).copy()[0]
        offsets.append(y - renderer.proxy[0, 1])
        moved.append(renderer.proxy[0, 1] != before)
        assert force[2] == pytest.approx(K * 0.01)
        assert -force[1] == pytest.approx(K * offsets[-1])
    offsets, moved = np.array(offsets), np.array(moved)
    assert offsets.max() <= 0.005 + 1e-12
    np.testing.assert_allclose(offsets[moved], 0.003, atol=1e-12)  # every slip ends at μk
    assert moved.sum() >= 5 and (~moved).sum() >= 20  # slips between sticks


def test_the_force_is_saturated_and_never_pulls():
    floor = _primitives((PLANE, [0, 0, 0], [0, 0, 0]))
    renderer = _renderer(floor, limit=5.0, damping=50.0)
    force = _walk(renderer, [0.0, 0.0, 0.01], [0.0, 0.0, -0.02], 30)
    assert np.linalg.norm(force) == pytest.approx(5.0)
    # Leaving fast: the damping term would pull (K Δ − B Δ̇ < 0), so there is no force.
    force = renderer.render(np.array([[0.0, 0.0, -0.001]])).copy()[0]
    assert renderer.contacts[0] == 1
    np.testing.assert_allclose(force, 0.0, atol=1e-12)


def test_a_proxy_starting_on_a_face_by_rounding_takes_that_face():
    # The room's south wall (its face y = 0 from x = −0.1 to 4.1). The proxy is left on
    # that face a rounding error inside it, and x slides along the face: the segment
    # starts "inside", where its entry face is undefined; the face it is on must be
    # taken (not the far end x = −0.1, which would stop the proxy from sliding on).
    wall = _primitives((BOX, [2.0, -0.05, 1.2], [2.1, 0.05, 1.2]))
    renderer = _renderer(wall)
    renderer.reset(np.array([[3.979778311077450, -5.551115123125783e-17, 0.76997]]))
    renderer.render(np.array([[3.9800285599167657, -5.551115123125783e-17, 0.76997]]))
    force = renderer.render(np.array([[3.99, -1e-4, 0.77]])).copy()[0]
    np.testing.assert_allclose(renderer.proxy[0], [3.99, 0.0, 0.77], atol=1e-12)
    np.testing.assert_allclose(force, [0.0, K * 1e-4, 0.0], atol=1e-9)


def test_the_proxy_slides_across_the_seam_of_two_panels():
    # Two 1 cm panels side by side (faces y = 0, the seam at x = 2), x̂E pressed 10.5 mm
    # in, behind both: the proxy slides from one panel's face to the other's (neither
    # stuck at the seam, where the second panel's end face meets the first's face, nor
    # through to the back).
    panels = _primitives(
        (BOX, [1.0, -0.005, 0.0], [1.0, 0.005, 1.0]), (BOX, [3.0, -0.005, 0.0], [1.0, 0.005, 1.0])
    )
    renderer = _renderer(panels)
    renderer.reset(np.array([[1.5, 0.05, 0.0]]))
    for x in np.linspace(1.5, 2.5, 1001):
        renderer.render(np.array([[x, -0.0105, 0.0]]))
        assert renderer.proxy[0, 1] == pytest.approx(0.0, abs=1e-12)
        assert renderer.proxy[0, 0] == pytest.approx(x, abs=1e-12)


def test_past_a_cylinders_rim_its_side_lets_go_and_its_top_holds():
    # A wide, low cylinder (a round table top: radius 0.4 m, 4 cm thick): pressed on its
    # side, then the hand rises above the rim and presses down on the top.
    top = _primitives((CYLINDER, [0, 0, 0], [0.4, 0.02, 0]))
    renderer = _renderer(top)
    _walk(renderer, [0.45, 0.0, 0.01], [0.398, 0.0, 0.01], 30)
    np.testing.assert_allclose(renderer.proxy[0], [0.4, 0.0, 0.01], atol=1e-9)
    # Above the rim (free space, 0.5 mm over the top): no force.
    force = _walk(renderer, [0.398, 0.0, 0.01], [0.398, 0.0, 0.0205], 30)
    np.testing.assert_allclose(force, 0.0, atol=1e-12)
    assert renderer.contacts[0] == 0
    # Down onto the top, 3 mm deep: the top pushes up.
    for z in np.linspace(0.0205, 0.017, 30):
        force = renderer.render(np.array([[0.398, 0.0, z]])).copy()[0]
    np.testing.assert_allclose(renderer.proxy[0], [0.398, 0.0, 0.02], atol=1e-12)
    np.testing.assert_allclose(force, [0.0, 0.0, K * 0.003], atol=1e-9)
