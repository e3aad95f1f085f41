"""Narrow phase for rigid bodies: contact points per candidate pair.

Every pair ``(a, b)`` (``b < 0``: ground plane ``-1 - b``) writes up to
:data:`MAX_PAIR_CONTACTS` contacts into its slots ``4 p .. 4 p + 3``: a world
point (midway between the surfaces), a unit normal pointing from ``b`` to ``a``
(``a`` is pushed along ``+n``), the signed separation (m; negative =
penetration) and a feature id that stays the same while the same features
touch (the warm-start key). Contacts are made while the separation is below
``margin`` (speculative contacts).

Exact: sphere/box/capsule/cylinder/mesh-vertex against planes; sphere-sphere,
sphere-box, sphere-capsule, capsule-capsule (two points when parallel);
box-box by the separating-axis test over 15 axes with a clipped face manifold
(Sutherland-Hodgman of the incident face against the reference face, reduced to
4 points of largest area) or one edge-edge point. Approximate (say so):
box-capsule samples the capsule's end spheres and its closest point to the box;
a cylinder against bodies collides as its capsule; a mesh against anything
tests the other shape's sample points (sphere centre, box corners, capsule end
spheres, mesh vertices) against ``wp.Mesh`` closest points with signs, and its
own vertices against the other shape: vertex-face contacts only, no edge-edge.

Box-box runs as named steps: :func:`sat_face_axes` and :func:`sat_edge_axes` (the
separating-axis test), then :func:`edge_edge_contacts`, or :func:`incident_face`,
:func:`incident_polygon`, :func:`clip_to_reference_face` (Sutherland-Hodgman) and
:func:`reduce_manifold`. The kernels take their arrays as bundles: the pairs as a
:class:`~warpanim.kernels.sim.rigid.arrays.PairList`, the bodies' shapes and poses as a
:class:`BodyShapes`, each pair's slots as a :class:`PairSlots`, and the compacted
contacts go out as a :class:`~warpanim.kernels.sim.rigid.arrays.ContactList`.
"""

import warp as wp

from ..geometry.primitives import closest_point_segment, closest_points_segments
from .arrays import ContactList, PairList

wp.set_module_options({"enable_backward": False})

SPHERE = wp.constant(0)
BOX = wp.constant(1)
CAPSULE = wp.constant(2)
CYLINDER = wp.constant(3)
MESH = wp.constant(4)
MAX_PAIR_CONTACTS = wp.constant(4)

vec8 = wp.types.vector(length=8, dtype=float)
ivec8 = wp.types.vector(length=8, dtype=wp.int32)


@wp.struct
class PairSlots:
    """The narrow phase's output per candidate pair ``p``: ``ncon[p]`` contacts in the slots
    ``4 p .. 4 p + 3`` of ``point`` (world, m), ``normal`` (unit, from b to a), ``sep`` (m)
    and ``feature``."""

    ncon: wp.array(dtype=wp.int32)
    point: wp.array(dtype=wp.vec3)
    normal: wp.array(dtype=wp.vec3)
    sep: wp.array(dtype=float)
    feature: wp.array(dtype=wp.int32)


@wp.struct
class BodyShapes:
    """Per body: the shape (``type``, ``size``: radius / half extents / radius and half
    height, ``mesh`` id) from the model and the pose (``x`` m, ``q`` xyzw) from the state."""

    type: wp.array(dtype=wp.int32)
    size: wp.array(dtype=wp.vec3)
    mesh: wp.array(dtype=wp.uint64)
    x: wp.array(dtype=wp.vec3)
    q: wp.array(dtype=wp.quat)


@wp.func
def add_contact(out: PairSlots, pair: int, p: wp.vec3, n: wp.vec3, sep: float, feat: int):
    """Append a contact to the pair's slots, or replace the shallowest when all 4 are used."""
    slot0 = pair * MAX_PAIR_CONTACTS
    k = out.ncon[pair]
    if k < MAX_PAIR_CONTACTS:
        s = slot0 + k
        out.ncon[pair] = k + 1
    else:
        s = slot0
        for m in range(1, MAX_PAIR_CONTACTS):
            if out.sep[slot0 + m] > out.sep[s]:
                s = slot0 + m
        if sep >= out.sep[s]:
            return
    out.point[s] = p
    out.normal[s] = n
    out.sep[s] = sep
    out.feature[s] = feat


@wp.func
def any_perp(n: wp.vec3) -> wp.vec3:
    a = wp.vec3(1.0, 0.0, 0.0)
    if wp.abs(n[0]) > 0.6:
        a = wp.vec3(0.0, 1.0, 0.0)
    return wp.normalize(wp.cross(n, a))


