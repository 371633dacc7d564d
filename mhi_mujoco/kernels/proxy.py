"""The proxy (god-object) renderer's geometry and its step, compiled (numba).

The environment's haptic primitives (``rendering.environment``) and the proxy that slides
over them (``rendering.proxy``): signed distances, faces, the segment's first entry, the
constrained goal and the proxy's friction.
"""

from __future__ import annotations

import numba
import numpy as np

# ---- the proxy (god-object) renderer ---------------------------------------------------
#
# A haptic primitive is a convex solid (or a half-space) in its own frame: a world point
# x is pos + rot·l with l its local coordinates. Kinds and their sizes (MuJoCo's):
# a plane (the half-space below its local z = 0, MuJoCo's plane), a box (half sizes), a
# cylinder (radius, half height, along local z) and a capsule (radius, half length).
# A face is 2·axis (+) or 2·axis + 1 (−) of a box, 4 / 5 the top / bottom cap of a
# cylinder, 4 the plane's surface, and SIDE a curved surface (a cylinder's side, a
# capsule), whose tangent plane moves with the proxy.

PLANE, BOX, CYLINDER, CAPSULE = 0, 1, 2, 3
SIDE = 6
MAX_CONSTRAINTS = 3
_INF = 1e300
# A segment that starts this deep inside a solid is let out, not stopped [m]: only a
# proxy that got inside by accident starts there.
_START_DEPTH_M = 1e-6
# A crossing shorter than this along the segment is rounding, not an entry [m].
_CROSSING_M = 1e-12
# An entry must go deeper than this into a solid: shallower is rounding (grazing) [m].
_SURFACE_M = 1e-9
# A curved constraint is kept while the proxy is this close to its surface [m].
_CURVED_KEEP_M = 1e-3
# A flat face holds the proxy while it is over the face, with this margin [m].
_FACE_MARGIN_M = 1e-9


@numba.njit(cache=True)
def to_local(pos, rot, x0, x1, x2) -> tuple[float, float, float]:
    """World point → the primitive's frame: l = rotᵀ (x − pos)."""
    d0, d1, d2 = x0 - pos[0], x1 - pos[1], x2 - pos[2]
    return (
        rot[0, 0] * d0 + rot[1, 0] * d1 + rot[2, 0] * d2,
        rot[0, 1] * d0 + rot[1, 1] * d1 + rot[2, 1] * d2,
        rot[0, 2] * d0 + rot[1, 2] * d1 + rot[2, 2] * d2,
    )


@numba.njit(cache=True)
def to_world_vector(rot, l0, l1, l2):
    """A local direction in the world: rot·l."""
    return (
        rot[0, 0] * l0 + rot[0, 1] * l1 + rot[0, 2] * l2,
        rot[1, 0] * l0 + rot[1, 1] * l1 + rot[1, 2] * l2,
        rot[2, 0] * l0 + rot[2, 1] * l1 + rot[2, 2] * l2,
    )


@numba.njit(cache=True)
def signed_distance_local(kind, size, l0, l1, l2):
    """Signed distance of a local point to the primitive's surface [m], < 0 inside."""
    if kind == PLANE:
        return l2
    if kind == BOX:
        q0, q1, q2 = abs(l0) - size[0], abs(l1) - size[1], abs(l2) - size[2]
        outside = np.sqrt(max(q0, 0.0) ** 2 + max(q1, 0.0) ** 2 + max(q2, 0.0) ** 2)
        return outside + min(max(q0, max(q1, q2)), 0.0)
    if kind == CYLINDER:
        a = np.sqrt(l0 * l0 + l1 * l1) - size[0]
        b = abs(l2) - size[1]
        return min(max(a, b), 0.0) + np.sqrt(max(a, 0.0) ** 2 + max(b, 0.0) ** 2)
    c = min(max(l2, -size[1]), size[1])  # capsule: distance to its axis segment − r
    return np.sqrt(l0 * l0 + l1 * l1 + (l2 - c) ** 2) - size[0]


