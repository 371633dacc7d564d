"""The proxy (god-object) renderer against cases computed by hand: a plane (where it is
the wall's law), a box's face and its convex edge, the concave edge and the corner where
two and three surfaces meet, a thin wall crossed at speed, curved surfaces, friction
(sticking, breakaway, steady sliding at the kinetic cone, sticking again) and the force
limit."""

from __future__ import annotations

import numpy as np
import pytest

from mhi_mujoco.kernels import BOX, CAPSULE, CYLINDER, PLANE, STICK_SPEED_M_PER_S
from mhi_mujoco.rendering.environment import Primitives, signed_distance, wall_plane
from mhi_mujoco.rendering.proxy import ProxyRenderer
from mhi_mujoco.rendering.wall import WallRenderer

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


def _renderer(primitives, limit=100.0, damping=0.0) -> ProxyRenderer:
    return ProxyRenderer([primitives], [K], [damping], [limit], TH)


def _walk(renderer, start, end, steps):
    """Move the device point in a straight line; return the last force."""
    renderer.reset(np.array([start], dtype=float))
    force = None
    for x in np.linspace(start, end, steps):
        force = renderer.render(np.array([x], dtype=float)).copy()
    return force[0]


@pytest.mark.slow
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


MU_S, MU_K = 0.5, 0.3
DEPTH = 0.01  # [m]


def _floor_pressed(stiffness=K, depth=DEPTH, trials=1) -> ProxyRenderer:
    """A floor (solid below z = 0) with μs = 0.5, μk = 0.3, x̂E pressed ``depth`` into it."""
    floor = _primitives((PLANE, [0, 0, 0], [0, 0, 0]))
    renderer = ProxyRenderer(
        [floor] * trials, [stiffness] * trials, [0.0] * trials, [100.0] * trials, TH,
        [MU_S] * trials, [MU_K] * trials,
    )  # fmt: skip
    renderer.reset(np.tile([0.0, 0.0, 0.01], (trials, 1)))
    for z in np.linspace(0.01, -depth, 20):
        renderer.render(np.tile([0.0, 0.0, z], (trials, 1)))
    return renderer


def _slide(renderer, ys, depth=DEPTH):
    """Move x̂E along y at ``depth`` through ``ys``; per tick: the tangential force
    pulling back (−F_y) and the normal one (F_z) [N], the proxy's y [m] and the state."""
    tangential, normal, proxy, sliding = [], [], [], []
    for y in ys:
        force = renderer.render(np.array([[0.0, y, -depth]]))[0]
        tangential.append(-force[1])
        normal.append(force[2])
        proxy.append(renderer.proxy[0, 1])
        sliding.append(bool(renderer.sliding[0]))
    return np.array(tangential), np.array(normal), np.array(proxy), np.array(sliding)


def test_friction_sticks_within_the_static_cone_then_slides_at_the_kinetic_one():
    renderer = _floor_pressed()
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.0, 0.0], atol=1e-12)
    # 4 mm sideways: inside the static cone (0.5 × 10 mm): the proxy stays, the force
    # pulls back along the surface.
    tangential, normal, proxy, sliding = _slide(renderer, np.linspace(0.0, 0.004, 10))
    np.testing.assert_allclose(proxy, 0.0, atol=1e-12)
    np.testing.assert_allclose([tangential[-1], normal[-1]], [K * 0.004, K * DEPTH], atol=1e-9)
    assert not sliding.any()
    # On to 40 mm at 0.4 mm a tick: the proxy sticks until the offset passes the static
    # cone (5 mm), then breaks away and slides at the kinetic one (3 mm) behind, every
    # tick after (the stateless rule stuck again after every slip).
    ys = np.linspace(0.004, 0.04, 91)[1:]
    tangential, normal, proxy, sliding = _slide(renderer, ys)
    offsets = ys - proxy
    breakaway = int(np.argmax(sliding))
    assert 0 < breakaway < len(ys) - 20  # it stuck first, then slid for 20 ticks or more
    np.testing.assert_allclose(proxy[:breakaway], 0.0, atol=1e-12)
    assert offsets[:breakaway].max() <= MU_S * DEPTH + 1e-12
    assert ys[breakaway] > MU_S * DEPTH
    assert sliding[breakaway:].all()
    np.testing.assert_allclose(offsets[breakaway:], MU_K * DEPTH, atol=1e-12)
    np.testing.assert_allclose(tangential, K * offsets, atol=1e-9)  # F_t = K·|r|
    np.testing.assert_allclose(normal, K * DEPTH, atol=1e-9)


