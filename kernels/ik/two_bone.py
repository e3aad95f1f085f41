"""Analytic two-bone IK (law of cosines with a pole vector), one thread per chain.

A chain is hip (a ball joint: rx, ry, rz, ``L = T(o) Rz Ry Rx``) -> knee (one
rotational DOF solved, the joint's other DOFs held) -> an end point ``e`` in
the knee's frame. With ``u`` the knee offset seen past the knee's later DOF
rotations and ``v`` the end point past its earlier ones, the hip-to-end
distance is ``|u + R_a(phi) v|``, so the knee angle solves the law of cosines
``|u|^2 + |v|^2 + 2 u . R_a(phi) v = d^2`` exactly
(CSE169 review, "Inverse kinematics: analytic two-bone"):
``u . R_a(phi) v = p + A cos(phi) + B sin(phi)``,
``phi = atan2(B, A) +- acos((c - p) / sqrt(A^2 + B^2))``. The hip then swings
the end onto the target direction and twists about it so that the knee lies in
the plane of the target and the pole point.
"""

import warp as wp

from ..rig.skeleton import DOF_ROTATE, SkeletonModel, joint_world

wp.set_module_options({"enable_backward": False})

PI = wp.constant(3.14159265358979)
TWO_PI = wp.constant(6.28318530717959)


@wp.func
def dof_quat(skel: SkeletonModel, dofs: wp.array2d(dtype=float), n: int, d0: int, d1: int):
    """Product of the rotations of DOFs ``d0 .. d1-1`` (applied in order), clamped values."""
    q = wp.quat_identity(dtype=float)
    d = d0
    while d < d1:
        if skel.dof_kind[d] == DOF_ROTATE:
            val = wp.clamp(dofs[n, d], skel.dof_min[d], skel.dof_max[d])
            q = wp.quat_from_axis_angle(skel.dof_axis[d], val) * q
        d += 1
    return q


@wp.func
def nearest_turn(a: float, ref: float):
    """``a + 2 pi k`` closest to ``ref`` (keeps angles continuous from frame to frame)."""
    return a - TWO_PI * wp.round((a - ref) / TWO_PI)


@wp.func
def euler_xyz(m: wp.mat33, ref: wp.vec3):
    """Angles ``(x, y, z)`` with ``m = Rz(z) Ry(y) Rx(x)``, each turned nearest to ``ref``."""
    sy = wp.clamp(-m[2, 0], -1.0, 1.0)
    y = wp.asin(sy)
    x = float(0.0)
    z = float(0.0)
    if wp.abs(sy) < 0.99999:
        x = wp.atan2(m[2, 1], m[2, 2])
        z = wp.atan2(m[1, 0], m[0, 0])
    else:  # gimbal lock: only x - z (or x + z) is defined; keep x
        x = ref[0]
        if sy > 0.0:
            z = x - wp.atan2(m[0, 1], m[1, 1])
        else:
            z = wp.atan2(-m[0, 1], m[1, 1]) - x
    return wp.vec3(nearest_turn(x, ref[0]), nearest_turn(y, ref[1]), nearest_turn(z, ref[2]))


@wp.func
def in_limits(a: float, lo: float, hi: float):
    return a >= lo - 1.0e-6 and a <= hi + 1.0e-6