@numba.njit(cache=True)
def face_normal_local(kind, size, face, l0, l1, l2):
    """The outward normal of ``face`` at the local point l (for SIDE: at the surface
    point nearest l), in the primitive's frame."""
    if face == SIDE:
        if kind == CYLINDER:
            r = max(np.sqrt(l0 * l0 + l1 * l1), 1e-300)
            return l0 / r, l1 / r, 0.0
        c = min(max(l2, -size[1]), size[1])
        r = max(np.sqrt(l0 * l0 + l1 * l1 + (l2 - c) ** 2), 1e-300)
        return l0 / r, l1 / r, (l2 - c) / r
    if kind == PLANE:
        return 0.0, 0.0, 1.0
    axis, sign = face // 2, 1.0 - 2.0 * (face % 2)
    if axis == 0:
        return sign, 0.0, 0.0
    if axis == 1:
        return 0.0, sign, 0.0
    return 0.0, 0.0, sign


@numba.njit(cache=True)
def over_face(kind, size, face, l0, l1, l2):
    """Whether the local point lies over ``face`` (within its edges): a flat face holds
    the proxy only there. Curved faces and planes always do."""
    m = _FACE_MARGIN_M
    if face == SIDE or kind == PLANE:
        return True
    if kind == CYLINDER:
        return l0 * l0 + l1 * l1 <= (size[0] + m) ** 2
    axis = face // 2
    ok = True
    for k in range(3):
        if k != axis:
            value = l0 if k == 0 else (l1 if k == 1 else l2)
            ok = ok and abs(value) <= size[k] + m
    return ok


@numba.njit(cache=True)
def nearest_face(kind, size, l0, l1, l2, d0, d1, d2):
    """The face a segment starting on the surface (or just inside it) at the local point
    l and heading along d goes in through: the nearest face, and where faces tie (an
    edge, or the seam where two solids meet) the one d goes into most squarely."""
    if kind == PLANE:
        return 4
    if kind == CAPSULE:
        return SIDE
    if kind == CYLINDER:
        radial = np.sqrt(l0 * l0 + l1 * l1)
        side, cap = radial - size[0], abs(l2) - size[1]
        cap_face = 4 if l2 > 0.0 else 5
        if abs(side - cap) > _SURFACE_M:
            return SIDE if side > cap else cap_face
        into_side = (l0 * d0 + l1 * d1) / max(radial, 1e-300)
        into_cap = d2 if l2 > 0.0 else -d2
        return SIDE if into_side <= into_cap else cap_face
    q0, q1, q2 = abs(l0) - size[0], abs(l1) - size[1], abs(l2) - size[2]
    top = max(q0, max(q1, q2))
    best, face = _INF, 0
    for axis in range(3):
        q = q0 if axis == 0 else (q1 if axis == 1 else q2)
        if q < top - _SURFACE_M:
            continue
        value = l0 if axis == 0 else (l1 if axis == 1 else l2)
        heading = d0 if axis == 0 else (d1 if axis == 1 else d2)
        outward = 1.0 if value > 0.0 else -1.0
        if heading * outward < best:  # the most inward-going of the tied faces
            best, face = heading * outward, 2 * axis + (0 if value > 0.0 else 1)
    return face


@numba.njit(cache=True)
def _slab(a, d, h):
    """The interval of t where |a + t d| ≤ h."""
    if d == 0.0:
        if abs(a) <= h:
            return -_INF, _INF
        return _INF, -_INF
    ta, tb = (-h - a) / d, (h - a) / d
    return min(ta, tb), max(ta, tb)


