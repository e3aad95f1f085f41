"""Primitive geometric tests (CSE169 review, "Collisions": segment vs. triangle,
pair reduction) as ``@wp.func`` for the narrow phase, plus batch kernels that
evaluate each over arrays (the public host API in :mod:`warpanim.sim.rigid.collide`).

Conventions: triangles are closed (a point on an edge or a vertex is inside);
segments are closed, ``x(t) = a + t (b - a)`` with ``t`` in ``[0, 1]``; rays are
``o + t d`` with ``t >= 0``; every length is in the caller's unit (m).
Degenerate inputs have defined answers, listed in each docstring.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

EPS = wp.constant(1.0e-7)  # relative tolerance for "zero" (float32 ulp scale)


@wp.func
def inside_triangle(x: wp.vec3, v0: wp.vec3, v1: wp.vec3, v2: wp.vec3, n: wp.vec3, tol: float) -> bool:
    """The course's edge tests: ``x`` is inside when ``(x - v_i) . (n x (v_j - v_i)) >= -tol``
    for all three edges (``n`` the unnormalised face normal ``(v1-v0) x (v2-v0)``).
    ``tol`` is an area-scaled tolerance so points on an edge or vertex count as inside."""
    e0 = wp.dot(x - v0, wp.cross(n, v1 - v0))
    e1 = wp.dot(x - v1, wp.cross(n, v2 - v1))
    e2 = wp.dot(x - v2, wp.cross(n, v0 - v2))
    return e0 >= -tol and e1 >= -tol and e2 >= -tol


@wp.func
def segment_segment_2d_t(a: wp.vec3, b: wp.vec3, c: wp.vec3, d: wp.vec3, n: wp.vec3) -> float:
    """Parameter ``t`` on ``ab`` where it crosses ``cd`` (both in the plane with normal ``n``),
    or ``-1`` when they do not cross (parallel in-plane segments return -1 unless they overlap,
    then the first overlap point)."""
    u = b - a
    w = d - c
    denom = wp.dot(wp.cross(u, w), n)
    scale = wp.length(u) * wp.length(w) * wp.length(n)
    if wp.abs(denom) <= EPS * scale:
        # parallel: collinear overlap only
        r = c - a
        if wp.length(wp.cross(r, u)) > 1.0e-5 * (wp.length(r) + wp.length(u)) * wp.length(u):
            return -1.0
        uu = wp.dot(u, u)
        if uu == 0.0:
            return -1.0
        t0 = wp.dot(c - a, u) / uu
        t1 = wp.dot(d - a, u) / uu
        lo = wp.min(t0, t1)
        hi = wp.max(t0, t1)
        if hi < 0.0 or lo > 1.0:
            return -1.0
        return wp.max(lo, 0.0)
    r = c - a
    t = wp.dot(wp.cross(r, w), n) / denom
    s = wp.dot(wp.cross(r, u), n) / denom
    tol = 1.0e-6
    if t >= -tol and t <= 1.0 + tol and s >= -tol and s <= 1.0 + tol:
        return wp.clamp(t, 0.0, 1.0)
    return -1.0


@wp.func
def segment_triangle(a: wp.vec3, b: wp.vec3, v0: wp.vec3, v1: wp.vec3, v2: wp.vec3):
    """Does segment ``ab`` meet triangle ``v0 v1 v2``? Returns ``(hit, t, x)``.

    The course's method: signed distances ``d_a = (a - v0) . n``, ``d_b = (b - v0) . n``;
    reject when both are on one side; otherwise ``x = (d_a b - d_b a) / (d_a - d_b)``
    and the three inside-edge tests. Degenerate cases:

    - a zero-area triangle (collinear or repeated vertices) never hits;
    - a segment lying in the triangle's plane (parallel, ``d_a = d_b = 0``) hits at
      the smallest ``t`` of the segment's in-plane overlap with the closed triangle;
    - a zero-length segment hits when its point is on the closed triangle (``t = 0``);
    - a crossing on an edge or a vertex counts as a hit.
    """
    n = wp.cross(v1 - v0, v2 - v0)
    nn = wp.length(n)
    miss = wp.vec3(0.0)
    scale = wp.max(wp.max(wp.length(v1 - v0), wp.length(v2 - v0)), wp.length(v2 - v1))
    if nn <= EPS * scale * scale:
        return False, -1.0, miss
    nu = n / nn
    da = wp.dot(a - v0, nu)
    db = wp.dot(b - v0, nu)
    ptol = 1.0e-6 * (scale + wp.length(b - a))  # plane tolerance (m)
    edge_tol = 1.0e-6 * nn * scale
    if wp.abs(da) <= ptol and wp.abs(db) <= ptol:
        # coplanar (parallel) segment
        if inside_triangle(a, v0, v1, v2, n, edge_tol):
            return True, 0.0, a
        best = 2.0
        te = segment_segment_2d_t(a, b, v0, v1, nu)
        if te >= 0.0:
            best = wp.min(best, te)
        te = segment_segment_2d_t(a, b, v1, v2, nu)
        if te >= 0.0:
            best = wp.min(best, te)
        te = segment_segment_2d_t(a, b, v2, v0, nu)
        if te >= 0.0:
            best = wp.min(best, te)
        if best <= 1.0:
            return True, best, a + best * (b - a)
        return False, -1.0, miss
    if (da > ptol and db > ptol) or (da < -ptol and db < -ptol):
        return False, -1.0, miss
    t = float(0.0)
    if wp.abs(da) <= ptol:
        t = 0.0
    elif wp.abs(db) <= ptol:
        t = 1.0
    else:
        t = da / (da - db)
    x = a + t * (b - a)
    if inside_triangle(x, v0, v1, v2, n, edge_tol):
        return True, t, x
    return False, -1.0, miss


@wp.func
def ray_box(o: wp.vec3, d: wp.vec3, lo: wp.vec3, hi: wp.vec3):
    """Slab test of the ray ``o + t d`` (``t >= 0``) against the axis-aligned box ``[lo, hi]``.

    Returns ``(hit, t_enter, t_exit)``; ``t_enter`` is 0 when ``o`` is inside. Degenerate:
    a direction component of 0 (ray parallel to a slab) hits only when ``o`` is within that
    slab (inclusive, so a ray along a face hits); a zero direction hits (``t = 0``) only when
    ``o`` is in the closed box; a ray through an edge or vertex hits with ``t_enter = t_exit``.
    """
    tmin = float(0.0)
    tmax = float(1.0e30)
    for k in range(3):
        if d[k] == 0.0:
            if o[k] < lo[k] or o[k] > hi[k]:
                return False, -1.0, -1.0
        else:
            inv = 1.0 / d[k]
            t0 = (lo[k] - o[k]) * inv
            t1 = (hi[k] - o[k]) * inv
            if t0 > t1:
                tmp = t0
                t0 = t1
                t1 = tmp
            tmin = wp.max(tmin, t0)
            tmax = wp.min(tmax, t1)
    if tmin > tmax:
        return False, -1.0, -1.0
    return True, tmin, tmax


@wp.func
def closest_point_segment(p: wp.vec3, a: wp.vec3, b: wp.vec3) -> wp.vec3:
    """Closest point to ``p`` on the closed segment ``ab`` (``a`` when the segment has zero length)."""
    ab = b - a
    l2 = wp.dot(ab, ab)
    if l2 == 0.0:
        return a
    t = wp.clamp(wp.dot(p - a, ab) / l2, 0.0, 1.0)
    return a + t * ab


@wp.func
def closest_point_triangle(p: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> wp.vec3:
    """Closest point to ``p`` on the closed triangle ``abc`` by Voronoi regions (Ericson,
    *Real-Time Collision Detection* 5.1.5): vertex, edge, then face regions. A zero-area
    triangle (collinear or repeated vertices) returns the closest point on its three edges."""
    ab = b - a
    ac = c - a
    n = wp.cross(ab, ac)
    scale = wp.max(wp.dot(ab, ab), wp.dot(ac, ac))
    if wp.dot(n, n) <= 1.0e-12 * scale * scale:
        q0 = closest_point_segment(p, a, b)
        q1 = closest_point_segment(p, b, c)
        q2 = closest_point_segment(p, c, a)
        best = q0
        if wp.length_sq(p - q1) < wp.length_sq(p - best):
            best = q1
        if wp.length_sq(p - q2) < wp.length_sq(p - best):
            best = q2
        return best
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return a
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return a + (d1 / (d1 - d3)) * ab
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return a + (d2 / (d2 - d6)) * ac
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b)
    den = 1.0 / (va + vb + vc)
    return a + ab * (vb * den) + ac * (vc * den)


@wp.func
def closest_points_segments(p1: wp.vec3, q1: wp.vec3, p2: wp.vec3, q2: wp.vec3):
    """Closest points of segments ``p1 q1`` and ``p2 q2`` (Ericson 5.1.9); returns
    ``(s, t, c1, c2)``. Parallel segments take ``s`` from the clamp of ``t = 0``'s
    projection (one of the closest pairs); zero-length segments reduce to point tests."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = wp.dot(d1, d1)
    e = wp.dot(d2, d2)
    f = wp.dot(d2, r)
    s = float(0.0)
    t = float(0.0)
    tiny = 1.0e-20
    if a <= tiny and e <= tiny:
        return 0.0, 0.0, p1, p2
    if a <= tiny:
        s = 0.0
        t = wp.clamp(f / e, 0.0, 1.0)
    else:
        c = wp.dot(d1, r)
        if e <= tiny:
            t = 0.0
            s = wp.clamp(-c / a, 0.0, 1.0)
        else:
            b = wp.dot(d1, d2)
            denom = a * e - b * b
            if denom > 1.0e-6 * a * e:
                s = wp.clamp((b * f - c * e) / denom, 0.0, 1.0)
            else:
                # parallel: midpoint of the overlap for a stable, symmetric answer
                t0 = wp.clamp(-c / a, 0.0, 1.0)
                t1 = wp.clamp((b - c) / a, 0.0, 1.0)
                s = 0.5 * (t0 + t1)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = wp.clamp(-c / a, 0.0, 1.0)
            elif t > 1.0:
                t = 1.0
                s = wp.clamp((b - c) / a, 0.0, 1.0)
    return s, t, p1 + s * d1, p2 + t * d2