def test_steady_sliding_holds_the_kinetic_cone_every_tick_within_2_percent():
    # 10 mm deep, K = 600 N/m, then sideways at 0.1 m/s for 2 s (2000 ticks).
    renderer = _floor_pressed(stiffness=600.0)
    tangential, normal, _, sliding = _slide(renderer, 0.1 * TH * np.arange(1, 2001))
    breakaway = int(np.argmax(sliding))
    assert 0 < breakaway < 100  # 5 mm at 0.1 mm a tick: after 50 ticks
    ratio = tangential[breakaway:] / normal[breakaway:]
    # Every tick μk within 2 % (the law gives it to rounding; the stateless rule swept
    # 0.30 to 0.50, a sawtooth that broke this at 19 ticks in 20).
    np.testing.assert_allclose(ratio, MU_K, rtol=0.02)
    # No buzz: the tangential force's peak-to-peak under 2 % of μk·F_n (the stateless
    # rule's was (μs − μk)·K·d = 1.2 N at 50 Hz, 67 % of μk·F_n = 1.8 N).
    assert np.ptp(tangential[breakaway:]) < 0.02 * MU_K * 600.0 * DEPTH
    assert sliding[breakaway:].all()


@pytest.mark.parametrize(
    ("speed", "depth"),  # [m/s], [m]; the stateless rule's mean ratios: 0.40, 0.40, 0.39, 0.38
    [(0.02, 0.01), (0.1, 0.01), (0.1, 0.004), (0.5, 0.01)],
)
def test_steady_sliding_mean_ratio_is_mu_k_not_the_stateless_sawtooths(speed, depth):
    renderer = _floor_pressed(depth=depth)
    ticks = round(0.1 / (speed * TH))  # 10 cm of travel
    tangential, normal, _, _ = _slide(renderer, speed * TH * np.arange(1, ticks + 1), depth)
    steady = slice(ticks // 2, None)  # well after breakaway (μs·d = 5 mm at most)
    ratio = tangential[steady] / normal[steady]
    # μk within 2 % (the stateless rule's mean, 0.38 to 0.40, is 27 % off or more).
    assert ratio.mean() == pytest.approx(MU_K, rel=0.02)
    assert ratio.max() == pytest.approx(MU_K, rel=0.02)


def test_breakaway_comes_at_the_static_cone_on_a_tilted_wall():
    # A tilted wall, x̂E pressed 10 mm in, then pulled along a diagonal of the wall at
    # 10 µm a tick (0.01 m/s): the largest pull before the first slip is μs·K·d less one
    # step's K·10 µm at most (0.2 %), and the pull right after it is μk·K·d.
    normal = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])  # into the wall
    along = np.cross(normal, [1.0, 0.0, 0.0])
    along /= np.linalg.norm(along)
    point, step = np.array([0.2, -0.1, 0.4]), 1e-5  # [m]
    renderer = ProxyRenderer([wall_plane(point, normal)], [K], [0.0], [100.0], TH, [MU_S], [MU_K])
    _walk(renderer, point - 0.01 * normal, point + DEPTH * normal, 20)
    pulls, pushes, sliding = [], [], []
    for s in step * np.arange(1, 801):  # 8 mm
        force = renderer.render((point + DEPTH * normal + s * along)[None])[0]
        pulls.append(-force @ along)
        pushes.append(-force @ normal)
        sliding.append(bool(renderer.sliding[0]))
    pulls, sliding = np.array(pulls), np.array(sliding)
    breakaway = int(np.argmax(sliding))
    assert breakaway > 0
    before = pulls[:breakaway].max()
    top = MU_S * K * DEPTH
    assert top - K * step - 1e-9 <= before <= top + 1e-9  # 1e-9 N: rounding
    assert pulls[breakaway] == pytest.approx(MU_K * K * DEPTH, rel=1e-9)  # rounding
    np.testing.assert_allclose(pushes, K * DEPTH, rtol=1e-9)  # the normal force, K·d
    assert sliding[breakaway:].all()