@wp.func
def capsule_ends(x: wp.vec3, q: wp.quat, half: float):
    ax = wp.quat_rotate(q, wp.vec3(0.0, half, 0.0))
    return x - ax, x + ax


@wp.func
def box_point_penetration(p_local: wp.vec3, h: wp.vec3):
    """Closest surface point of a box (half-extents ``h``) to a local point, the outward
    normal there (box frame) and the signed distance (negative inside)."""
    q = wp.vec3(wp.clamp(p_local[0], -h[0], h[0]), wp.clamp(p_local[1], -h[1], h[1]), wp.clamp(p_local[2], -h[2], h[2]))
    d = p_local - q
    dl = wp.length(d)
    if dl > 0.0:
        return q, d / dl, dl
    # inside: the face of least penetration
    best = int(0)
    bd = h[0] - wp.abs(p_local[0])
    for k in range(1, 3):
        dk = h[k] - wp.abs(p_local[k])
        if dk < bd:
            bd = dk
            best = k
    nrm = wp.vec3(0.0)
    s = wp.where(p_local[best] >= 0.0, 1.0, -1.0)
    nrm[best] = s
    q = p_local
    q[best] = s * h[best]
    return q, nrm, -bd


# -- against a plane -----------------------------------------------------------------
@wp.func
def plane_point(
    p: wp.vec3,
    r: float,
    pl: wp.vec4,
    margin: float,
    feat: int,
    out: PairSlots,
    pair: int,
):
    n = wp.vec3(pl[0], pl[1], pl[2])
    d = wp.dot(p, n) - pl[3] - r
    if d < margin:
        add_contact(out, pair, p - n * (r + 0.5 * d), n, d, feat)


@wp.func
def collide_plane(
    typ: int,
    size: wp.vec3,
    mesh: wp.uint64,
    x: wp.vec3,
    q: wp.quat,
    pl: wp.vec4,
    margin: float,
    out: PairSlots,
    pair: int,
):
    if typ == SPHERE:
        plane_point(x, size[0], pl, margin, 0, out, pair)
    elif typ == BOX:
        for k in range(8):
            c = wp.vec3(
                wp.where((k & 1) != 0, size[0], -size[0]),
                wp.where((k & 2) != 0, size[1], -size[1]),
                wp.where((k & 4) != 0, size[2], -size[2]),
            )
            plane_point(x + wp.quat_rotate(q, c), 0.0, pl, margin, k, out, pair)
    elif typ == CAPSULE:
        p0, p1 = capsule_ends(x, q, size[1])
        plane_point(p0, size[0], pl, margin, 0, out, pair)
        plane_point(p1, size[0], pl, margin, 1, out, pair)
    elif typ == CYLINDER:
        # rim points: per cap the lowest rim point and 4 rim points at quarter turns (the 4 deepest kept)
        n = wp.vec3(pl[0], pl[1], pl[2])
        nl = wp.quat_rotate_inv(q, n)
        lo = wp.vec3(-nl[0], 0.0, -nl[2])
        ll = wp.length(lo)
        for cap in range(2):
            yc = wp.where(cap == 0, -size[1], size[1])
            if ll > 1.0e-6:
                pr = wp.vec3(lo[0] / ll * size[0], yc, lo[2] / ll * size[0])
                plane_point(x + wp.quat_rotate(q, pr), 0.0, pl, margin, cap * 8, out, pair)
            for k in range(4):
                ang = float(k) * 1.5707963
                pr = wp.vec3(wp.cos(ang) * size[0], yc, wp.sin(ang) * size[0])
                plane_point(x + wp.quat_rotate(q, pr), 0.0, pl, margin, cap * 8 + 1 + k, out, pair)
    elif typ == MESH:
        m = wp.mesh_get(mesh)
        for k in range(m.points.shape[0]):
            plane_point(x + wp.quat_rotate(q, m.points[k]), 0.0, pl, margin, k, out, pair)


# -- sphere / capsule pairs ------------------------------------------------------------
@wp.func
def sphere_sphere(
    pa: wp.vec3,
    ra: float,
    pb: wp.vec3,
    rb: float,
    margin: float,
    feat: int,
    out: PairSlots,
    pair: int,
):
    d = pa - pb
    l = wp.length(d)
    sep = l - ra - rb
    if sep >= margin:
        return
    n = wp.vec3(0.0, 1.0, 0.0)
    if l > 1.0e-9:
        n = d / l
    p = pb + n * (rb + 0.5 * sep)
    add_contact(out, pair, p, n, sep, feat)