# -- batch kernels (the public host API) --------------------------------------------------
@wp.kernel
def segment_triangle_batch(
    a: wp.array(dtype=wp.vec3),
    b: wp.array(dtype=wp.vec3),
    v0: wp.array(dtype=wp.vec3),
    v1: wp.array(dtype=wp.vec3),
    v2: wp.array(dtype=wp.vec3),
    hit: wp.array(dtype=wp.int32),
    t: wp.array(dtype=float),
    x: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    h, ti, xi = segment_triangle(a[i], b[i], v0[i], v1[i], v2[i])
    hit[i] = wp.where(h, 1, 0)
    t[i] = ti
    x[i] = xi


@wp.kernel
def ray_box_batch(
    o: wp.array(dtype=wp.vec3),
    d: wp.array(dtype=wp.vec3),
    lo: wp.array(dtype=wp.vec3),
    hi: wp.array(dtype=wp.vec3),
    hit: wp.array(dtype=wp.int32),
    t0: wp.array(dtype=float),
    t1: wp.array(dtype=float),
):
    i = wp.tid()
    h, a, b = ray_box(o[i], d[i], lo[i], hi[i])
    hit[i] = wp.where(h, 1, 0)
    t0[i] = a
    t1[i] = b


@wp.kernel
def closest_point_triangle_batch(
    p: wp.array(dtype=wp.vec3),
    a: wp.array(dtype=wp.vec3),
    b: wp.array(dtype=wp.vec3),
    c: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    q[i] = closest_point_triangle(p[i], a[i], b[i], c[i])


@wp.kernel
def closest_points_segments_batch(
    p1: wp.array(dtype=wp.vec3),
    q1: wp.array(dtype=wp.vec3),
    p2: wp.array(dtype=wp.vec3),
    q2: wp.array(dtype=wp.vec3),
    c1: wp.array(dtype=wp.vec3),
    c2: wp.array(dtype=wp.vec3),
):
    i = wp.tid()
    s, t, x1, x2 = closest_points_segments(p1[i], q1[i], p2[i], q2[i])
    c1[i] = x1
    c2[i] = x2
