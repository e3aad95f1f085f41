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

The iteration kernels run as ONE thread that loops over iterations, joints and
contacts in a fixed order: on the CPU that is exactly Gauss-Seidel, bit-for-bit
deterministic, with one launch per step.
"""

import warp as wp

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
def body_world_inv_inertia(q: wp.array(dtype=wp.quat), inv_I0: wp.array(dtype=wp.mat33), out: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    out[i] = world_inv_inertia(q[i], inv_I0[i])


@wp.kernel
def clear_ranges(start: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32)):
    i = wp.tid()
    start[i] = 0
    end[i] = 0


@wp.kernel
def store_contacts(
    count: int,
    body_a: wp.array(dtype=wp.int32),
    body_b: wp.array(dtype=wp.int32),
    feat: wp.array(dtype=wp.int32),
    jn: wp.array(dtype=float),
    jt: wp.array(dtype=wp.vec3),
    prev_b: wp.array(dtype=wp.int32),
    prev_feat: wp.array(dtype=wp.int32),
    prev_jn: wp.array(dtype=float),
    prev_jt: wp.array(dtype=wp.vec3),
    start: wp.array(dtype=wp.int32),
    end: wp.array(dtype=wp.int32),
):
    """Keep this step's keys and impulses for the next step's warm start; contacts are
    grouped by body a, so body a's run is ``[start[a], end[a])``."""
    c = wp.tid()
    if c >= count:
        return
    a = body_a[c]
    prev_b[c] = body_b[c]
    prev_feat[c] = feat[c]
    prev_jn[c] = jn[c]
    prev_jt[c] = jt[c]
    if c == 0 or body_a[c - 1] != a:
        start[a] = c
    if c == count - 1 or body_a[c + 1] != a:
        end[a] = c + 1