@wp.func
def sphere_box(
    pa: wp.vec3,
    ra: float,
    xb: wp.vec3,
    qb: wp.quat,
    hb: wp.vec3,
    margin: float,
    feat: int,
    flip: float,
    out: PairSlots,
    pair: int,
):
    """Sphere (centre ``pa``) against box ``b``; ``flip = -1`` when the sphere is body b."""
    pl = wp.quat_rotate_inv(qb, pa - xb)
    ql, nl, dist = box_point_penetration(pl, hb)
    sep = dist - ra
    if sep >= margin:
        return
    n = wp.quat_rotate(qb, nl)
    p = xb + wp.quat_rotate(qb, ql) + n * (0.5 * sep)
    add_contact(out, pair, p, n * flip, sep, feat)


@wp.func
def capsule_capsule(
    a0: wp.vec3,
    a1: wp.vec3,
    ra: float,
    b0: wp.vec3,
    b1: wp.vec3,
    rb: float,
    margin: float,
    out: PairSlots,
    pair: int,
):
    """Segments with radii (a sphere is a zero-length segment). Near-parallel segments get the
    end spheres of each against the other (up to 4 points), others their closest points."""
    da = a1 - a0
    db = b1 - b0
    la = wp.length(da)
    lb = wp.length(db)
    par = False
    if la > 1.0e-9 and lb > 1.0e-9:
        par = wp.abs(wp.dot(da, db)) > 0.995 * la * lb
    if par:
        sphere_sphere(a0, ra, closest_point_segment(a0, b0, b1), rb, margin, 1, out, pair)
        sphere_sphere(a1, ra, closest_point_segment(a1, b0, b1), rb, margin, 2, out, pair)
        sphere_sphere(closest_point_segment(b0, a0, a1), ra, b0, rb, margin, 3, out, pair)
        sphere_sphere(closest_point_segment(b1, a0, a1), ra, b1, rb, margin, 4, out, pair)
    else:
        s, t, ca, cb = closest_points_segments(a0, a1, b0, b1)
        sphere_sphere(ca, ra, cb, rb, margin, 0, out, pair)


@wp.func
def capsule_box(
    p0: wp.vec3,
    p1: wp.vec3,
    r: float,
    xb: wp.vec3,
    qb: wp.quat,
    hb: wp.vec3,
    margin: float,
    flip: float,
    out: PairSlots,
    pair: int,
):
    """Approximate: the two end spheres, plus the segment point nearest the box found by
    alternating projections (segment -> box -> segment, 4 rounds), each as a sphere-box test."""
    sphere_box(p0, r, xb, qb, hb, margin, 0, flip, out, pair)
    sphere_box(p1, r, xb, qb, hb, margin, 1, flip, out, pair)
    c = 0.5 * (p0 + p1)
    for _it in range(4):
        cl = wp.quat_rotate_inv(qb, c - xb)
        qc = wp.vec3(wp.clamp(cl[0], -hb[0], hb[0]), wp.clamp(cl[1], -hb[1], hb[1]), wp.clamp(cl[2], -hb[2], hb[2]))
        c = closest_point_segment(xb + wp.quat_rotate(qb, qc), p0, p1)
    dl = wp.length(p1 - p0)
    if wp.length(c - p0) > 0.05 * dl and wp.length(c - p1) > 0.05 * dl:
        sphere_box(c, r, xb, qb, hb, margin, 2, flip, out, pair)


# -- box-box: separating axes and a clipped manifold -----------------------------------------
@wp.func
def box_radius(R: wp.mat33, h: wp.vec3, L: wp.vec3) -> float:
    return (
        h[0] * wp.abs(wp.dot(wp.vec3(R[0, 0], R[1, 0], R[2, 0]), L))
        + h[1] * wp.abs(wp.dot(wp.vec3(R[0, 1], R[1, 1], R[2, 1]), L))
        + h[2] * wp.abs(wp.dot(wp.vec3(R[0, 2], R[1, 2], R[2, 2]), L))
    )


@wp.func
def col(R: wp.mat33, k: int) -> wp.vec3:
    return wp.vec3(R[0, k], R[1, k], R[2, k])


@wp.func
def sat_face_axes(Ra: wp.mat33, ha: wp.vec3, Rb: wp.mat33, hb: wp.vec3, T: wp.vec3, margin: float):
    """Separating-axis test on the 6 face normals (A's 3, then B's): returns ``separated``
    (1 when an axis separates the boxes by more than ``margin``), the largest separation
    ``best_s`` (m), its axis index (0-5) and its normal oriented from B to A. B's faces win
    only when clearly better than A's, so equal faces never flip-flop between steps."""
    best_s = float(-1.0e30)
    best_axis = int(-1)
    best_n = wp.vec3(0.0)
    for k in range(6):
        L = wp.vec3(0.0)
        if k < 3:
            L = col(Ra, k)
        else:
            L = col(Rb, k - 3)
        s = wp.abs(wp.dot(T, L)) - box_radius(Ra, ha, L) - box_radius(Rb, hb, L)
        if s > margin:
            return 1, best_s, best_axis, best_n
        if (k < 3 and s > best_s) or (k >= 3 and s > best_s + 1.0e-4 * (hb[0] + hb[1] + hb[2])):
            best_s = s
            best_axis = k
            best_n = L * wp.where(wp.dot(T, L) >= 0.0, 1.0, -1.0)
    return 0, best_s, best_axis, best_n