@numba.njit(cache=True)
def _disc(a0, a1, a2, d0, d1, d2, r):
    """The interval of t where |a + t d| ≤ r (a ball about the origin; d2 = a2 = 0 for a
    cylinder's radial part)."""
    qa = d0 * d0 + d1 * d1 + d2 * d2
    qb = a0 * d0 + a1 * d1 + a2 * d2
    qc = a0 * a0 + a1 * a1 + a2 * a2 - r * r
    if qa < 1e-300:
        if qc <= 0.0:
            return -_INF, _INF
        return _INF, -_INF
    disc = qb * qb - qa * qc
    if disc < 0.0:
        return _INF, -_INF
    root = np.sqrt(disc)
    return (-qb - root) / qa, (-qb + root) / qa


@numba.njit(cache=True)
def line_interval(kind, size, a0, a1, a2, d0, d1, d2):
    """Where the line a + t d (local) is inside the primitive: (t0, t1, face), t0 > t1
    when it misses; ``face`` is the one the line enters through at t0."""
    if kind == PLANE:
        if d2 == 0.0:
            if a2 <= 0.0:
                return -_INF, _INF, 4
            return _INF, -_INF, 4
        t = -a2 / d2
        if d2 < 0.0:
            return t, _INF, 4
        return -_INF, t, 4
    if kind == BOX:
        t0, t1, face = -_INF, _INF, 0
        for axis in range(3):
            a = a0 if axis == 0 else (a1 if axis == 1 else a2)
            d = d0 if axis == 0 else (d1 if axis == 1 else d2)
            e, x = _slab(a, d, size[axis])
            if e > t0:
                t0, face = e, 2 * axis + (1 if d > 0.0 else 0)
            t1 = min(t1, x)
        return t0, t1, face
    if kind == CYLINDER:
        re, rx = _disc(a0, a1, 0.0, d0, d1, 0.0, size[0])
        ce, cx = _slab(a2, d2, size[1])
        if re >= ce:
            return re, min(rx, cx), SIDE
        return ce, min(rx, cx), 5 if d2 > 0.0 else 4
    # capsule: the union of its cylinder and its two end balls (one interval: convex)
    r, h = size[0], size[1]
    re, rx = _disc(a0, a1, 0.0, d0, d1, 0.0, r)
    ce, cx = _slab(a2, d2, h)
    t0, t1 = max(re, ce), min(rx, cx)
    for end in (-h, h):
        be, bx = _disc(a0, a1, a2 - end, d0, d1, d2, r)
        if be <= bx:
            if t0 > t1:
                t0, t1 = be, bx
            else:
                t0, t1 = min(t0, be), max(t1, bx)
    return t0, t1, SIDE


@numba.njit(cache=True)
def environment_distance(kinds, pos, rot, size, count, x0, x1, x2):
    """The signed distance of a world point to the nearest primitive [m] (< 0 inside
    one), and that primitive's index (−1 when there is none)."""
    best, which = _INF, -1
    for j in range(count):
        l0, l1, l2 = to_local(pos[j], rot[j], x0, x1, x2)
        d = signed_distance_local(kinds[j], size[j], l0, l1, l2)
        if d < best:
            best, which = d, j
    return best, which


@numba.njit(cache=True)
def _project(cn, cq, mask, m, g):
    """g projected on the planes of ``mask`` (n·p = n·q for each), or ok = False when
    they are parallel (no single point set)."""
    idx = np.empty(3, dtype=np.int64)
    k = 0
    for j in range(m):
        if mask & (1 << j):
            idx[k] = j
            k += 1
    out = np.empty(3)
    out[:] = g
    if k == 0:
        return True, out
    # p = g + Σ λ_j n_j with G λ = c − N g, G the normals' Gram matrix
    gram = np.zeros((3, 3))
    rhs = np.zeros(3)
    for r in range(k):
        nr = cn[idx[r]]
        rhs[r] = (nr[0] * (cq[idx[r], 0] - g[0]) + nr[1] * (cq[idx[r], 1] - g[1])
                  + nr[2] * (cq[idx[r], 2] - g[2]))  # fmt: skip
        for c in range(k):
            nc = cn[idx[c]]
            gram[r, c] = nr[0] * nc[0] + nr[1] * nc[1] + nr[2] * nc[2]
    lam = np.zeros(3)
    if k == 1:
        lam[0] = rhs[0] / gram[0, 0]
    elif k == 2:
        det = gram[0, 0] * gram[1, 1] - gram[0, 1] * gram[1, 0]
        if abs(det) < 1e-9:
            return False, out
        lam[0] = (rhs[0] * gram[1, 1] - gram[0, 1] * rhs[1]) / det
        lam[1] = (gram[0, 0] * rhs[1] - gram[1, 0] * rhs[0]) / det
    else:
        det = np.linalg.det(gram)
        if abs(det) < 1e-9:
            return False, out
        lam[:] = np.linalg.solve(gram, rhs)
    for r in range(k):
        for j in range(3):
            out[j] += lam[r] * cn[idx[r], j]
    return True, out