@wp.kernel
def prepare_contacts(
    count: int,
    body_a: wp.array(dtype=wp.int32),
    body_b: wp.array(dtype=wp.int32),
    point: wp.array(dtype=wp.vec3),
    normal: wp.array(dtype=wp.vec3),
    sep: wp.array(dtype=float),
    feat: wp.array(dtype=wp.int32),
    body_x: wp.array(dtype=wp.vec3),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
    friction: wp.array(dtype=float),
    restitution: wp.array(dtype=float),
    plane_friction: float,
    plane_restitution: float,
    dt: float,
    beta: float,
    slop: float,
    max_bias: float,
    rest_speed: float,
    warm: float,
    prev_b: wp.array(dtype=wp.int32),
    prev_feat: wp.array(dtype=wp.int32),
    prev_jn: wp.array(dtype=float),
    prev_jt: wp.array(dtype=wp.vec3),
    prev_start: wp.array(dtype=wp.int32),
    prev_end: wp.array(dtype=wp.int32),
    # out
    r_a: wp.array(dtype=wp.vec3),
    r_b: wp.array(dtype=wp.vec3),
    t1: wp.array(dtype=wp.vec3),
    rxa: wp.array(dtype=wp.mat33),
    rxb: wp.array(dtype=wp.mat33),
    ia: wp.array(dtype=wp.mat33),
    ib: wp.array(dtype=wp.mat33),
    mass_n: wp.array(dtype=float),
    mass_t: wp.array(dtype=wp.vec2),
    target: wp.array(dtype=float),
    mu: wp.array(dtype=float),
    jn: wp.array(dtype=float),
    jt: wp.array(dtype=wp.vec3),
):
    c = wp.tid()
    if c >= count:
        return
    a = body_a[c]
    b = body_b[c]
    n = normal[c]
    p = point[c]
    ra = p - body_x[a]
    K = inv_mass_matrix(inv_mass[a], inv_I[a], ra)
    va = body_v[a] + wp.cross(body_w[a], ra)
    vb = wp.vec3(0.0)
    rb = wp.vec3(0.0)
    m = plane_friction
    e = plane_restitution
    if b >= 0:
        rb = p - body_x[b]
        K = K + inv_mass_matrix(inv_mass[b], inv_I[b], rb)
        vb = body_v[b] + wp.cross(body_w[b], rb)
        m = friction[b]
        e = restitution[b]
    m = wp.sqrt(wp.max(m * friction[a], 0.0))
    e = wp.max(e, restitution[a])
    u = tangent_basis(n)
    v = wp.cross(n, u)
    r_a[c] = ra
    r_b[c] = rb
    t1[c] = u
    Ra = wp.matrix_from_rows(wp.cross(ra, n), wp.cross(ra, u), wp.cross(ra, v))
    Rb = wp.matrix_from_rows(wp.cross(rb, n), wp.cross(rb, u), wp.cross(rb, v))
    Ia = inv_I[a]
    rxa[c] = Ra
    ia[c] = wp.matrix_from_rows(Ia * Ra[0], Ia * Ra[1], Ia * Ra[2])
    rxb[c] = Rb
    if b >= 0:
        Ib = inv_I[b]
        ib[c] = wp.matrix_from_rows(Ib * Rb[0], Ib * Rb[1], Ib * Rb[2])
    else:
        ib[c] = wp.mat33(0.0)
    mass_n[c] = 1.0 / wp.max(wp.dot(n, K * n), 1.0e-12)
    mass_t[c] = wp.vec2(1.0 / wp.max(wp.dot(u, K * u), 1.0e-12), 1.0 / wp.max(wp.dot(v, K * v), 1.0e-12))
    mu[c] = m
    vn = wp.dot(va - vb, n)
    s = sep[c]
    tgt = float(0.0)
    if s > 0.0:
        tgt = -s / dt  # speculative: may close the gap this step, no further
    elif -s > slop:
        tgt = wp.min(beta * (-s - slop) / dt, max_bias)
    if s + vn * dt < 0.0 and -vn > rest_speed:
        tgt = wp.max(tgt, -e * vn)
    target[c] = tgt
    # warm start from the same (a, b, feature) last step
    j0 = float(0.0)
    jt0 = wp.vec3(0.0)
    if warm > 0.0:
        fk = feat[c]
        for k in range(prev_start[a], prev_end[a]):
            if prev_b[k] == b and prev_feat[k] == fk:
                j0 = prev_jn[k] * warm
                g = prev_jt[k] * warm
                jt0 = g - n * wp.dot(g, n)  # friction impulse re-projected on the new tangent plane
    jn[c] = j0
    jt[c] = jt0


@wp.func
def apply_impulse(
    a: int,
    b: int,
    J: wp.vec3,
    ra: wp.vec3,
    rb: wp.vec3,
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
):
    """``+J`` at ``r_a`` on body a, ``-J`` at ``r_b`` on body b (b < 0: the static world)."""
    body_v[a] = body_v[a] + J * inv_mass[a]
    body_w[a] = body_w[a] + inv_I[a] * wp.cross(ra, J)
    if b >= 0:
        body_v[b] = body_v[b] - J * inv_mass[b]
        body_w[b] = body_w[b] - inv_I[b] * wp.cross(rb, J)


@wp.kernel
def apply_warm_start(
    count: int,
    body_a: wp.array(dtype=wp.int32),
    body_b: wp.array(dtype=wp.int32),
    normal: wp.array(dtype=wp.vec3),
    r_a: wp.array(dtype=wp.vec3),
    r_b: wp.array(dtype=wp.vec3),
    jn: wp.array(dtype=float),
    jt: wp.array(dtype=wp.vec3),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
):
    """One thread, in contact order (deterministic)."""
    for c in range(count):
        J = normal[c] * jn[c] + jt[c]
        if wp.dot(J, J) > 0.0:
            apply_impulse(body_a[c], body_b[c], J, r_a[c], r_b[c], body_v, body_w, inv_mass, inv_I)


