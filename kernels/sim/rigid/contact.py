"""Sequential impulses (projected Gauss-Seidel) for rigid contacts and ball joints.

Per contact, with world offsets ``r_a, r_b`` from the centres of mass and the
course's inverse mass matrix ``K = K_a(r_a) + K_b(r_b)`` (CSE169 review,
"Inverse mass matrix"), each row's effective mass is ``1 / (d^T K d)`` for its
direction ``d`` (the normal ``n`` and two tangents). An iteration applies, for
each row, the impulse that drives the row's relative velocity to its target,
clamped so the accumulated normal impulse stays ``>= 0`` and the friction
impulse stays in the Coulomb disk ``|j_t| <= mu j_n`` (Catto, "Iterative
dynamics with temporal coherence", GDC 2005; Box2D's sequential impulses).

Normal targets: a speculative contact (gap ``s > 0``) may close at ``s / dt``;
a hit (``s + v_n dt < 0`` with ``-v_n > rest_speed``) leaves at ``-e v_n``
(restitution); a penetration deeper than ``slop`` is pushed out at
``beta (d - slop) / dt`` capped at ``max_bias`` (Baumgarte); the larger target
wins. Accumulated impulses are warm-started from the previous step's contact
with the same (body a, body b, feature) key.

:func:`solve_rows` runs every iteration as ONE thread that loops over joints and
contacts in list order (the ``sweep="serial"`` path: exactly Gauss-Seidel, bit-for-bit
deterministic, one launch per step); the default coloured sweeps call the same
:func:`solve_contact` and :func:`solve_joint` one thread per pair or joint, colour by
colour (:mod:`warpanim.kernels.sim.rigid.colour`).

The kernels take their arrays as the bundles of :mod:`warpanim.kernels.sim.rigid.arrays`
(:class:`BodyArrays`, :class:`ContactList`, :class:`ContactRows`, :class:`WarmStart`,
:class:`JointArrays`, :class:`JointRows`, :class:`SolverParams`).
"""

import warp as wp

from .arrays import BodyArrays, ContactList, ContactRows, JointArrays, JointRows, SolverParams, WarmStart
from .bodies import inv_mass_matrix, skew, world_inv_inertia
from .joint_block import solve_joint_block

wp.set_module_options({"enable_backward": False})


@wp.func
def tangent_basis(n: wp.vec3) -> wp.vec3:
    a = wp.vec3(1.0, 0.0, 0.0)
    if wp.abs(n[0]) > 0.6:
        a = wp.vec3(0.0, 0.0, 1.0)
    return wp.normalize(wp.cross(n, a))


@wp.kernel
def body_world_inv_inertia(first: int, bodies: BodyArrays):
    """``inv_I = R inv_I0 R^T`` per body at this step's orientation."""
    i = wp.tid() + wp.max(first, 0)
    bodies.inv_I[i] = world_inv_inertia(bodies.q[i], bodies.inv_I0[i])


@wp.kernel
def clear_ranges(first: int, prev: WarmStart):
    i = wp.tid() + wp.max(first, 0)
    prev.start[i] = 0
    prev.end[i] = 0


@wp.kernel
def store_contacts(
    first: int, count: int, contacts: ContactList, rows: ContactRows, prev: WarmStart, slot: wp.array(dtype=wp.int32),
    perm: int,
):  # fmt: skip
    """Keep this step's keys and impulses for the next step's warm start; contacts are
    grouped by body a, so body a's run is ``[start[a], end[a])`` (contact c's row is
    ``slot[c]`` with ``perm = 1``, see :func:`prepare_contacts`)."""
    c = wp.tid() + wp.max(first, 0)
    if c >= count:
        return
    r = c
    if perm != 0:
        r = slot[c]
    a = contacts.body_a[c]
    prev.body_b[c] = contacts.body_b[c]
    prev.feature[c] = contacts.feature[c]
    prev.jn[c] = rows.jn[r]
    prev.jt[c] = rows.jt[r]
    if c == 0 or contacts.body_a[c - 1] != a:
        prev.start[a] = c
    if c == count - 1 or contacts.body_a[c + 1] != a:
        prev.end[a] = c + 1