@numba.njit(cache=True)
def constrained_goal(cn, cq, m, g):
    """The point nearest g on the free side of every constraint plane (n·(p − q) ≥ 0,
    n outward): the god-object's goal. Every subset of the (at most three) planes is
    tried as the active set; the nearest feasible projection wins. Returns the point
    and the active set as a bit mask."""
    best, best_mask = _INF, 0
    goal = np.empty(3)
    goal[:] = g
    for mask in range(1 << m):
        ok, p = _project(cn, cq, mask, m, g)
        if not ok:
            continue
        feasible = True
        for j in range(m):
            side = (cn[j, 0] * (p[0] - cq[j, 0]) + cn[j, 1] * (p[1] - cq[j, 1])
                    + cn[j, 2] * (p[2] - cq[j, 2]))  # fmt: skip
            if side < -1e-12:
                feasible = False
        if not feasible:
            continue
        dist = (p[0] - g[0]) ** 2 + (p[1] - g[1]) ** 2 + (p[2] - g[2]) ** 2
        if dist < best:
            best, best_mask = dist, mask
            goal[:] = p
    return goal, best_mask


@numba.njit(cache=True)
def _keep(mask, m, cprim, cface, cn, cq):
    """Keep only the constraints of ``mask``, in order; returns their count."""
    k = 0
    for j in range(m):
        if mask & (1 << j):
            cprim[k], cface[k] = cprim[j], cface[j]
            cn[k, :], cq[k, :] = cn[j], cq[j]
            k += 1
    return k


@numba.njit(cache=True)
def _first_entry(kinds, pos, rot, size, count, cprim, m, p, t):
    """The first primitive the segment p → t enters (those of the constraints left
    out): (s, primitive, face), s in [0, 1], or primitive −1 when none."""
    best_s, best_j, best_face = 2.0, -1, 0
    length = np.sqrt((t[0] - p[0]) ** 2 + (t[1] - p[1]) ** 2 + (t[2] - p[2]) ** 2)
    if length == 0.0:
        return best_s, best_j, best_face
    for j in range(count):
        skip = False
        for c in range(m):
            if cprim[c] == j:
                skip = True
        if skip:
            continue
        a0, a1, a2 = to_local(pos[j], rot[j], p[0], p[1], p[2])
        b0, b1, b2 = to_local(pos[j], rot[j], t[0], t[1], t[2])
        t0, t1, face = line_interval(kinds[j], size[j], a0, a1, a2, b0 - a0, b1 - a1, b2 - a2)
        if t0 > t1 or t0 > 1.0 or t1 <= 0.0:
            continue
        s = max(t0, 0.0)
        e = min(t1, 1.0)
        if (e - s) * length <= _CROSSING_M:
            continue  # leaving: rounding, not an entry
        start = signed_distance_local(kinds[j], size[j], a0, a1, a2)
        if start < -_START_DEPTH_M:
            continue  # already deep inside: let it out
        # An entry must go deeper than rounding: a segment along a face, or across the
        # seam where two solids meet, only grazes them.
        deepest = 0.0
        for u in (0.5 * (s + e), e):
            l0, l1, l2 = a0 + u * (b0 - a0), a1 + u * (b1 - a1), a2 + u * (b2 - a2)
            deepest = min(deepest, signed_distance_local(kinds[j], size[j], l0, l1, l2))
        if deepest > -_SURFACE_M:
            continue
        if t0 < 0.0:  # it starts on the surface (or inside by rounding): that face
            face = nearest_face(kinds[j], size[j], a0, a1, a2, b0 - a0, b1 - a1, b2 - a2)
        if s < best_s:
            best_s, best_j, best_face = s, j, face
    return best_s, best_j, best_face