@wp.func
def sat_edge_axes(
    Ra: wp.mat33, ha: wp.vec3, Rb: wp.mat33, hb: wp.vec3, T: wp.vec3, margin: float, face_s: float, face_axis: int,
    face_n: wp.vec3,
):  # fmt: skip
    """Separating-axis test on the 9 edge-edge axes ``a_i x b_j`` (skipping near-parallel
    edges): returns ``separated`` and the best axis so far (index ``6 + 3 i + j`` when an
    edge axis wins). An edge axis is taken only when clearly better than the best face
    (``0.95 face_s`` plus 1% of A's smallest half extent), which keeps face manifolds stable."""
    best_s = face_s
    best_axis = face_axis
    best_n = face_n
    for i in range(3):
        for j in range(3):
            L = wp.cross(col(Ra, i), col(Rb, j))
            ll = wp.length(L)
            if ll > 1.0e-4:
                L = L / ll
                s = wp.abs(wp.dot(T, L)) - box_radius(Ra, ha, L) - box_radius(Rb, hb, L)
                if s > margin:
                    return 1, best_s, best_axis, best_n
                if s > 0.95 * face_s + 0.01 * (wp.min(ha[0], wp.min(ha[1], ha[2]))) and s > best_s:
                    best_s = s
                    best_axis = 6 + i * 3 + j
                    best_n = L * wp.where(wp.dot(T, L) >= 0.0, 1.0, -1.0)
    return 0, best_s, best_axis, best_n


@wp.func
def edge_edge_contacts(
    xa: wp.vec3, Ra: wp.mat33, ha: wp.vec3, xb: wp.vec3, Rb: wp.mat33, hb: wp.vec3, n: wp.vec3, best_s: float,
    best_axis: int, margin: float, out: PairSlots, pair: int,
):  # fmt: skip
    """Edge-edge case (axis ``6 + 3 i + j`` won): the closest points of A's edge nearest B
    (support in -n) and B's edge nearest A (support in +n), each edge named by the signs of
    its box's two other axes (2 bits). A box whose face holding that edge is nearly edge-on
    to n (a leg's flat side lying across a stair's nose) has a second edge almost as deep:
    the touch is a line, and one closest point jumps between the two edges with every
    rocking of 1e-3 rad. So each box's neighbour edges (one sign flipped) that come within
    ``margin`` are contacts too, every edge pair with its own feature id (a warm start
    never moves to another edge)."""
    i = (best_axis - 6) // 3
    j = (best_axis - 6) % 3
    ka1 = (i + 1) % 3
    ka2 = (i + 2) % 3
    kb1 = (j + 1) % 3
    kb2 = (j + 2) % 3
    sa1 = wp.where(wp.dot(col(Ra, ka1), n) > 0.0, -1.0, 1.0)
    sa2 = wp.where(wp.dot(col(Ra, ka2), n) > 0.0, -1.0, 1.0)
    sb1 = wp.where(wp.dot(col(Rb, kb1), n) > 0.0, 1.0, -1.0)
    sb2 = wp.where(wp.dot(col(Rb, kb2), n) > 0.0, 1.0, -1.0)
    # depth lost by flipping each sign (m, >= 0)
    da1 = 2.0 * ha[ka1] * wp.abs(wp.dot(col(Ra, ka1), n))
    da2 = 2.0 * ha[ka2] * wp.abs(wp.dot(col(Ra, ka2), n))
    db1 = 2.0 * hb[kb1] * wp.abs(wp.dot(col(Rb, kb1), n))
    db2 = 2.0 * hb[kb2] * wp.abs(wp.dot(col(Rb, kb2), n))
    ea = col(Ra, i) * ha[i]
    eb = col(Rb, j) * hb[j]
    for v in range(5):  # 0: the support edges; 1, 2: A's neighbours; 3, 4: B's
        fa1 = sa1
        fa2 = sa2
        fb1 = sb1
        fb2 = sb2
        sv = best_s
        if v == 1:
            fa1 = -sa1
            sv = best_s + da1
        elif v == 2:
            fa2 = -sa2
            sv = best_s + da2
        elif v == 3:
            fb1 = -sb1
            sv = best_s + db1
        elif v == 4:
            fb2 = -sb2
            sv = best_s + db2
        if v == 0 or sv < margin:
            ca = xa + col(Ra, ka1) * (ha[ka1] * fa1) + col(Ra, ka2) * (ha[ka2] * fa2)
            cb = xb + col(Rb, kb1) * (hb[kb1] * fb1) + col(Rb, kb2) * (hb[kb2] * fb2)
            s, t, pa, pb = closest_points_segments(ca - ea, ca + ea, cb - eb, cb + eb)
            code_a = wp.where(fa1 > 0.0, 1, 0) + wp.where(fa2 > 0.0, 2, 0)
            code_b = wp.where(fb1 > 0.0, 1, 0) + wp.where(fb2 > 0.0, 2, 0)
            add_contact(out, pair, 0.5 * (pa + pb), n, sv, 100000 + best_axis * 16 + code_a * 4 + code_b)