@wp.func
def normal_target(s: float, vn: float, e: float, prm: SolverParams) -> float:
    """The normal row's target speed (m/s) for gap ``s`` (m) and approach ``vn``: the
    speculative closing speed, the Baumgarte push-out, or the restitution bounce, the largest."""
    tgt = float(0.0)
    if s > 0.0:
        tgt = -s / prm.dt  # speculative: may close the gap this step, no further
    elif -s > prm.slop:
        tgt = wp.min(prm.beta * (-s - prm.slop) / prm.dt, prm.max_bias)
    if s + vn * prm.dt < 0.0 and -vn > prm.rest_speed:
        tgt = wp.max(tgt, -e * vn)
    return tgt


@wp.func
def warm_start_impulse(a: int, b: int, fk: int, n: wp.vec3, prev: WarmStart, warm: float):
    """Last step's impulses of the contact with the same (a, b, feature) key, scaled by
    ``warm``; the friction impulse re-projected on the new tangent plane."""
    j0 = float(0.0)
    jt0 = wp.vec3(0.0)
    for k in range(prev.start[a], prev.end[a]):
        if prev.body_b[k] == b and prev.feature[k] == fk:
            j0 = prev.jn[k] * warm
            g = prev.jt[k] * warm
            jt0 = g - n * wp.dot(g, n)
    return j0, jt0


@wp.kernel
def prepare_contacts(
    first: int,
    count: int,
    contacts: ContactList,
    bodies: BodyArrays,
    prm: SolverParams,
    prev: WarmStart,
    rows: ContactRows,
    slot: wp.array(dtype=wp.int32),
    perm: int,
    out: ContactList,
):
    """Offsets, effective masses, targets, friction coefficient and warm-start impulses of
    each contact c, into row c, or (``perm = 1``) into row ``slot[c]`` with a copy of the
    contact into ``out`` there (the coloured sweeps' order)."""
    c = wp.tid() + wp.max(first, 0)
    if c >= count:
        return
    r = c
    if perm != 0:
        r = slot[c]
        out.body_a[r] = contacts.body_a[c]
        out.body_b[r] = contacts.body_b[c]
        out.point[r] = contacts.point[c]
        out.normal[r] = contacts.normal[c]
        out.sep[r] = contacts.sep[c]
        out.feature[r] = contacts.feature[c]
    a = contacts.body_a[c]
    b = contacts.body_b[c]
    n = contacts.normal[c]
    p = contacts.point[c]
    ra = p - bodies.x[a]
    K = inv_mass_matrix(bodies.inv_mass[a], bodies.inv_I[a], ra)
    va = bodies.v[a] + wp.cross(bodies.w[a], ra)
    vb = wp.vec3(0.0)
    rb = wp.vec3(0.0)
    m = prm.plane_friction
    e = prm.plane_restitution
    if b >= 0:
        rb = p - bodies.x[b]
        K = K + inv_mass_matrix(bodies.inv_mass[b], bodies.inv_I[b], rb)
        vb = bodies.v[b] + wp.cross(bodies.w[b], rb)
        m = bodies.friction[b]
        e = bodies.restitution[b]
    m = wp.sqrt(wp.max(m * bodies.friction[a], 0.0))
    e = wp.max(e, bodies.restitution[a])
    u = tangent_basis(n)
    v = wp.cross(n, u)
    rows.r_a[r] = ra
    rows.r_b[r] = rb
    rows.t1[r] = u
    Ra = wp.matrix_from_rows(wp.cross(ra, n), wp.cross(ra, u), wp.cross(ra, v))
    Rb = wp.matrix_from_rows(wp.cross(rb, n), wp.cross(rb, u), wp.cross(rb, v))
    Ia = bodies.inv_I[a]
    rows.rxa[r] = Ra
    rows.ia[r] = wp.matrix_from_rows(Ia * Ra[0], Ia * Ra[1], Ia * Ra[2])
    rows.rxb[r] = Rb
    if b >= 0:
        Ib = bodies.inv_I[b]
        rows.ib[r] = wp.matrix_from_rows(Ib * Rb[0], Ib * Rb[1], Ib * Rb[2])
    else:
        rows.ib[r] = wp.mat33(0.0)
    rows.mass_n[r] = 1.0 / wp.max(wp.dot(n, K * n), 1.0e-12)
    rows.mass_t[r] = wp.vec2(1.0 / wp.max(wp.dot(u, K * u), 1.0e-12), 1.0 / wp.max(wp.dot(v, K * v), 1.0e-12))
    rows.mu[r] = m
    vn = wp.dot(va - vb, n)
    rows.target[r] = normal_target(contacts.sep[c], vn, e, prm)
    j0 = float(0.0)
    jt0 = wp.vec3(0.0)
    if prm.warm > 0.0:
        j0, jt0 = warm_start_impulse(a, b, contacts.feature[c], n, prev, prm.warm)
    rows.jn[r] = j0
    rows.jt[r] = jt0