@numba.njit(cache=True)
def _refresh(kinds, pos, rot, size, m, cprim, cface, cn, cq, p):
    """The constraints at the proxy p: a flat face while p is over it, a curved one
    (its tangent plane at the surface point nearest p, moved there) while p is near
    it. Returns the count kept."""
    mask = 0
    for c in range(m):
        j, face = cprim[c], cface[c]
        l0, l1, l2 = to_local(pos[j], rot[j], p[0], p[1], p[2])
        if face == SIDE:
            d = signed_distance_local(kinds[j], size[j], l0, l1, l2)
            if d > _CURVED_KEEP_M:
                continue
            if kinds[j] == CYLINDER and abs(l2) > size[j, 1] + _FACE_MARGIN_M:
                continue  # past the rim: the side no longer holds it (a cap may)
            n0, n1, n2 = face_normal_local(kinds[j], size[j], face, l0, l1, l2)
            w0, w1, w2 = to_world_vector(rot[j], n0, n1, n2)
            cn[c, 0], cn[c, 1], cn[c, 2] = w0, w1, w2
            cq[c, 0], cq[c, 1], cq[c, 2] = p[0] - d * w0, p[1] - d * w1, p[2] - d * w2
        elif not over_face(kinds[j], size[j], face, l0, l1, l2):
            continue
        mask |= 1 << c
    return _keep(mask, m, cprim, cface, cn, cq)


# A sliding proxy whose slip is slower than this sticks again [m/s]: well below the
# centimetres to decimetres per second at which a hand slides along a surface, so that
# steady sliding stays at the kinetic cone, and far above rounding (1e-16 m of a
# coordinate of metres over TH = 1 ms is 1e-13 m/s), so that a stopped hand does stick.
STICK_SPEED_M_PER_S = 1e-3


@numba.njit(cache=True)
def _friction(cn, cq, p, goal, x, mu_static, mu_kinetic, sliding, period):
    """Two-state friction on one constraint, the friction-cone proxy of Salisbury et al.
    1995 with Hayward & Armstrong 2000's memory of stick or slip: ``goal`` (the
    frictionless goal on the plane) is moved, in place, to where friction holds the
    proxy; returns the new state (True: sliding).

    r is the proxy's offset from the frictionless goal in the plane and d the depth of
    x below it [m]. Sticking, the proxy stays while |r| ≤ μs·d; past the static cone it
    breaks away: it slides, dragged to the kinetic cone |r| = μk·d behind the goal.
    Sliding, it is dragged to |r| = μk·d each tick while |r| > μk·d, and sticks again
    when its slip, the distance it moved in the plane over the haptic period
    ``period`` [s], is slower than ``STICK_SPEED_M_PER_S``, or when the goal is back
    inside the kinetic cone (|r| ≤ μk·d: the motion stopped or reversed), where it
    does not move. A stateless rule, re-testing the static cone every tick, sticks and
    slips in turn during steady sliding: a sawtooth between μk and μs."""
    n = cn[0]
    depth = n[0] * (goal[0] - x[0]) + n[1] * (goal[1] - x[1]) + n[2] * (goal[2] - x[2])
    side = n[0] * (p[0] - cq[0, 0]) + n[1] * (p[1] - cq[0, 1]) + n[2] * (p[2] - cq[0, 2])
    r = np.empty(3)
    for j in range(3):
        r[j] = (p[j] - side * n[j]) - goal[j]
    size = np.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    cone = (mu_kinetic if sliding else mu_static) * depth
    if size <= cone or size == 0.0:
        for j in range(3):
            goal[j] += r[j]  # it stays
        return False
    scale = mu_kinetic * depth / size
    for j in range(3):
        goal[j] += r[j] * scale
    # This tick's slip is (|r| − μk·d) towards the goal; a breakaway always slides.
    return not sliding or size - mu_kinetic * depth >= STICK_SPEED_M_PER_S * period