@wp.func
def incident_face(Ri: wp.mat33, nr: wp.vec3) -> int:
    """The face of the incident box most anti-parallel to the reference normal ``nr``:
    ``2 k`` for ``+axis k``, ``2 k + 1`` for ``-axis k``."""
    inc = int(0)
    most = float(1.0e30)
    for k in range(3):
        dk = wp.dot(col(Ri, k), nr)
        if dk < most:
            most = dk
            inc = k * 2
        if -dk < most:
            most = -dk
            inc = k * 2 + 1
    return inc


@wp.func
def incident_polygon(
    xi: wp.vec3, Ri: wp.mat33, hi: wp.vec3, inc: int, rc: wp.vec3, tu: wp.vec3, tv: wp.vec3, nr: wp.vec3
):
    """The incident face's 4 corners in the reference face's frame (centre ``rc``,
    tangents ``tu, tv``, normal ``nr``): coordinates ``u, v`` (m), depth along ``nr`` and a
    corner id (0-3)."""
    ik = inc // 2
    isg = wp.where(inc % 2 == 0, 1.0, -1.0)  # face normal sign along axis ik
    fc = xi + col(Ri, ik) * (isg * hi[ik])
    u1 = (ik + 1) % 3
    u2 = (ik + 2) % 3
    e1 = col(Ri, u1) * hi[u1]
    e2 = col(Ri, u2) * hi[u2]
    pu = vec8()
    pv = vec8()
    pd = vec8()
    pid = ivec8()
    for k in range(4):
        su = wp.where(k == 0 or k == 3, 1.0, -1.0)
        sv = wp.where(k < 2, 1.0, -1.0)
        p = fc + e1 * su + e2 * sv
        r = p - rc
        pu[k] = wp.dot(r, tu)
        pv[k] = wp.dot(r, tv)
        pd[k] = wp.dot(r, nr)
        pid[k] = k
    return pu, pv, pd, pid


@wp.func
def clip_edge(nin: int, pu: vec8, pv: vec8, pd: vec8, pid: ivec8, axis: int, sgn: float, lim: float, edge_id: int):
    """One Sutherland-Hodgman pass: keep ``sgn * coord <= lim`` (coord u for axis 0, v for 1)."""
    ou = vec8()
    ov = vec8()
    od = vec8()
    oid = ivec8()
    nout = int(0)
    for k in range(nin):
        k2 = (k + 1) % nin
        ca = wp.where(axis == 0, pu[k], pv[k]) * sgn - lim
        cb = wp.where(axis == 0, pu[k2], pv[k2]) * sgn - lim
        if ca <= 0.0 and nout < 8:
            ou[nout] = pu[k]
            ov[nout] = pv[k]
            od[nout] = pd[k]
            oid[nout] = pid[k]
            nout += 1
        if (ca < 0.0 and cb > 0.0) or (ca > 0.0 and cb < 0.0):
            if nout < 8:
                t = ca / (ca - cb)
                ou[nout] = pu[k] + t * (pu[k2] - pu[k])
                ov[nout] = pv[k] + t * (pv[k2] - pv[k])
                od[nout] = pd[k] + t * (pd[k2] - pd[k])
                oid[nout] = 16 + edge_id * 4 + k
                nout += 1
    return nout, ou, ov, od, oid


@wp.func
def clip_to_reference_face(pu: vec8, pv: vec8, pd: vec8, pid: ivec8, hu: float, hv: float):
    """Sutherland-Hodgman clipping of the incident quad against the reference face's 4 side
    planes ``|u| <= hu``, ``|v| <= hv``; returns the polygon's size (at most 8) and points.
    A point cut by side e gets id ``16 + 4 e + k``."""
    m = int(4)
    m, pu, pv, pd, pid = clip_edge(m, pu, pv, pd, pid, 0, 1.0, hu, 0)
    m, pu, pv, pd, pid = clip_edge(m, pu, pv, pd, pid, 0, -1.0, hu, 1)
    m, pu, pv, pd, pid = clip_edge(m, pu, pv, pd, pid, 1, 1.0, hv, 2)
    m, pu, pv, pd, pid = clip_edge(m, pu, pv, pd, pid, 1, -1.0, hv, 3)
    return m, pu, pv, pd, pid