@wp.func
def solve_contact(
    c: int,
    body_a: wp.array(dtype=wp.int32),
    body_b: wp.array(dtype=wp.int32),
    normal: wp.array(dtype=wp.vec3),
    t1: wp.array(dtype=wp.vec3),
    rxa: wp.array(dtype=wp.mat33),
    rxb: wp.array(dtype=wp.mat33),
    ia: wp.array(dtype=wp.mat33),
    ib: wp.array(dtype=wp.mat33),
    mass_n: wp.array(dtype=float),
    mass_t: wp.array(dtype=wp.vec2),
    target: wp.array(dtype=float),
    mu: wp.array(dtype=float),
    jn: wp.array(dtype=float),
    jt: wp.array(dtype=wp.vec3),
    rolling: float,
    jr: wp.array(dtype=wp.vec2),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
):
    """Friction rows, rolling-resistance rows (``rolling > 0``), then the normal row, of one contact. Rows of ``rxa`` are ``r_a x d``
    and rows of ``ia`` are ``I_a^-1 (r_a x d)`` for ``d = n, u, v`` (from the prepare pass),
    so a row's point velocity is ``(v_a - v_b).d + w_a.(r_a x d) - w_b.(r_b x d)`` and its
    impulse ``lambda`` changes ``w_a`` by ``lambda I_a^-1 (r_a x d)``: no matrix products here."""
    a = body_a[c]
    b = body_b[c]
    n = normal[c]
    u = t1[c]
    v = wp.cross(n, u)
    RA = rxa[c]
    RB = rxb[c]
    IA = ia[c]
    IB = ib[c]
    ima = inv_mass[a]
    va = body_v[a]
    wa = body_w[a]
    imb = float(0.0)
    vb = wp.vec3(0.0)
    wb = wp.vec3(0.0)
    if b >= 0:
        imb = inv_mass[b]
        vb = body_v[b]
        wb = body_w[b]
    # friction (two tangent rows, accumulated impulse kept in the Coulomb disk of the current j_n)
    dv = va - vb
    vu = wp.dot(dv, u) + wp.dot(wa, RA[1]) - wp.dot(wb, RB[1])
    vv = wp.dot(dv, v) + wp.dot(wa, RA[2]) - wp.dot(wb, RB[2])
    mt = mass_t[c]
    jt_old = jt[c]
    ju0 = wp.dot(jt_old, u)
    jv0 = wp.dot(jt_old, v)
    ju = ju0 - mt[0] * vu
    jv = jv0 - mt[1] * vv
    lim = mu[c] * jn[c]
    l = wp.sqrt(ju * ju + jv * jv)
    if l > lim:
        s = lim / l
        ju = ju * s
        jv = jv * s
    du = ju - ju0
    dw = jv - jv0
    jt[c] = u * ju + v * jv
    P = u * du + v * dw
    va = va + P * ima
    wa = wa + IA[1] * du + IA[2] * dw
    vb = vb - P * imb
    wb = wb - IB[1] * du - IB[2] * dw
    # rolling resistance: two angular rows on the tangential part of w_a - w_b, the
    # accumulated couple kept in the disk |j_r| <= rolling * j_n (rolling: a length, m)
    if rolling > 0.0:
        Ia = inv_I[a]
        Ib = wp.mat33(0.0)
        if b >= 0:
            Ib = inv_I[b]
        wr = wa - wb
        kr_u = wp.dot(u, (Ia + Ib) * u)
        kr_v = wp.dot(v, (Ia + Ib) * v)
        r_old = jr[c]
        ru = r_old[0]
        rv = r_old[1]
        if kr_u > 0.0:
            ru = ru - wp.dot(wr, u) / kr_u
        if kr_v > 0.0:
            rv = rv - wp.dot(wr, v) / kr_v
        rlim = rolling * jn[c]
        rl = wp.sqrt(ru * ru + rv * rv)
        if rl > rlim:
            ru = ru * (rlim / rl)
            rv = rv * (rlim / rl)
        jr[c] = wp.vec2(ru, rv)
        Lr = u * (ru - r_old[0]) + v * (rv - r_old[1])
        wa = wa + Ia * Lr
        wb = wb - Ib * Lr
    # normal
    vn = wp.dot(va - vb, n) + wp.dot(wa, RA[0]) - wp.dot(wb, RB[0])
    j_old = jn[c]
    j_new = wp.max(j_old + mass_n[c] * (target[c] - vn), 0.0)
    jn[c] = j_new
    dj = j_new - j_old
    body_v[a] = va + n * (dj * ima)
    body_w[a] = wa + IA[0] * dj
    if b >= 0:
        body_v[b] = vb - n * (dj * imb)
        body_w[b] = wb - IB[0] * dj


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


