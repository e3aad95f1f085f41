"""Rigid-body kernels: world inertia, offset-point kinematics, the inverse mass
matrix, the force clear and the two orientation integrators.

Equations from the CSE169 review, "Rigid body dynamics": ``I = R I0 R^T``,
``w = I^-1 L``, ``v_p = v + w x r``, ``a_p = a + wdot x r + w x (w x r)``,
``K = m^-1 1 - [r]x I^-1 [r]x`` (the inverse mass matrix of one body at the
offset ``r``; two bodies' ``K(r1, r2) = K1(r1) + K2(r2)``). Warp quaternions are
``(x, y, z, w)`` and rotate body to world; matrices act on column vectors.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

NO_FAULT = 2147483647

EXPLICIT = wp.constant(0)  # the course's step: rotate by |w| dt about w (w from L at the step's start)
SPLIT = wp.constant(1)  # Lie-group splitting of the free-body flow (exact rotations about body axes)


@wp.func
def skew(r: wp.vec3) -> wp.mat33:
    """The cross-product matrix ``[r]x`` (``[r]x a = r x a``)."""
    return wp.mat33(0.0, -r[2], r[1], r[2], 0.0, -r[0], -r[1], r[0], 0.0)


@wp.func
def world_inertia(q: wp.quat, I0: wp.mat33) -> wp.mat33:
    """World inertia ``R I0 R^T`` (kg m^2) of a body at orientation ``q``."""
    R = wp.quat_to_matrix(q)
    return R * I0 * wp.transpose(R)


@wp.func
def world_inv_inertia(q: wp.quat, inv_I0: wp.mat33) -> wp.mat33:
    """World inverse inertia ``R I0^-1 R^T`` (1/(kg m^2)); zeros stay zeros (static bodies)."""
    R = wp.quat_to_matrix(q)
    return R * inv_I0 * wp.transpose(R)


@wp.func
def point_velocity(v: wp.vec3, w: wp.vec3, r: wp.vec3) -> wp.vec3:
    """Velocity (m/s) of the point at world offset ``r`` (m) from the centre of mass."""
    return v + wp.cross(w, r)


@wp.func
def point_acceleration(a: wp.vec3, w: wp.vec3, wdot: wp.vec3, r: wp.vec3) -> wp.vec3:
    """Acceleration (m/s^2) of the point at world offset ``r``: ``a + wdot x r + w x (w x r)``."""
    return a + wp.cross(wdot, r) + wp.cross(w, wp.cross(w, r))


@wp.func
def angular_acceleration(q: wp.quat, I0: wp.mat33, inv_I0: wp.mat33, w: wp.vec3, tau: wp.vec3) -> wp.vec3:
    """Euler's equations in the world frame: ``wdot = I^-1 (tau - w x I w)`` (rad/s^2)."""
    Iw = world_inertia(q, I0)
    return world_inv_inertia(q, inv_I0) * (tau - wp.cross(w, Iw * w))


@wp.func
def inv_mass_matrix(m_inv: float, Iinv_w: wp.mat33, r: wp.vec3) -> wp.mat33:
    """The course's ``K = m^-1 1 - [r]x I^-1 [r]x`` for one body at world offset ``r``:
    the velocity change of that point per unit impulse applied there (1/kg)."""
    rx = skew(r)
    return wp.identity(3, dtype=float) * m_inv - rx * Iinv_w * rx


@wp.func
def rotate_about(q: wp.quat, axis: wp.vec3, angle: float) -> wp.quat:
    """``q`` followed by a rotation of ``angle`` rad about the world ``axis`` (unit)."""
    return wp.normalize(wp.quat_from_axis_angle(axis, angle) * q)


@wp.func
def advance_explicit(q: wp.quat, w: wp.vec3, dt: float) -> wp.quat:
    """The course's orientation update: rotate by the rotation vector ``w dt`` (exact for
    constant ``w``), then renormalise."""
    s = wp.length(w)
    if s * dt < 1.0e-12:
        return q
    return rotate_about(q, w / s, s * dt)