@wp.func
def reduce_manifold(m: int, pu: vec8, pv: vec8, pd: vec8, margin: float):
    """Contact reduction: of the clipped points within ``margin``, all when at most 4, else
    4 spanning the largest area: the deepest ``a``, the farthest from it ``b``, and the
    points of largest area on either side of ``ab``. Returns the count and the indices."""
    keep = ivec8()
    nk = int(0)
    for k in range(m):
        if pd[k] < margin:
            keep[nk] = k
            nk += 1
    sel = ivec8()
    ns = int(0)
    if nk <= 4:
        for k in range(nk):
            sel[k] = keep[k]
        ns = nk
    else:
        a = keep[0]
        for k in range(1, nk):
            if pd[keep[k]] < pd[a]:
                a = keep[k]
        b = a
        bd = float(-1.0)
        for k in range(nk):
            c = keep[k]
            dd = (pu[c] - pu[a]) * (pu[c] - pu[a]) + (pv[c] - pv[a]) * (pv[c] - pv[a])
            if dd > bd:
                bd = dd
                b = c
        c_pos = a
        c_neg = a
        amax = float(0.0)
        amin = float(0.0)
        for k in range(nk):
            c = keep[k]
            ar = (pu[b] - pu[a]) * (pv[c] - pv[a]) - (pv[b] - pv[a]) * (pu[c] - pu[a])
            if ar > amax:
                amax = ar
                c_pos = c
            if ar < amin:
                amin = ar
                c_neg = c
        sel[0] = a
        sel[1] = b
        ns = 2
        if c_pos != a:
            sel[ns] = c_pos
            ns += 1
        if c_neg != a:
            sel[ns] = c_neg
            ns += 1
    return ns, sel


@wp.func
def box_box(
    xa: wp.vec3, qa: wp.quat, ha: wp.vec3, xb: wp.vec3, qb: wp.quat, hb: wp.vec3, margin: float, out: PairSlots,
    pair: int,
):  # fmt: skip
    """Box against box: the separating-axis test over 15 axes (:func:`sat_face_axes`,
    :func:`sat_edge_axes`; Gottschalk, Lin and Manocha, "OBBTree", SIGGRAPH 1996), then on an
    edge axis the edge-edge points (:func:`edge_edge_contacts`), on a face axis the incident
    face (:func:`incident_face`) clipped against the reference face by Sutherland-Hodgman
    (:func:`clip_to_reference_face`) and reduced to at most 4 points of largest area
    (:func:`reduce_manifold`). Sutherland and Hodgman, "Reentrant polygon clipping", CACM
    1974; the reference/incident-face manifold as in Box2D's ``b2CollidePolygons``."""
    Ra = wp.quat_to_matrix(qa)
    Rb = wp.quat_to_matrix(qb)
    T = xa - xb
    separated, best_s, best_axis, best_n = sat_face_axes(Ra, ha, Rb, hb, T, margin)
    if separated != 0:
        return
    separated, best_s, best_axis, best_n = sat_edge_axes(Ra, ha, Rb, hb, T, margin, best_s, best_axis, best_n)
    if separated != 0:
        return
    n = best_n  # from B to A
    if best_axis >= 6:
        edge_edge_contacts(xa, Ra, ha, xb, Rb, hb, n, best_s, best_axis, margin, out, pair)
        return
    # face case: reference box R (owner of the axis), incident box I
    Rr = Ra
    hr = ha
    xr = xa
    Ri = Rb
    hi = hb
    xi = xb
    nr = -n  # reference face normal, pointing from R toward I
    ref = best_axis
    if best_axis >= 3:
        Rr = Rb
        hr = hb
        xr = xb
        Ri = Ra
        hi = ha
        xi = xa
        nr = n
        ref = best_axis - 3
    inc = incident_face(Ri, nr)
    # reference face frame: centre, tangents
    t1k = (ref + 1) % 3
    t2k = (ref + 2) % 3
    tu = col(Rr, t1k)
    tv = col(Rr, t2k)
    rc = xr + nr * hr[ref]
    pu, pv, pd, pid = incident_polygon(xi, Ri, hi, inc, rc, tu, tv, nr)
    m, pu, pv, pd, pid = clip_to_reference_face(pu, pv, pd, pid, hr[t1k], hr[t2k])
    ns, sel = reduce_manifold(m, pu, pv, pd, margin)
    for k in range(ns):
        c = sel[k]
        p = rc + tu * pu[c] + tv * pv[c] + nr * (0.5 * pd[c])
        add_contact(out, pair, p, n, pd[c], best_axis * 1024 + inc * 64 + pid[c])