@wp.func
def apply_impulse(a: int, b: int, J: wp.vec3, ra: wp.vec3, rb: wp.vec3, bodies: BodyArrays):
    """``+J`` at ``r_a`` on body a, ``-J`` at ``r_b`` on body b (b < 0: the static world).
    A static body (zero inverse mass) is never written: its velocity would not change, and
    the coloured sweeps let many threads touch one static body at once."""
    if bodies.inv_mass[a] > 0.0:
        bodies.v[a] = bodies.v[a] + J * bodies.inv_mass[a]
        bodies.w[a] = bodies.w[a] + bodies.inv_I[a] * wp.cross(ra, J)
    if b >= 0:
        if bodies.inv_mass[b] > 0.0:
            bodies.v[b] = bodies.v[b] - J * bodies.inv_mass[b]
            bodies.w[b] = bodies.w[b] - bodies.inv_I[b] * wp.cross(rb, J)


@wp.func
def contact_live(a: int, b: int, bodies: BodyArrays) -> bool:
    """Whether a contact moves an awake dynamic body (a sleeping island's are skipped)."""
    live = bodies.inv_mass[a] > 0.0 and bodies.awake[a] != 0
    if b >= 0 and not live:
        live = bodies.inv_mass[b] > 0.0 and bodies.awake[b] != 0
    return live


@wp.kernel
def apply_warm_start(count: int, contacts: ContactList, rows: ContactRows, bodies: BodyArrays):
    """One thread, in contact order (deterministic)."""
    for c in range(count):
        J = contacts.normal[c] * rows.jn[c] + rows.jt[c]
        if wp.dot(J, J) > 0.0 and contact_live(contacts.body_a[c], contacts.body_b[c], bodies):
            apply_impulse(contacts.body_a[c], contacts.body_b[c], J, rows.r_a[c], rows.r_b[c], bodies)


@wp.func
def rolling_rows(
    c: int, a: int, b: int, u: wp.vec3, v: wp.vec3, wa: wp.vec3, wb: wp.vec3, rolling: float, rows: ContactRows,
    bodies: BodyArrays,
):  # fmt: skip
    """Rolling resistance: two angular rows on the tangential part of ``w_a - w_b``, the
    accumulated couple kept in the disk ``|j_r| <= rolling * j_n`` (``rolling``: a length,
    m); returns the new ``w_a, w_b``."""
    Ia = bodies.inv_I[a]
    Ib = wp.mat33(0.0)
    if b >= 0:
        Ib = bodies.inv_I[b]
    wr = wa - wb
    kr_u = wp.dot(u, (Ia + Ib) * u)
    kr_v = wp.dot(v, (Ia + Ib) * v)
    r_old = rows.jr[c]
    ru = r_old[0]
    rv = r_old[1]
    if kr_u > 0.0:
        ru = ru - wp.dot(wr, u) / kr_u
    if kr_v > 0.0:
        rv = rv - wp.dot(wr, v) / kr_v
    rlim = rolling * rows.jn[c]
    rl = wp.sqrt(ru * ru + rv * rv)
    if rl > rlim:
        ru = ru * (rlim / rl)
        rv = rv * (rlim / rl)
    rows.jr[c] = wp.vec2(ru, rv)
    Lr = u * (ru - r_old[0]) + v * (rv - r_old[1])
    return wa + Ia * Lr, wb - Ib * Lr