@wp.func
def free_flow_axis(q: wp.quatd, L: wp.vec3d, axis: wp.vec3d, inv_Ik: wp.float64, h: wp.float64) -> wp.quatd:
    """The exact flow over ``h`` s of the free-body energy's term ``Pi_k^2 / (2 I_k)``:
    a rotation about body axis ``k`` by ``Pi_k h / I_k`` (``Pi = R^T L``, the body-frame
    angular momentum); world ``L`` is unchanged by it. Float64: see :func:`advance_split`."""
    pi = wp.quat_rotate_inv(q, L)
    angle = wp.dot(pi, axis) * inv_Ik * h
    return q * wp.quat_from_axis_angle(axis, angle)


@wp.func
def advance_split(q32: wp.quat, L32: wp.vec3, inv_I0: wp.mat33, dt: float) -> wp.quat:
    """Strang splitting ``X(h/2) Y(h/2) Z(h) Y(h/2) X(h/2)`` of the torque-free flow
    (McLachlan 1993; Reich 1994): each factor is an exact rotation about a principal
    axis, so world ``L`` is conserved exactly and the energy error stays O(dt^2),
    bounded, without drift (a symplectic Lie-group integrator). The five rotations are
    composed in float64 and rounded to float32 once, so round-off adds one float32
    rounding of ``q`` per step rather than a dozen."""
    q = wp.quatd(wp.float64(q32[0]), wp.float64(q32[1]), wp.float64(q32[2]), wp.float64(q32[3]))
    L = wp.vec3d(wp.float64(L32[0]), wp.float64(L32[1]), wp.float64(L32[2]))
    ex = wp.vec3d(wp.float64(1.0), wp.float64(0.0), wp.float64(0.0))
    ey = wp.vec3d(wp.float64(0.0), wp.float64(1.0), wp.float64(0.0))
    ez = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(1.0))
    h = wp.float64(dt)
    hh = wp.float64(0.5) * h
    ix = wp.float64(inv_I0[0, 0])
    iy = wp.float64(inv_I0[1, 1])
    iz = wp.float64(inv_I0[2, 2])
    q = free_flow_axis(q, L, ex, ix, hh)
    q = free_flow_axis(q, L, ey, iy, hh)
    q = free_flow_axis(q, L, ez, iz, h)
    q = free_flow_axis(q, L, ey, iy, hh)
    q = free_flow_axis(q, L, ex, ix, hh)
    q = wp.normalize(q)
    return wp.quat(float(q[0]), float(q[1]), float(q[2]), float(q[3]))


@wp.func
def finite3(a: wp.vec3, b: wp.vec3) -> bool:
    z = wp.vec3(0.0)
    return wp.dot(a, z) + wp.dot(b, z) == 0.0


@wp.func
def flag_fault(i: int, status: wp.array(dtype=wp.int32)):
    step = status[0] - 1
    wp.atomic_min(status, 1, step)
    if status[1] == step:
        wp.atomic_min(status, 2, i)