# -- meshes (approximate: vertex-face) -----------------------------------------------------
@wp.func
def point_in_mesh(
    p: wp.vec3,
    r: float,
    mesh: wp.uint64,
    xm: wp.vec3,
    qm: wp.quat,
    margin: float,
    feat: int,
    flip: float,
    out: PairSlots,
    pair: int,
):
    """A sphere (centre ``p``, radius ``r``, world) against a mesh body; the normal points from
    the mesh to the sphere (times ``flip``)."""
    pl = wp.quat_rotate_inv(qm, p - xm)
    res = wp.mesh_query_point_sign_normal(mesh, pl, r + margin + 1.0e3)
    if not res.result:
        return
    cp = wp.mesh_eval_position(mesh, res.face, res.u, res.v)
    d = pl - cp
    dl = wp.length(d)
    nl = wp.mesh_eval_face_normal(mesh, res.face)
    if dl > 1.0e-9:
        nl = d / dl * wp.where(res.sign < 0.0, -1.0, 1.0)
    dist = dl * wp.where(res.sign < 0.0, -1.0, 1.0)
    sep = dist - r
    if sep >= margin:
        return
    n = wp.quat_rotate(qm, nl)
    pw = xm + wp.quat_rotate(qm, cp) + n * (0.5 * sep)
    add_contact(out, pair, pw, n * flip, sep, feat)


@wp.func
def mesh_vs_shape(
    ta: int,
    sa: wp.vec3,
    ma: wp.uint64,
    xa: wp.vec3,
    qa: wp.quat,
    mb: wp.uint64,
    xb: wp.vec3,
    qb: wp.quat,
    margin: float,
    flip: float,
    feat0: int,
    out: PairSlots,
    pair: int,
):
    """Sample points of shape a (any type) tested against mesh b."""
    if ta == SPHERE:
        point_in_mesh(xa, sa[0], mb, xb, qb, margin, feat0, flip, out, pair)
    elif ta == BOX:
        for k in range(8):
            c = wp.vec3(
                wp.where((k & 1) != 0, sa[0], -sa[0]),
                wp.where((k & 2) != 0, sa[1], -sa[1]),
                wp.where((k & 4) != 0, sa[2], -sa[2]),
            )
            point_in_mesh(xa + wp.quat_rotate(qa, c), 0.0, mb, xb, qb, margin, feat0 + k, flip, out, pair)
    elif ta == CAPSULE or ta == CYLINDER:
        p0, p1 = capsule_ends(xa, qa, sa[1])
        point_in_mesh(p0, sa[0], mb, xb, qb, margin, feat0, flip, out, pair)
        point_in_mesh(p1, sa[0], mb, xb, qb, margin, feat0 + 1, flip, out, pair)
    elif ta == MESH:
        m = wp.mesh_get(ma)
        for k in range(m.points.shape[0]):
            point_in_mesh(xa + wp.quat_rotate(qa, m.points[k]), 0.0, mb, xb, qb, margin, feat0 + k, flip, out, pair)


@wp.func
def mesh_vertices_vs_primitive(
    mesh: wp.uint64,
    xm: wp.vec3,
    qm: wp.quat,
    tb: int,
    sb: wp.vec3,
    xb: wp.vec3,
    qb: wp.quat,
    margin: float,
    flip: float,
    out: PairSlots,
    pair: int,
):
    """The mesh's vertices against a box or capsule b (normal from b to the mesh, times flip)."""
    m = wp.mesh_get(mesh)
    for k in range(m.points.shape[0]):
        p = xm + wp.quat_rotate(qm, m.points[k])
        if tb == BOX:
            sphere_box(p, 0.0, xb, qb, sb, margin, 1000 + k, flip, out, pair)
        elif tb == CAPSULE or tb == CYLINDER:
            p0, p1 = capsule_ends(xb, qb, sb[1])
            c = closest_point_segment(p, p0, p1)
            if flip > 0.0:
                sphere_sphere(p, 0.0, c, sb[0], margin, 1000 + k, out, pair)
            else:
                sphere_sphere(c, sb[0], p, 0.0, margin, 1000 + k, out, pair)