@wp.kernel
def prepare_joints(
    parent: wp.array(dtype=wp.int32),
    child: wp.array(dtype=wp.int32),
    anchor_p: wp.array(dtype=wp.vec3),
    anchor_c: wp.array(dtype=wp.vec3),
    frame_p: wp.array(dtype=wp.quat),
    frame_c: wp.array(dtype=wp.quat),
    lower: wp.array(dtype=wp.vec3),
    upper: wp.array(dtype=wp.vec3),
    body_x: wp.array(dtype=wp.vec3),
    body_q: wp.array(dtype=wp.quat),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
    friction: wp.array(dtype=float),
    dt: float,
    beta: float,
    warm: float,
    # out
    j_rp: wp.array(dtype=wp.vec3),
    j_rc: wp.array(dtype=wp.vec3),
    j_kinv: wp.array(dtype=wp.mat33),
    j_bias: wp.array(dtype=wp.vec3),
    j_axes: wp.array(dtype=wp.mat33),
    j_lim_target: wp.array(dtype=wp.vec3),
    j_lim_mass: wp.array(dtype=wp.vec3),
    j_lim_side: wp.array(dtype=wp.vec3),
    j_lam: wp.array(dtype=wp.vec3),
    j_lam_lim: wp.array(dtype=wp.vec3),
    j_lam_b: wp.array(dtype=wp.vec3),
    j_akinv: wp.array(dtype=wp.mat33),
    j_fmax: wp.array(dtype=float),
    j_lam_f: wp.array(dtype=wp.vec3),
):
    """Point rows (3, solved as a block with ``K^-1``) and up to 3 one-sided limit rows on the
    components of the rotation vector of the child's joint frame relative to the parent's."""
    j = wp.tid()
    p = parent[j]
    c = child[j]
    qc = body_q[c]
    rc = wp.quat_rotate(qc, anchor_c[j])
    wc = body_x[c] + rc
    K = inv_mass_matrix(inv_mass[c], inv_I[c], rc)
    rp = anchor_p[j]
    wpnt = anchor_p[j]
    qp = wp.quat_identity()
    Ip = wp.mat33(0.0)
    if p >= 0:
        qp = body_q[p]
        rp = wp.quat_rotate(qp, anchor_p[j])
        wpnt = body_x[p] + rp
        K = K + inv_mass_matrix(inv_mass[p], inv_I[p], rp)
        Ip = inv_I[p]
    j_rp[j] = rp
    j_rc[j] = rc
    j_kinv[j] = wp.inverse(K)
    j_bias[j] = (wpnt - wc) * (beta / dt)
    j_lam[j] = j_lam[j] * warm
    j_lam_b[j] = wp.vec3(0.0)
    # joint friction: 3 angular rows on w_c - w_p, |impulse| <= friction dt (Coulomb)
    j_akinv[j] = wp.inverse(Ip + inv_I[c])
    j_fmax[j] = friction[j] * dt
    j_lam_f[j] = j_lam_f[j] * warm
    # limits
    Fp = qp * frame_p[j]
    Fc = qc * frame_c[j]
    th = quat_log(wp.quat_inverse(Fp) * Fc)
    # row k's Jacobian on w_c - w_p: d(th_k)/dt = (Fp J_l^-T(th) e_k) . (w_c - w_p), exact
    # for the rotation vector at any angle (the plain frame axes are only right near th = 0)
    Rf = wp.quat_to_matrix(Fp) * wp.transpose(log_jacobian_inv(th))
    j_axes[j] = Rf
    Isum = Ip + inv_I[c]
    tg = wp.vec3(0.0)
    ms = wp.vec3(0.0)
    sd = wp.vec3(0.0)
    for k in range(3):
        ax = wp.vec3(Rf[0, k], Rf[1, k], Rf[2, k])
        kk = wp.dot(ax, Isum * ax)
        if kk > 0.0:
            ms[k] = 1.0 / kk
        lo = lower[j][k]
        hi = upper[j][k]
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
    j_lim_target[j] = tg
    j_lim_mass[j] = ms
    j_lim_side[j] = sd
    j_lam_lim[j] = wp.vec3(0.0)