@wp.func
def solve_contact(c: int, contacts: ContactList, rows: ContactRows, rolling: float, bodies: BodyArrays):
    """Friction rows, rolling-resistance rows (``rolling > 0``), then the normal row, of one contact. Rows of ``rxa`` are ``r_a x d``
    and rows of ``ia`` are ``I_a^-1 (r_a x d)`` for ``d = n, u, v`` (from the prepare pass),
    so a row's point velocity is ``(v_a - v_b).d + w_a.(r_a x d) - w_b.(r_b x d)`` and its
    impulse ``lambda`` changes ``w_a`` by ``lambda I_a^-1 (r_a x d)``: no matrix products here."""
    a = contacts.body_a[c]
    b = contacts.body_b[c]
    if not contact_live(a, b, bodies):
        return
    n = contacts.normal[c]
    u = rows.t1[c]
    v = wp.cross(n, u)
    RA = rows.rxa[c]
    RB = rows.rxb[c]
    IA = rows.ia[c]
    IB = rows.ib[c]
    ima = bodies.inv_mass[a]
    va = bodies.v[a]
    wa = bodies.w[a]
    imb = float(0.0)
    vb = wp.vec3(0.0)
    wb = wp.vec3(0.0)
    if b >= 0:
        imb = bodies.inv_mass[b]
        vb = bodies.v[b]
        wb = bodies.w[b]
    # friction (two tangent rows, accumulated impulse kept in the Coulomb disk of the current j_n)
    dv = va - vb
    vu = wp.dot(dv, u) + wp.dot(wa, RA[1]) - wp.dot(wb, RB[1])
    vv = wp.dot(dv, v) + wp.dot(wa, RA[2]) - wp.dot(wb, RB[2])
    mt = rows.mass_t[c]
    jt_old = rows.jt[c]
    ju0 = wp.dot(jt_old, u)
    jv0 = wp.dot(jt_old, v)
    ju = ju0 - mt[0] * vu
    jv = jv0 - mt[1] * vv
    lim = rows.mu[c] * rows.jn[c]
    l = wp.sqrt(ju * ju + jv * jv)
    if l > lim:
        s = lim / l
        ju = ju * s
        jv = jv * s
    du = ju - ju0
    dw = jv - jv0
    rows.jt[c] = u * ju + v * jv
    P = u * du + v * dw
    va = va + P * ima
    wa = wa + IA[1] * du + IA[2] * dw
    vb = vb - P * imb
    wb = wb - IB[1] * du - IB[2] * dw
    if rolling > 0.0:
        wa, wb = rolling_rows(c, a, b, u, v, wa, wb, rolling, rows, bodies)
    # normal
    vn = wp.dot(va - vb, n) + wp.dot(wa, RA[0]) - wp.dot(wb, RB[0])
    j_old = rows.jn[c]
    j_new = wp.max(j_old + rows.mass_n[c] * (rows.target[c] - vn), 0.0)
    rows.jn[c] = j_new
    dj = j_new - j_old
    if ima > 0.0:  # static bodies are never written (see apply_impulse)
        bodies.v[a] = va + n * (dj * ima)
        bodies.w[a] = wa + IA[0] * dj
    if imb > 0.0:
        bodies.v[b] = vb - n * (dj * imb)
        bodies.w[b] = wb - IB[0] * dj


# -- ball joints -----------------------------------------------------------------------------------
@wp.func
def quat_log(q: wp.quat) -> wp.vec3:
    """Rotation vector (axis * angle, rad) of a unit quaternion, the short way round."""
    qq = q
    if qq[3] < 0.0:
        qq = wp.quat(-q[0], -q[1], -q[2], -q[3])
    v = wp.vec3(qq[0], qq[1], qq[2])
    s = wp.length(v)
    if s < 1.0e-9:
        return v * 2.0
    ang = 2.0 * wp.atan2(s, qq[3])
    return v * (ang / s)


@wp.func
def log_jacobian_inv(th: wp.vec3) -> wp.mat33:
    """``J_l^-1(th)``: the rotation vector's rate from the left (spatial) angular velocity,
    ``d th/dt = J_l^-1 Omega`` for ``R = exp([th]x)``, ``dR/dt = [Omega]x R``
    (``J_l^-1 = 1 - [th]x / 2 + (1/a^2 - (1 + cos a) / (2 a sin a)) [th]x^2``, ``a = |th|``;
    Barfoot, "State Estimation for Robotics", 2017, eq. 7.18)."""
    a = wp.length(th)
    S = skew(th)
    c = float(1.0 / 12.0)
    if a > 3.1405:
        c = 1.0 / (a * a)  # the second term -> 0 at a = pi (and is 0/0 there in float32)
    elif a > 1.0e-3:
        c = 1.0 / (a * a) - (1.0 + wp.cos(a)) / (2.0 * a * wp.sin(a))
    return wp.identity(3, dtype=float) - S * 0.5 + S * S * c