# -- dispatch ---------------------------------------------------------------------------------
@wp.func
def collide_bodies(
    ta: int,
    sa: wp.vec3,
    ma: wp.uint64,
    xa: wp.vec3,
    qa: wp.quat,
    tb: int,
    sb: wp.vec3,
    mb: wp.uint64,
    xb: wp.vec3,
    qb: wp.quat,
    margin: float,
    out: PairSlots,
    pair: int,
):
    """Contacts of body a against body b; normals from b to a."""
    if ta == MESH or tb == MESH:
        if tb == MESH:
            mesh_vs_shape(ta, sa, ma, xa, qa, mb, xb, qb, margin, 1.0, 0, out, pair)
        if ta == MESH:
            if tb == MESH:
                mesh_vs_shape(tb, sb, mb, xb, qb, ma, xa, qa, margin, -1.0, 100000, out, pair)
            elif tb == SPHERE:
                mesh_vs_shape(tb, sb, mb, xb, qb, ma, xa, qa, margin, -1.0, 0, out, pair)
            else:
                mesh_vs_shape(tb, sb, mb, xb, qb, ma, xa, qa, margin, -1.0, 0, out, pair)
                mesh_vertices_vs_primitive(ma, xa, qa, tb, sb, xb, qb, margin, 1.0, out, pair)
        else:
            if ta == BOX or ta == CAPSULE or ta == CYLINDER:
                mesh_vertices_vs_primitive(mb, xb, qb, ta, sa, xa, qa, margin, -1.0, out, pair)
        return
    # round shapes as segments: sphere = zero-length segment; cylinder approximated by its capsule
    a_round = ta == SPHERE or ta == CAPSULE or ta == CYLINDER
    b_round = tb == SPHERE or tb == CAPSULE or tb == CYLINDER
    if a_round and b_round:
        ha = wp.where(ta == SPHERE, 0.0, sa[1])
        hb = wp.where(tb == SPHERE, 0.0, sb[1])
        a0, a1 = capsule_ends(xa, qa, ha)
        b0, b1 = capsule_ends(xb, qb, hb)
        capsule_capsule(a0, a1, sa[0], b0, b1, sb[0], margin, out, pair)
    elif ta == BOX and tb == BOX:
        box_box(xa, qa, sa, xb, qb, sb, margin, out, pair)
    elif tb == BOX:
        if ta == SPHERE:
            sphere_box(xa, sa[0], xb, qb, sb, margin, 0, 1.0, out, pair)
        else:
            p0, p1 = capsule_ends(xa, qa, sa[1])
            capsule_box(p0, p1, sa[0], xb, qb, sb, margin, 1.0, out, pair)
    else:  # ta == BOX, b round
        if tb == SPHERE:
            sphere_box(xb, sb[0], xa, qa, sa, margin, 0, -1.0, out, pair)
        else:
            p0, p1 = capsule_ends(xb, qb, sb[1])
            capsule_box(p0, p1, sb[0], xa, qa, sa, margin, -1.0, out, pair)


@wp.func
def is_excluded(a: int, b: int, n: int, exclude: wp.array(dtype=wp.int64)) -> bool:
    """Binary search of the sorted keys ``min * n + max`` (jointed pairs do not collide)."""
    if exclude.shape[0] == 0:
        return False
    key = wp.int64(wp.min(a, b)) * wp.int64(n) + wp.int64(wp.max(a, b))
    lo = int(0)
    hi = exclude.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if exclude[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo < exclude.shape[0] and exclude[lo] == key


@wp.kernel
def narrow_phase(
    first: int,
    pairs: PairList,
    shapes: BodyShapes,
    planes: wp.array(dtype=wp.vec4),
    margin: float,
    exclude: wp.array(dtype=wp.int64),
    out: PairSlots,
):
    """Contacts of candidate pair ``p`` into its slots (one thread per pair)."""
    p = wp.tid() + wp.max(first, 0)
    a = pairs.a[p]
    b = pairs.b[p]
    out.ncon[p] = 0
    t = shapes.type
    z = shapes.size
    m = shapes.mesh
    x = shapes.x
    q = shapes.q
    if b < 0:
        collide_plane(t[a], z[a], m[a], x[a], q[a], planes[-1 - b], margin, out, p)
    elif not is_excluded(a, b, t.shape[0], exclude):
        collide_bodies(t[a], z[a], m[a], x[a], q[a], t[b], z[b], m[b], x[b], q[b], margin, out, p)


@wp.kernel
def compact_contacts(
    first: int,
    pairs: PairList,
    slots: PairSlots,
    offset: wp.array(dtype=wp.int32),
    capacity: int,
    contacts: ContactList,
):
    """Pairs' slots -> one contact list in pair order (deterministic)."""
    p = wp.tid() + wp.max(first, 0)
    o = offset[p]
    for k in range(slots.ncon[p]):
        if o + k < capacity:
            s = p * MAX_PAIR_CONTACTS + k
            contacts.body_a[o + k] = pairs.a[p]
            contacts.body_b[o + k] = pairs.b[p]
            contacts.point[o + k] = slots.point[s]
            contacts.normal[o + k] = slots.normal[s]
            contacts.sep[o + k] = slots.sep[s]
            contacts.feature[o + k] = slots.feature[s]