@wp.kernel
def body_clear(
    first: int,
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    status: wp.array(dtype=wp.int32),
    mass: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    g: wp.vec3,
):
    """``f = m g`` on dynamic bodies (0 on static ones, and ``g = 0`` gives a plain clear),
    ``t = 0``; thread 0 advances the step counter ``status[0]``."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] > 0.0:
        f[i] = mass[i] * g
    else:
        f[i] = wp.vec3(0.0)
    t[i] = wp.vec3(0.0)
    if i == 0:
        status[0] = status[0] + 1


@wp.func
def momenta_to_velocity(
    i: int,
    q: wp.array(dtype=wp.quat),
    P: wp.array(dtype=wp.vec3),
    L: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I0: wp.array(dtype=wp.mat33),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    dt: float,
):
    """Step 1 of the contract: ``P += f dt, L += tau dt, v = P/m, w = R I0^-1 R^T L``."""
    Pn = P[i] + f[i] * dt
    Ln = L[i] + t[i] * dt
    P[i] = Pn
    L[i] = Ln
    v[i] = Pn * inv_mass[i]
    w[i] = world_inv_inertia(q[i], inv_I0[i]) * Ln


@wp.func
def advance_pose(
    i: int,
    variant: int,
    x: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    L: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    inv_I0: wp.array(dtype=wp.mat33),
    dt: float,
    status: wp.array(dtype=wp.int32),
):
    """``x += v dt``; the orientation advanced by the chosen variant (the split variant
    also refreshes ``w = I^-1 L`` at the new orientation); flags a non-finite body."""
    qi = q[i]
    vi = v[i]
    wi = w[i]
    Li = L[i]
    xn = x[i] + vi * dt
    if variant == SPLIT:
        qn = advance_split(qi, Li, inv_I0[i], dt)
        wi = world_inv_inertia(qn, inv_I0[i]) * Li
        w[i] = wi
    else:
        qn = advance_explicit(qi, wi, dt)
    x[i] = xn
    q[i] = qn
    qv = wp.vec3(qn[0], qn[1], qn[2])
    if not (finite3(xn, vi) and finite3(Li, qv) and finite3(wi, wp.vec3(qn[3]))):
        flag_fault(i, status)


@wp.kernel
def body_velocities(
    first: int,
    q: wp.array(dtype=wp.quat),
    P: wp.array(dtype=wp.vec3),
    L: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    inv_I0: wp.array(dtype=wp.mat33),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    dt: float,
    v_pre: wp.array(dtype=wp.vec3),
    w_pre: wp.array(dtype=wp.vec3),
    awake: wp.array(dtype=wp.int32),
    mass: wp.array(dtype=float),
    g: wp.vec3,
):
    """Momenta from forces, then velocities (dynamic, awake bodies; static and sleeping
    ones keep v, w); the velocities are kept in ``v_pre, w_pre`` for :func:`body_advance`.
    A sleeping body wakes when a force other than the fused gravity ``m g`` (exactly what
    :func:`body_clear` wrote) or a torque acts on it."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] > 0.0:
        if awake[i] == 0:
            df = f[i] - mass[i] * g
            if wp.dot(df, df) + wp.dot(t[i], t[i]) > 0.0:
                awake[i] = 2  # woken by a force (the contact stage restarts its sleep timer)
        if awake[i] != 0:
            momenta_to_velocity(i, q, P, L, f, t, inv_mass, inv_I0, v, w, dt)
    v_pre[i] = v[i]
    w_pre[i] = w[i]


@wp.kernel
def body_advance(
    first: int,
    variant: int,
    x: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    P: wp.array(dtype=wp.vec3),
    L: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    v_pre: wp.array(dtype=wp.vec3),
    w_pre: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    I0: wp.array(dtype=wp.mat33),
    inv_I0: wp.array(dtype=wp.mat33),
    dt: float,
    status: wp.array(dtype=wp.int32),
    awake: wp.array(dtype=wp.int32),
):
    """Momenta from the stage-corrected velocities, ``P += m (v - v_pre)``,
    ``L += I (w - w_pre)`` (equal to ``P = m v, L = I w``, but exact where no stage
    acted: no float32 round trip through ``I^-1``), then the pose (dynamic, awake bodies)."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] > 0.0 and awake[i] != 0:
        dv = v[i] - v_pre[i]
        dw = w[i] - w_pre[i]
        if wp.dot(dv, dv) > 0.0:
            P[i] = P[i] + mass[i] * dv
        if wp.dot(dw, dw) > 0.0:
            L[i] = L[i] + world_inertia(q[i], I0[i]) * dw
        advance_pose(i, variant, x, q, L, v, w, inv_I0, dt, status)


@wp.kernel
def body_step(
    first: int,
    variant: int,
    x: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    P: wp.array(dtype=wp.vec3),
    L: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    I0: wp.array(dtype=wp.mat33),
    inv_I0: wp.array(dtype=wp.mat33),
    dt: float,
    status: wp.array(dtype=wp.int32),
    awake: wp.array(dtype=wp.int32),
):
    """Steps 1 and 3 fused in one thread (a solver with no velocity stages; awake bodies)."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] > 0.0 and awake[i] != 0:
        momenta_to_velocity(i, q, P, L, f, t, inv_mass, inv_I0, v, w, dt)
        advance_pose(i, variant, x, q, L, v, w, inv_I0, dt, status)