@wp.func
def solve_joint(
    j: int,
    parent: wp.array(dtype=wp.int32),
    child: wp.array(dtype=wp.int32),
    j_rp: wp.array(dtype=wp.vec3),
    j_rc: wp.array(dtype=wp.vec3),
    j_kinv: wp.array(dtype=wp.mat33),
    j_bias: wp.array(dtype=wp.vec3),
    j_axes: wp.array(dtype=wp.mat33),
    j_lim_target: wp.array(dtype=wp.vec3),
    j_lim_mass: wp.array(dtype=wp.vec3),
    j_lim_side: wp.array(dtype=wp.vec3),
    j_lam: wp.array(dtype=wp.vec3),
    j_lam_lim: wp.array(dtype=wp.vec3),
    j_lam_b: wp.array(dtype=wp.vec3),
    use_bias: int,
    points: int,
    j_akinv: wp.array(dtype=wp.mat33),
    j_fmax: wp.array(dtype=float),
    j_lam_f: wp.array(dtype=wp.vec3),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
):
    """One joint's limit rows, then (``points = 1``) its point block; ``points = 0`` when
    every joint's point rows are solved together by :func:`solve_joint_block`. ``use_bias = 0``: the point block
    drives the anchors' relative velocity to zero and accumulates into ``j_lam`` (the
    warm-started impulse); ``use_bias = 1``: it drives it to the Baumgarte bias and
    accumulates into ``j_lam_b``, which is never carried to the next step."""
    p = parent[j]
    c = child[j]
    # joint friction: drive the relative angular velocity to zero with an angular impulse
    # whose accumulated magnitude stays within friction * dt (a ball-joint Coulomb friction)
    fmax = j_fmax[j]
    if fmax > 0.0:
        wr = body_w[c]
        if p >= 0:
            wr = wr - body_w[p]
        f_old = j_lam_f[j]
        f_new = f_old - j_akinv[j] * wr
        ln = wp.length(f_new)
        if ln > fmax:
            f_new = f_new * (fmax / ln)
        j_lam_f[j] = f_new
        dL = f_new - f_old
        body_w[c] = body_w[c] + inv_I[c] * dL
        if p >= 0:
            body_w[p] = body_w[p] - inv_I[p] * dL
    # angular limit rows
    sd = j_lim_side[j]
    if wp.dot(sd, sd) > 0.0:
        R = j_axes[j]
        ms = j_lim_mass[j]
        tg = j_lim_target[j]
        lam = j_lam_lim[j]
        for k in range(3):
            if sd[k] != 0.0:
                ax = wp.vec3(R[0, k], R[1, k], R[2, k])
                wr = body_w[c]
                if p >= 0:
                    wr = wr - body_w[p]
                old = lam[k]
                new = old + ms[k] * (tg[k] - wp.dot(wr, ax))
                if sd[k] == 1.0:
                    new = wp.max(new, 0.0)
                elif sd[k] == -1.0:
                    new = wp.min(new, 0.0)
                lam[k] = new
                L = ax * (new - old)
                body_w[c] = body_w[c] + inv_I[c] * L
                if p >= 0:
                    body_w[p] = body_w[p] - inv_I[p] * L
        j_lam_lim[j] = lam
    if points == 0:
        return
    # point rows: child anchor velocity relative to the parent's -> the bias
    rc = j_rc[j]
    rp = j_rp[j]
    vr = body_v[c] + wp.cross(body_w[c], rc)
    if p >= 0:
        vr = vr - body_v[p] - wp.cross(body_w[p], rp)
    if use_bias != 0:
        dl = j_kinv[j] * (j_bias[j] - vr)
        j_lam_b[j] = j_lam_b[j] + dl
    else:
        dl = j_kinv[j] * (-vr)
        j_lam[j] = j_lam[j] + dl
    apply_impulse(c, p, dl, rc, rp, body_v, body_w, inv_mass, inv_I)