# A pass on a curved surface that moves the proxy less than this has settled [m²].
_SETTLED_M2 = 1e-24
# Passes of one tick's proxy update: each either meets a surface or reaches the goal.
_PASSES = 12


@numba.njit(cache=True)
def proxy_one(
    kinds, pos, rot, size, count, x, p, m, cprim, cface, cn, cq, mu_s, mu_k, sliding, period
):  # fmt: skip
    """One tick of the god-object (Zilles & Salisbury 1995) for one trial, in place: the
    proxy p moves towards the device point x as far as the surfaces let it, sliding on
    up to three constraint planes (Ruspini et al. 1997's active set): a segment that
    would enter a primitive stops at its surface, whose tangent plane joins the
    constraints; a constraint the goal pulls away from is released. On a single
    constraint held from the tick before, friction (``_friction``) moves the goal
    first, given the state ``sliding`` and the haptic period ``period`` [s]. Returns
    the count of constraints left and the new state (False unless friction ran and one
    constraint is left: a contact lost, new or at an edge starts sticking)."""
    m = _refresh(kinds, pos, rot, size, m, cprim, cface, cn, cq, p)
    held = m == 1  # a contact that goes on: friction applies to it
    slides = False
    for _ in range(_PASSES):
        goal, mask = constrained_goal(cn, cq, m, x)
        m = _keep(mask, m, cprim, cface, cn, cq)
        rubbed = held and m == 1 and mu_s > 0.0
        if rubbed:
            slides = _friction(cn, cq, p, goal, x, mu_s, mu_k, sliding, period)
        held = False
        s, j, face = _first_entry(kinds, pos, rot, size, count, cprim, m, p, goal)
        if j < 0:
            moved = (p[0] - goal[0]) ** 2 + (p[1] - goal[1]) ** 2 + (p[2] - goal[2]) ** 2
            p[:] = goal
            before = m
            m = _refresh(kinds, pos, rot, size, m, cprim, cface, cn, cq, p)
            curved = False
            for c in range(m):
                curved = curved or cface[c] == SIDE
            if m == before and (not curved or rubbed or moved < _SETTLED_M2):
                break  # every constraint still holds where the proxy is (a curved
                # one once its tangent plane has settled, or when friction holds it)
            continue
        for k in range(3):
            p[k] += s * (goal[k] - p[k])
        if m == MAX_CONSTRAINTS:
            break  # pinned: three independent planes fix the point
        l0, l1, l2 = to_local(pos[j], rot[j], p[0], p[1], p[2])
        n0, n1, n2 = face_normal_local(kinds[j], size[j], face, l0, l1, l2)
        w0, w1, w2 = to_world_vector(rot[j], n0, n1, n2)
        cprim[m], cface[m] = j, face
        cn[m, 0], cn[m, 1], cn[m, 2] = w0, w1, w2
        cq[m, 0], cq[m, 1], cq[m, 2] = p[0], p[1], p[2]
        m += 1
    return m, slides and m == 1


@numba.njit(cache=True)
def proxy_rows(
    ee, kinds, pos, rot, size, count, proxy, ncon, cprim, cface, cn, cq,
    mu_static, mu_kinetic, sliding, period,
):  # fmt: skip
    """``proxy_one`` for every trial (each with its own primitives, (n, P, ...)), its
    friction state ``sliding`` (n,) bool updated in place; ``period``: TH [s]."""
    for i in range(ee.shape[0]):
        ncon[i], sliding[i] = proxy_one(
            kinds[i], pos[i], rot[i], size[i], count[i], ee[i], proxy[i], ncon[i],
            cprim[i], cface[i], cn[i], cq[i], mu_static[i], mu_kinetic[i], sliding[i],
            period,
        )  # fmt: skip