LIMIT_BAND = wp.constant(0.02)  # rad: a limit row is active this close to its bound
LIMIT_FREE = wp.constant(3.1405)  # rad: bounds at +-pi (less 1e-3) are no limit; the
# rotation vector wraps there, and a row at pi would stop a free axis turning through it


@wp.func
def prepare_limits(j: int, th: wp.vec3, Rf: wp.mat33, Isum: wp.mat33, joints: JointArrays, dt: float, beta: float):
    """Per axis k of the rotation vector ``th``: the limit row's effective mass, its side
    (0 off, -1 upper bound, +1 lower bound, 2 a locked axis) and target rate (rad/s)."""
    tg = wp.vec3(0.0)
    ms = wp.vec3(0.0)
    sd = wp.vec3(0.0)
    for k in range(3):
        ax = wp.vec3(Rf[0, k], Rf[1, k], Rf[2, k])
        kk = wp.dot(ax, Isum * ax)
        if kk > 0.0:
            ms[k] = 1.0 / kk
        lo = joints.lower[j][k]
        hi = joints.upper[j][k]
        has_hi = hi < LIMIT_FREE
        has_lo = lo > -LIMIT_FREE
        if has_hi and has_lo and hi - lo < 2.0 * LIMIT_BAND:
            sd[k] = 2.0  # (nearly) locked axis: one two-sided row, no wobble between sides
            if th[k] > hi:
                tg[k] = beta * (hi - th[k]) / dt
            elif th[k] < lo:
                tg[k] = beta * (lo - th[k]) / dt
        elif has_hi and th[k] > hi - LIMIT_BAND:
            sd[k] = -1.0  # impulse <= 0: keep the angle's rate below the target
            gap = hi - th[k]
            tg[k] = wp.where(gap > 0.0, gap / dt, beta * gap / dt)
        elif has_lo and th[k] < lo + LIMIT_BAND:
            sd[k] = 1.0
            gap = lo - th[k]
            tg[k] = wp.where(gap < 0.0, gap / dt, beta * gap / dt)
    return tg, ms, sd


@wp.kernel
def prepare_joints(first: int, joints: JointArrays, bodies: BodyArrays, prm: SolverParams, rows: JointRows):
    """Point rows (3, solved as a block with ``K^-1``) and up to 3 one-sided limit rows on the
    components of the rotation vector of the child's joint frame relative to the parent's."""
    j = wp.tid() + wp.max(first, 0)
    dt = prm.dt
    beta = prm.beta
    warm = prm.warm
    p = joints.parent[j]
    c = joints.child[j]
    qc = bodies.q[c]
    rc = wp.quat_rotate(qc, joints.anchor_c[j])
    wc = bodies.x[c] + rc
    K = inv_mass_matrix(bodies.inv_mass[c], bodies.inv_I[c], rc)
    rp = joints.anchor_p[j]
    wpnt = joints.anchor_p[j]
    qp = wp.quat_identity()
    Ip = wp.mat33(0.0)
    if p >= 0:
        qp = bodies.q[p]
        rp = wp.quat_rotate(qp, joints.anchor_p[j])
        wpnt = bodies.x[p] + rp
        K = K + inv_mass_matrix(bodies.inv_mass[p], bodies.inv_I[p], rp)
        Ip = bodies.inv_I[p]
    rows.rp[j] = rp
    rows.rc[j] = rc
    rows.kinv[j] = wp.inverse(K)
    rows.bias[j] = (wpnt - wc) * (beta / dt)
    rows.lam[j] = rows.lam[j] * warm
    rows.lam_b[j] = wp.vec3(0.0)
    # joint friction: 3 angular rows on w_c - w_p, |impulse| <= friction dt (Coulomb)
    rows.akinv[j] = wp.inverse(Ip + bodies.inv_I[c])
    rows.fmax[j] = joints.friction[j] * dt
    rows.lam_f[j] = rows.lam_f[j] * warm
    # limits
    Fp = qp * joints.frame_p[j]
    Fc = qc * joints.frame_c[j]
    th = quat_log(wp.quat_inverse(Fp) * Fc)
    # row k's Jacobian on w_c - w_p: d(th_k)/dt = (Fp J_l^-T(th) e_k) . (w_c - w_p), exact
    # for the rotation vector at any angle (the plain frame axes are only right near th = 0)
    Rf = wp.quat_to_matrix(Fp) * wp.transpose(log_jacobian_inv(th))
    rows.axes[j] = Rf
    Isum = Ip + bodies.inv_I[c]
    tg, ms, sd = prepare_limits(j, th, Rf, Isum, joints, dt, beta)
    rows.lim_target[j] = tg
    rows.lim_mass[j] = ms
    rows.lim_side[j] = sd
    rows.lam_lim[j] = wp.vec3(0.0)