@wp.kernel
def apply_joint_warm_start(
    parent: wp.array(dtype=wp.int32),
    child: wp.array(dtype=wp.int32),
    j_rp: wp.array(dtype=wp.vec3),
    j_rc: wp.array(dtype=wp.vec3),
    j_lam: wp.array(dtype=wp.vec3),
    j_lam_f: wp.array(dtype=wp.vec3),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
):
    """Last step's point impulses at the CURRENT anchor offsets, and friction impulses."""
    for j in range(parent.shape[0]):
        c = child[j]
        p = parent[j]
        apply_impulse(c, p, j_lam[j], j_rc[j], j_rp[j], body_v, body_w, inv_mass, inv_I)
        L = j_lam_f[j]
        body_w[c] = body_w[c] + inv_I[c] * L
        if p >= 0:
            body_w[p] = body_w[p] - inv_I[p] * L


@wp.kernel
def solve_rows(
    iterations: int,
    count: int,
    body_a: wp.array(dtype=wp.int32),
    body_b: wp.array(dtype=wp.int32),
    normal: wp.array(dtype=wp.vec3),
    t1: wp.array(dtype=wp.vec3),
    rxa: wp.array(dtype=wp.mat33),
    rxb: wp.array(dtype=wp.mat33),
    ia: wp.array(dtype=wp.mat33),
    ib: wp.array(dtype=wp.mat33),
    mass_n: wp.array(dtype=float),
    mass_t: wp.array(dtype=wp.vec2),
    target: wp.array(dtype=float),
    mu: wp.array(dtype=float),
    jn: wp.array(dtype=float),
    jt: wp.array(dtype=wp.vec3),
    rolling: float,
    jr: wp.array(dtype=wp.vec2),
    n_joints: int,
    parent: wp.array(dtype=wp.int32),
    child: wp.array(dtype=wp.int32),
    j_rp: wp.array(dtype=wp.vec3),
    j_rc: wp.array(dtype=wp.vec3),
    j_kinv: wp.array(dtype=wp.mat33),
    j_bias: wp.array(dtype=wp.vec3),
    j_axes: wp.array(dtype=wp.mat33),
    j_lim_target: wp.array(dtype=wp.vec3),
    j_lim_mass: wp.array(dtype=wp.vec3),
    j_lim_side: wp.array(dtype=wp.vec3),
    j_lam: wp.array(dtype=wp.vec3),
    j_lam_lim: wp.array(dtype=wp.vec3),
    j_lam_b: wp.array(dtype=wp.vec3),
    bias_iterations: int,
    direct: int,
    j_L: wp.array2d(dtype=wp.float64),
    j_x: wp.array(dtype=wp.float64),
    j_akinv: wp.array(dtype=wp.mat33),
    j_fmax: wp.array(dtype=float),
    j_lam_f: wp.array(dtype=wp.vec3),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
):
    """All iterations of Gauss-Seidel over the joints, then the contacts, in one thread.
    The last ``bias_iterations`` sweeps drive the joints' anchors to the Baumgarte bias;
    the earlier ones to zero relative velocity, and only their impulse (``j_lam``) is
    warm-started next step: a position correction is a one-off push, and carrying it
    over re-applies it to bodies that are already consistent. The ContactSolver passes
    ``bias_iterations = 0`` with split joints (the default): every sweep is then
    velocity only and :func:`correct_joint_positions` closes the gaps afterwards."""
    if rolling > 0.0:
        for c in range(count):
            jr[c] = wp.vec2(0.0)
    for it in range(iterations):
        use_bias = int(0)
        if it >= iterations - bias_iterations:
            use_bias = 1
        for j in range(n_joints):
            solve_joint(
                j, parent, child, j_rp, j_rc, j_kinv, j_bias, j_axes, j_lim_target, j_lim_mass, j_lim_side,
                j_lam, j_lam_lim, j_lam_b, use_bias, 1 - direct, j_akinv, j_fmax, j_lam_f, body_v, body_w, inv_mass, inv_I,
            )  # fmt: skip
        if direct != 0 and n_joints > 0:
            solve_joint_block(
                n_joints, use_bias, parent, child, j_rp, j_rc, j_bias, j_L, j_x, j_lam, j_lam_b, body_v, body_w,
                inv_mass, inv_I,
            )  # fmt: skip
        for c in range(count):
            solve_contact(
                c, body_a, body_b, normal, t1, rxa, rxb, ia, ib, mass_n, mass_t, target, mu, jn, jt, rolling, jr,
                body_v, body_w, inv_mass, inv_I,
            )  # fmt: skip
    if bias_iterations >= iterations:
        for j in range(n_joints):  # no unbiased sweep: carry the whole impulse
            j_lam[j] = j_lam[j] + j_lam_b[j]