@wp.kernel
def body_point_velocities(
    body: wp.array(dtype=int),
    r_body: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    out: wp.array(dtype=wp.vec3),
):
    """World velocity of point k fixed at body-frame offset ``r_body[k]`` on body ``body[k]``."""
    k = wp.tid()
    b = body[k]
    out[k] = point_velocity(v[b], w[b], wp.quat_rotate(q[b], r_body[k]))


@wp.kernel
def body_point_accelerations(
    body: wp.array(dtype=int),
    r_body: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    w: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    I0: wp.array(dtype=wp.mat33),
    inv_I0: wp.array(dtype=wp.mat33),
    out: wp.array(dtype=wp.vec3),
):
    """World acceleration of point k (fixed on body ``body[k]``) under the accumulated
    force and torque: ``a = f/m``, ``wdot`` from Euler's equations."""
    k = wp.tid()
    b = body[k]
    qb = q[b]
    wdot = angular_acceleration(qb, I0[b], inv_I0[b], w[b], t[b])
    out[k] = point_acceleration(f[b] * inv_mass[b], w[b], wdot, wp.quat_rotate(qb, r_body[k]))


@wp.kernel
def pair_inv_mass_matrix(
    b1: wp.array(dtype=int),
    b2: wp.array(dtype=int),
    r1: wp.array(dtype=wp.vec3),
    r2: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    inv_mass: wp.array(dtype=float),
    inv_I0: wp.array(dtype=wp.mat33),
    out: wp.array(dtype=wp.mat33),
):
    """``K(r1, r2) = K1(r1) + K2(r2)`` for world offsets ``r1, r2``; body -1 is the world."""
    k = wp.tid()
    K = wp.mat33(0.0)
    i = b1[k]
    j = b2[k]
    if i >= 0:
        K = K + inv_mass_matrix(inv_mass[i], world_inv_inertia(q[i], inv_I0[i]), r1[k])
    if j >= 0:
        K = K + inv_mass_matrix(inv_mass[j], world_inv_inertia(q[j], inv_I0[j]), r2[k])
    out[k] = K


@wp.kernel
def joint_angular_damping(
    parent: wp.array(dtype=wp.int32),
    child: wp.array(dtype=wp.int32),
    q: wp.array(dtype=wp.quat),
    inv_I0: wp.array(dtype=wp.mat33),
    fraction: float,
    w: wp.array(dtype=wp.vec3),
):
    """Joint friction: per joint (in order, one thread: deterministic) remove ``fraction``
    of the relative angular velocity ``w_c - w_p`` with an equal and opposite angular
    impulse ``L = -fraction (I_c^-1 + I_p^-1)^-1 (w_c - w_p)`` (angular momentum kept;
    never overshoots for ``fraction`` in [0, 1]). Parent -1 is the static world."""
    for j in range(parent.shape[0]):
        c = child[j]
        p = parent[j]
        Ic = world_inv_inertia(q[c], inv_I0[c])
        K = Ic
        wr = w[c]
        Ip = wp.mat33(0.0)
        if p >= 0:
            Ip = world_inv_inertia(q[p], inv_I0[p])
            K = K + Ip
            wr = wr - w[p]
        if wp.determinant(K) > 0.0:
            L = -fraction * (wp.inverse(K) * wr)
            w[c] = w[c] + Ic * L
            if p >= 0:
                w[p] = w[p] - Ip * L