@wp.func
def solve_joint(j: int, joints: JointArrays, rows: JointRows, use_bias: int, points: int, bodies: BodyArrays):
    """One joint's limit rows, then (``points = 1``) its point block; ``points = 0`` when
    every joint's point rows are solved together by :func:`solve_joint_block`. ``use_bias = 0``: the point block
    drives the anchors' relative velocity to zero and accumulates into ``lam`` (the
    warm-started impulse); ``use_bias = 1``: it drives it to the Baumgarte bias and
    accumulates into ``lam_b``, which is never carried to the next step."""
    p = joints.parent[j]
    c = joints.child[j]
    # joint friction: drive the relative angular velocity to zero with an angular impulse
    # whose accumulated magnitude stays within friction * dt (a ball-joint Coulomb friction)
    fmax = rows.fmax[j]
    if fmax > 0.0:
        wr = bodies.w[c]
        if p >= 0:
            wr = wr - bodies.w[p]
        f_old = rows.lam_f[j]
        f_new = f_old - rows.akinv[j] * wr
        ln = wp.length(f_new)
        if ln > fmax:
            f_new = f_new * (fmax / ln)
        rows.lam_f[j] = f_new
        dL = f_new - f_old
        bodies.w[c] = bodies.w[c] + bodies.inv_I[c] * dL
        if p >= 0:
            bodies.w[p] = bodies.w[p] - bodies.inv_I[p] * dL
    # angular limit rows
    sd = rows.lim_side[j]
    if wp.dot(sd, sd) > 0.0:
        R = rows.axes[j]
        ms = rows.lim_mass[j]
        tg = rows.lim_target[j]
        lam = rows.lam_lim[j]
        for k in range(3):
            if sd[k] != 0.0:
                ax = wp.vec3(R[0, k], R[1, k], R[2, k])
                wr = bodies.w[c]
                if p >= 0:
                    wr = wr - bodies.w[p]
                old = lam[k]
                new = old + ms[k] * (tg[k] - wp.dot(wr, ax))
                if sd[k] == 1.0:
                    new = wp.max(new, 0.0)
                elif sd[k] == -1.0:
                    new = wp.min(new, 0.0)
                lam[k] = new
                L = ax * (new - old)
                bodies.w[c] = bodies.w[c] + bodies.inv_I[c] * L
                if p >= 0:
                    bodies.w[p] = bodies.w[p] - bodies.inv_I[p] * L
        rows.lam_lim[j] = lam
    if points == 0:
        return
    # point rows: child anchor velocity relative to the parent's -> the bias
    rc = rows.rc[j]
    rp = rows.rp[j]
    vr = bodies.v[c] + wp.cross(bodies.w[c], rc)
    if p >= 0:
        vr = vr - bodies.v[p] - wp.cross(bodies.w[p], rp)
    if use_bias != 0:
        dl = rows.kinv[j] * (rows.bias[j] - vr)
        rows.lam_b[j] = rows.lam_b[j] + dl
    else:
        dl = rows.kinv[j] * (-vr)
        rows.lam[j] = rows.lam[j] + dl
    apply_impulse(c, p, dl, rc, rp, bodies)


@wp.kernel
def apply_joint_warm_start(joints: JointArrays, rows: JointRows, bodies: BodyArrays):
    """Last step's point impulses at the CURRENT anchor offsets, and friction impulses."""
    for j in range(joints.parent.shape[0]):
        c = joints.child[j]
        p = joints.parent[j]
        apply_impulse(c, p, rows.lam[j], rows.rc[j], rows.rp[j], bodies)
        L = rows.lam_f[j]
        bodies.w[c] = bodies.w[c] + bodies.inv_I[c] * L
        if p >= 0:
            bodies.w[p] = bodies.w[p] - bodies.inv_I[p] * L