@numba.njit(cache=True)
def proxy_force_rows(
    ee, last_ee, proxy, ncon, cn, kinds, pos, rot, size, count,
    stiffness, damping, limit, period, depth, force,
):  # fmt: skip
    """The proxy's force on the device point, every trial, in place:

        F = K (p − x) − B P ẋ,

    P the projection on the active constraints' normals (the damping acts on the
    constrained directions only), ẋ = (x − x(previous tick)) / TH; a force that would
    pull into the surface (F·(p − x) ≤ 0) is none, and |F| is saturated at the limit.
    On one plane this is the wall's law exactly. ``depth`` is |p − x| in contact and
    minus the distance to the nearest surface outside (the wall's signed Δ)."""
    for i in range(ee.shape[0]):
        m = ncon[i]
        e0, e1, e2 = proxy[i, 0] - ee[i, 0], proxy[i, 1] - ee[i, 1], proxy[i, 2] - ee[i, 2]
        if m == 0:
            d, _ = environment_distance(
                kinds[i], pos[i], rot[i], size[i], count[i], ee[i, 0], ee[i, 1], ee[i, 2]
            )
            depth[i] = -d
            force[i, 0], force[i, 1], force[i, 2] = 0.0, 0.0, 0.0
        else:
            depth[i] = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            f0, f1, f2 = stiffness[i] * e0, stiffness[i] * e1, stiffness[i] * e2
            if damping[i] != 0.0:
                v0 = (ee[i, 0] - last_ee[i, 0]) / period
                v1 = (ee[i, 1] - last_ee[i, 1]) / period
                v2 = (ee[i, 2] - last_ee[i, 2]) / period
                # Gram–Schmidt over the active normals: P v = Σ (u·v) u
                basis = np.zeros((3, 3))
                k = 0
                for c in range(m):
                    u0, u1, u2 = cn[i, c, 0], cn[i, c, 1], cn[i, c, 2]
                    for b in range(k):
                        dot = u0 * basis[b, 0] + u1 * basis[b, 1] + u2 * basis[b, 2]
                        u0, u1, u2 = (
                            u0 - dot * basis[b, 0],
                            u1 - dot * basis[b, 1],
                            u2 - dot * basis[b, 2],
                        )
                    size_u = np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
                    if size_u > 1e-9:
                        basis[k, 0], basis[k, 1], basis[k, 2] = (
                            u0 / size_u,
                            u1 / size_u,
                            u2 / size_u,
                        )
                        k += 1
                for b in range(k):
                    dot = v0 * basis[b, 0] + v1 * basis[b, 1] + v2 * basis[b, 2]
                    f0 -= damping[i] * dot * basis[b, 0]
                    f1 -= damping[i] * dot * basis[b, 1]
                    f2 -= damping[i] * dot * basis[b, 2]
            if f0 * e0 + f1 * e1 + f2 * e2 <= 0.0:
                f0, f1, f2 = 0.0, 0.0, 0.0  # it would pull: a surface only pushes
            size_f = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            if size_f > limit[i]:
                scale = limit[i] / size_f
                f0, f1, f2 = f0 * scale, f1 * scale, f2 * scale
            force[i, 0], force[i, 1], force[i, 2] = f0, f1, f2
        last_ee[i, 0], last_ee[i, 1], last_ee[i, 2] = ee[i, 0], ee[i, 1], ee[i, 2]


@numba.njit(cache=True)
def environment_distance_rows(points, kinds, pos, rot, size, count, distance, which):
    """``environment_distance`` of every row of ``points`` (k, 3), in place."""
    for r in range(points.shape[0]):
        distance[r], which[r] = environment_distance(
            kinds, pos, rot, size, count, points[r, 0], points[r, 1], points[r, 2]
        )