@wp.kernel
def two_bone_solve(
    skel: SkeletonModel,
    dofs: wp.array2d(dtype=float),
    hip: wp.array(dtype=wp.int32),
    knee: wp.array(dtype=wp.int32),
    knee_dof: wp.array(dtype=wp.int32),
    end: wp.array(dtype=wp.vec3),
    targets: wp.array2d(dtype=wp.vec3),
    poles: wp.array2d(dtype=wp.vec3),
    use_pole: int,
    out: wp.array2d(dtype=float),
    error: wp.array2d(dtype=float),
    reach: wp.array2d(dtype=wp.int32),
):
    """Solve chain c of instance n: writes the hip's three DOFs and the knee DOF into ``out``,
    the end's distance to the target (m) into ``error`` and 1/0 (target within reach) into ``reach``."""
    n, c = wp.tid()
    h = hip[c]
    k = knee[c]
    kd = knee_dof[c]
    g = targets[n, c]
    # the hip's parent-side frame and the hip position (independent of the hip's own DOFs)
    par = skel.parent[h]
    wp_ = wp.transform_identity(dtype=float)
    if par >= 0:
        wp_ = joint_world(skel, dofs, n, par)
    hip_pos = wp.transform_point(wp_, skel.offset[h])
    qp = wp.transform_get_rotation(wp_)

    # knee: solve the hinge angle by the law of cosines
    ks = skel.dof_start[k]
    ke = skel.dof_start[k + 1]
    q_before = dof_quat(skel, dofs, n, ks, kd)
    q_after = dof_quat(skel, dofs, n, kd + 1, ke)
    o_k = skel.offset[k]
    u = wp.quat_rotate_inv(q_after, o_k)
    v = wp.quat_rotate(q_before, end[c])
    a = skel.dof_axis[kd]
    av = wp.dot(a, v)
    ua = wp.dot(u, a)
    p = ua * av
    A = wp.dot(u, v) - p
    B = wp.dot(u, wp.cross(a, v))
    M = wp.sqrt(A * A + B * B)
    uu = wp.dot(u, u)
    vv = wp.dot(v, v)
    to_goal = g - hip_pos
    dist = wp.length(to_goal)
    dmax = wp.sqrt(wp.max(uu + vv + 2.0 * (p + M), 0.0))
    dmin = wp.sqrt(wp.max(uu + vv + 2.0 * (p - M), 0.0))
    d = wp.clamp(dist, dmin, dmax)
    ok = int(1)
    if dist > dmax + 1.0e-5 or dist < dmin - 1.0e-5:
        ok = 0
    cur = wp.clamp(dofs[n, kd], skel.dof_min[kd], skel.dof_max[kd])
    phi = cur
    if M > 1.0e-9:
        cc = wp.clamp(((d * d - uu - vv) * 0.5 - p) / M, -1.0, 1.0)
        base = wp.atan2(B, A)
        alpha = wp.acos(cc)
        lo = skel.dof_min[kd]
        hi = skel.dof_max[kd]
        p1 = nearest_turn(base + alpha, cur)
        p2 = nearest_turn(base - alpha, cur)
        i1 = in_limits(p1, lo, hi)
        i2 = in_limits(p2, lo, hi)
        if i1 and not i2:
            phi = p1
        elif i2 and not i1:
            phi = p2
        else:
            phi = p1
            if wp.abs(p2 - cur) < wp.abs(p1 - cur):
                phi = p2
            if not i1:
                phi = wp.clamp(phi, lo, hi)
                ok = 0
    rk = q_after * wp.quat_from_axis_angle(a, phi) * q_before
    f_h = o_k + wp.quat_rotate(rk, end[c])  # end point in the hip's frame

    # hip: swing the end onto the goal direction, then twist the knee toward the pole
    hs = skel.dof_start[h]
    ref = wp.vec3(dofs[n, hs], dofs[n, hs + 1], dofs[n, hs + 2])
    q_cur = dof_quat(skel, dofs, n, hs, hs + 3)
    t_loc = wp.quat_rotate_inv(qp, to_goal)
    q_h = q_cur
    f_now = wp.quat_rotate(q_cur, f_h)
    if wp.length(t_loc) > 1.0e-7 and wp.length(f_now) > 1.0e-7:
        t_hat = wp.normalize(t_loc)
        q_h = wp.quat_between_vectors(wp.normalize(f_now), t_hat) * q_cur
        if use_pole != 0:
            pole_loc = wp.quat_rotate_inv(qp, poles[n, c] - hip_pos)
            kn = wp.quat_rotate(q_h, o_k)
            k_perp = kn - wp.dot(kn, t_hat) * t_hat
            p_perp = pole_loc - wp.dot(pole_loc, t_hat) * t_hat
            if wp.length(k_perp) > 1.0e-7 and wp.length(p_perp) > 1.0e-7:
                ang = wp.atan2(wp.dot(t_hat, wp.cross(k_perp, p_perp)), wp.dot(k_perp, p_perp))
                q_h = wp.quat_from_axis_angle(t_hat, ang) * q_h
    e = euler_xyz(wp.quat_to_matrix(q_h), ref)
    for i in range(3):
        val = e[i]
        lo = skel.dof_min[hs + i]
        hi = skel.dof_max[hs + i]
        if val < lo or val > hi:
            ok = 0
        out[n, hs + i] = wp.clamp(val, lo, hi)
    out[n, kd] = phi
    # the end point as FK will place it (clamped hip angles)
    qh = (
        wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), out[n, hs + 2])
        * wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), out[n, hs + 1])
        * wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), out[n, hs])
    )
    foot = hip_pos + wp.quat_rotate(qp, wp.quat_rotate(qh, f_h))
    error[n, c] = wp.length(foot - g)
    reach[n, c] = ok