@wp.kernel
def solve_rows(
    count: int,
    contacts: ContactList,
    rows: ContactRows,
    joints: JointArrays,
    jrows: JointRows,
    prm: SolverParams,
    bodies: BodyArrays,
):
    """All iterations of Gauss-Seidel over the joints, then the contacts, in one thread.
    The last ``bias_iterations`` sweeps drive the joints' anchors to the Baumgarte bias;
    the earlier ones to zero relative velocity, and only their impulse (``lam``) is
    warm-started next step: a position correction is a one-off push, and carrying it
    over re-applies it to bodies that are already consistent. The ContactSolver passes
    ``bias_iterations = 0`` with split joints (the default): every sweep is then
    velocity only and :func:`correct_joint_positions` closes the gaps afterwards."""
    iterations = prm.iterations
    bias_iterations = prm.bias_iterations
    n_joints = prm.n_joints
    direct = prm.direct
    rolling = prm.rolling
    if rolling > 0.0:
        for c in range(count):
            rows.jr[c] = wp.vec2(0.0)
    for it in range(iterations):
        use_bias = int(0)
        if it >= iterations - bias_iterations:
            use_bias = 1
        for j in range(n_joints):
            solve_joint(j, joints, jrows, use_bias, 1 - direct, bodies)
        if direct != 0 and n_joints > 0:
            solve_joint_block(n_joints, use_bias, joints, jrows, bodies)
        for c in range(count):
            solve_contact(c, contacts, rows, rolling, bodies)
    if bias_iterations >= iterations:
        for j in range(n_joints):  # no unbiased sweep: carry the whole impulse
            jrows.lam[j] = jrows.lam[j] + jrows.lam_b[j]


@wp.func
def advance_poses_by(bodies: BodyArrays, pseudo: BodyArrays, dt: float):
    """``x += pv dt``, ``q += dt/2 [pw, 0] q`` (normalised) for every movable body."""
    for i in range(bodies.inv_mass.shape[0]):
        if bodies.inv_mass[i] > 0.0:
            bodies.x[i] = bodies.x[i] + pseudo.v[i] * dt
            w = pseudo.w[i]
            if wp.dot(w, w) > 0.0:
                q = bodies.q[i]
                dq = wp.quat(w[0], w[1], w[2], 0.0) * q
                bodies.q[i] = wp.normalize(
                    wp.quat(
                        q[0] + 0.5 * dt * dq[0],
                        q[1] + 0.5 * dt * dq[1],
                        q[2] + 0.5 * dt * dq[2],
                        q[3] + 0.5 * dt * dq[3],
                    )
                )


@wp.kernel
def correct_joint_positions(
    joints: JointArrays, rows: JointRows, prm: SolverParams, bodies: BodyArrays, pseudo: BodyArrays
):
    """Split-impulse position correction of the joints' anchors (one thread): pseudo
    velocities ``pseudo.v, pseudo.w`` start at zero, the point rows drive every anchor pair's relative
    pseudo velocity to the Baumgarte bias ``beta * gap / dt`` (the exact block when
    ``direct``, else ``position_sweeps`` Gauss-Seidel sweeps), and the poses move by them,
    ``x += pv dt``, ``q += dt/2 [pw, 0] q``. The velocities and momenta never see the
    bias, so closing a gap adds no kinetic energy: velocity-level Baumgarte left each
    correction in the momentum, which kept resting bodies jittering wherever a contact
    or another joint pushed back (split impulses, as Bullet's ``m_splitImpulse`` does
    for contacts). Where the stage contract bends: this moves ``body_x``/``body_q``
    before the pose update (by ``beta`` of the gaps, millimetres at most)."""
    n_joints = prm.n_joints
    for i in range(bodies.inv_mass.shape[0]):
        pseudo.v[i] = wp.vec3(0.0)
        pseudo.w[i] = wp.vec3(0.0)
    for j in range(n_joints):
        rows.lam_b[j] = wp.vec3(0.0)
    if prm.direct != 0:
        solve_joint_block(n_joints, 1, joints, rows, pseudo)
    else:
        for _sweep in range(prm.position_sweeps):
            for j in range(n_joints):
                c = joints.child[j]
                p = joints.parent[j]
                rc = rows.rc[j]
                rp = rows.rp[j]
                vr = pseudo.v[c] + wp.cross(pseudo.w[c], rc)
                if p >= 0:
                    vr = vr - pseudo.v[p] - wp.cross(pseudo.w[p], rp)
                dl = rows.kinv[j] * (rows.bias[j] - vr)
                rows.lam_b[j] = rows.lam_b[j] + dl
                apply_impulse(c, p, dl, rc, rp, pseudo)
    advance_poses_by(bodies, pseudo, prm.dt)