def test_after_sliding_the_proxy_sticks_again_and_needs_the_static_cone_to_slip():
    renderer = _floor_pressed()
    # Slide to y = 20 mm at 0.1 m/s: the proxy 3 mm behind (the kinetic cone).
    _, _, proxy, sliding = _slide(renderer, np.linspace(0.0, 0.02, 201)[1:])
    assert sliding[-1]
    held = proxy[-1]
    assert held == pytest.approx(0.02 - MU_K * DEPTH, abs=1e-12)
    # Stop (x̂E held for 0.1 s): it sticks at once and does not move; the pull stays μk·K·d.
    tangential, _, proxy, sliding = _slide(renderer, np.full(100, 0.02))
    assert not sliding.any()
    np.testing.assert_allclose(proxy, held, atol=1e-15)
    np.testing.assert_allclose(tangential, MU_K * K * DEPTH, rtol=1e-9)
    # On again at 10 µm a tick: it stays until the offset passes the static cone, 2 mm
    # further (not at once, at the kinetic cone), then slides.
    ys = 0.02 + 1e-5 * np.arange(1, 401)
    _, _, proxy, sliding = _slide(renderer, ys)
    breakaway = int(np.argmax(sliding))
    np.testing.assert_allclose(proxy[:breakaway], held, atol=1e-15)
    assert ys[breakaway] - held > MU_S * DEPTH >= ys[breakaway - 1] - held - 1e-12
    np.testing.assert_allclose(ys[breakaway:] - proxy[breakaway:], MU_K * DEPTH, atol=1e-12)
    # Reversed at 10 µm a tick: it sticks at once and stays while the offset, now
    # shrinking and then the other way, is inside the static cone (8 mm of travel),
    # then slides with the proxy 3 mm ahead.
    held, start = proxy[-1], ys[-1]
    ys = start - 1e-5 * np.arange(1, 1001)
    _, _, proxy, sliding = _slide(renderer, ys)
    breakaway = int(np.argmax(sliding))
    assert not sliding[:breakaway].any()
    np.testing.assert_allclose(proxy[:breakaway], held, atol=1e-15)
    assert held - ys[breakaway] > MU_S * DEPTH >= held - ys[breakaway - 1] - 1e-12
    np.testing.assert_allclose(proxy[breakaway:] - ys[breakaway:], MU_K * DEPTH, atol=1e-12)


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_slip_slower_than_the_stick_speed_sticks_again(factor):
    # Sliding at 0.1 m/s, then creeping at half (or twice) STICK_SPEED_M_PER_S: below
    # it the proxy sticks after the first slow tick and stays (the offset then grows by
    # 25 µm at most in 50 ticks, far inside the static cone); above it it slides on.
    renderer = _floor_pressed()
    _slide(renderer, np.linspace(0.0, 0.01, 101)[1:])
    assert renderer.sliding[0]
    speed = factor * STICK_SPEED_M_PER_S
    ys = 0.01 + speed * TH * np.arange(1, 51)
    _, _, proxy, sliding = _slide(renderer, ys)
    if factor < 1.0:
        assert not sliding.any()
        np.testing.assert_allclose(proxy[1:], proxy[0], atol=1e-15)
    else:
        assert sliding.all()
        np.testing.assert_allclose(ys - proxy, MU_K * DEPTH, atol=1e-12)


def test_the_friction_state_is_per_trial_and_a_new_contact_starts_sticking():
    renderer = _floor_pressed(trials=2)
    # Trial 0 slides at 0.1 m/s, trial 1 stays: only trial 0 slides.
    for y in np.linspace(0.0, 0.01, 101)[1:]:
        renderer.render(np.array([[0.0, y, -DEPTH], [0.0, 0.0, -DEPTH]]))
    np.testing.assert_array_equal(renderer.sliding, [True, False])
    # Out of contact and back: sticking again, so the next slip needs the static cone.
    renderer.render(np.array([[0.0, 0.01, 0.001], [0.0, 0.0, -DEPTH]]))
    np.testing.assert_array_equal(renderer.contacts, [0, 1])
    np.testing.assert_array_equal(renderer.sliding, [False, False])
    # reset clears it too.
    for y in np.linspace(0.0, 0.01, 101)[1:]:
        renderer.render(np.array([[0.0, y, -DEPTH], [0.0, 0.0, -DEPTH]]))
    assert renderer.sliding[0]
    renderer.reset(np.array([[0.0, 0.0, 0.01], [0.0, 0.0, 0.01]]))
    np.testing.assert_array_equal(renderer.sliding, [False, False])


def test_sliding_into_a_wall_lets_friction_go_at_the_edge():
    # A floor and a wall (solid for y > 0.03): sliding along the floor 10 mm deep into
    # the wall, the proxy meets it; on two constraints friction does not apply and the
    # state is sticking (a later single contact starts sticking).
    room = _primitives((PLANE, [0, 0, 0], [0, 0, 0]), (BOX, [0, 0.53, 0], [1, 0.5, 1]))
    renderer = ProxyRenderer([room], [K], [0.0], [100.0], TH, [MU_S], [MU_K])
    _walk(renderer, [0.0, 0.0, 0.01], [0.0, 0.0, -DEPTH], 20)
    for y in np.linspace(0.0, 0.02, 201)[1:]:
        renderer.render(np.array([[0.0, y, -DEPTH]]))
    assert renderer.sliding[0] and renderer.contacts[0] == 1
    contacts, sliding = [], []
    for y in np.linspace(0.02, 0.04, 201)[1:]:
        renderer.render(np.array([[0.0, y, -DEPTH]]))
        contacts.append(renderer.contacts[0])
        sliding.append(bool(renderer.sliding[0]))
    contacts, sliding = np.array(contacts), np.array(sliding)
    assert contacts[0] == 1 and contacts[-1] == 2  # it met the wall on the way
    assert not sliding[contacts == 2].any()  # from the very tick it met it
    np.testing.assert_allclose(renderer.proxy[0], [0.0, 0.03, 0.0], atol=1e-12)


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