@wp.kernel
def correct_joint_positions(
    n_bodies: int,
    n_joints: int,
    sweeps: int,
    direct: int,
    parent: wp.array(dtype=wp.int32),
    child: wp.array(dtype=wp.int32),
    j_rp: wp.array(dtype=wp.vec3),
    j_rc: wp.array(dtype=wp.vec3),
    j_kinv: wp.array(dtype=wp.mat33),
    j_bias: wp.array(dtype=wp.vec3),
    j_L: wp.array2d(dtype=wp.float64),
    j_x: wp.array(dtype=wp.float64),
    j_lam_b: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
    dt: float,
    pv: wp.array(dtype=wp.vec3),
    pw: wp.array(dtype=wp.vec3),
    body_x: wp.array(dtype=wp.vec3),
    body_q: wp.array(dtype=wp.quat),
):
    """Split-impulse position correction of the joints' anchors (one thread): pseudo
    velocities ``pv, pw`` start at zero, the point rows drive every anchor pair's relative
    pseudo velocity to the Baumgarte bias ``beta * gap / dt`` (the exact block when
    ``direct``, else ``sweeps`` Gauss-Seidel sweeps), and the poses move by them,
    ``x += pv dt``, ``q += dt/2 [pw, 0] q``. The velocities and momenta never see the
    bias, so closing a gap adds no kinetic energy: velocity-level Baumgarte left each
    correction in the momentum, which kept resting bodies jittering wherever a contact
    or another joint pushed back (split impulses, as Bullet's ``m_splitImpulse`` does
    for contacts). Where the stage contract bends: this moves ``body_x``/``body_q``
    before the pose update (by ``beta`` of the gaps, millimetres at most)."""
    for i in range(n_bodies):
        pv[i] = wp.vec3(0.0)
        pw[i] = wp.vec3(0.0)
    for j in range(n_joints):
        j_lam_b[j] = wp.vec3(0.0)
    if direct != 0:
        solve_joint_block(
            n_joints, 1, parent, child, j_rp, j_rc, j_bias, j_L, j_x, j_lam_b, j_lam_b, pv, pw, inv_mass, inv_I
        )
    else:
        for _sweep in range(sweeps):
            for j in range(n_joints):
                c = child[j]
                p = parent[j]
                rc = j_rc[j]
                rp = j_rp[j]
                vr = pv[c] + wp.cross(pw[c], rc)
                if p >= 0:
                    vr = vr - pv[p] - wp.cross(pw[p], rp)
                dl = j_kinv[j] * (j_bias[j] - vr)
                j_lam_b[j] = j_lam_b[j] + dl
                apply_impulse(c, p, dl, rc, rp, pv, pw, inv_mass, inv_I)
    for i in range(n_bodies):
        if inv_mass[i] > 0.0:
            body_x[i] = body_x[i] + pv[i] * dt
            w = pw[i]
            if wp.dot(w, w) > 0.0:
                q = body_q[i]
                dq = wp.quat(w[0], w[1], w[2], 0.0) * q
                body_q[i] = wp.normalize(
                    wp.quat(
                        q[0] + 0.5 * dt * dq[0],
                        q[1] + 0.5 * dt * dq[1],
                        q[2] + 0.5 * dt * dq[2],
                        q[3] + 0.5 * dt * dq[3],
                    )
                )
