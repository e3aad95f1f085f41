"""Cyclic coordinate descent (CSE169 review, "IK: Cyclic Coordinate Descent"): each
joint in turn, from the effector end to the root, set by inverse trigonometry.

Two kinds of step, in the sweep order of :class:`~warpanim.kernels.ik.common.IKChain`:

* one DOF: the rotation about its world axis ``a`` that minimises its goals' weighted
  squared error exactly, ``theta = atan2(sum w a.(u x v), sum w u.v)`` with ``u, v`` the
  effector and the goal about the pivot, projected on the plane normal to ``a``
  (orientation goals add their frames' axis pairs, aim goals the aim and target
  directions); a translation moves by the weighted mean of ``a.(g - e)``;
* a whole ball joint (rx, ry, rz; ``L = T Rz Ry Rx``): the rotation about the joint
  that best maps every effector vector onto its goal, the shortest arc for one pair
  and the Kabsch/Wahba solution ``R = U diag(1, 1, det(U V^T)) V^T`` of
  ``sum w v u^T = U S V^T`` for several (Kabsch 1976), turned back into the joint's
  Euler angles on the branch nearest the current ones, then clamped to the limits.

Each step turns the effectors with it, so the sweep needs one FK per iteration: a
joint's world frame depends only on joints the sweep has not reached yet.
"""

import warp as wp

from ..rig.skeleton import DOF_ROTATE, SkeletonModel
from .common import IKChain, IKParams, IKScratch, dof_frame

wp.set_module_options({"enable_backward": False})

PI = wp.constant(3.14159265358979)


@wp.func
def wrap_near(x: float, ref: float):
    """``x`` plus a multiple of 2 pi, within pi of ``ref``."""
    d = x - ref
    d = d - 2.0 * PI * wp.floor((d + PI) / (2.0 * PI))
    return ref + d


@wp.func
def euler_zyx(r: wp.mat33, a0: float, b0: float, c0: float):
    """Angles ``(a, b, c)`` with ``r = Rz(c) Ry(b) Rx(a)``, of the two branches the one
    nearest ``(a0, b0, c0)``, each unwrapped to within pi of it."""
    b = wp.atan2(-r[2, 0], wp.sqrt(r[0, 0] * r[0, 0] + r[1, 0] * r[1, 0]))
    a = wp.atan2(r[2, 1], r[2, 2])
    c = wp.atan2(r[1, 0], r[0, 0])
    a1 = wrap_near(a, a0)
    b1 = wrap_near(b, b0)
    c1 = wrap_near(c, c0)
    a2 = wrap_near(a + PI, a0)
    b2 = wrap_near(PI - b, b0)
    c2 = wrap_near(c + PI, c0)
    d1 = (a1 - a0) * (a1 - a0) + (b1 - b0) * (b1 - b0) + (c1 - c0) * (c1 - c0)
    d2 = (a2 - a0) * (a2 - a0) + (b2 - b0) * (b2 - b0) + (c2 - c0) * (c2 - c0)
    if d2 < d1:
        return wp.vec3(a2, b2, c2)
    return wp.vec3(a1, b1, c1)


@wp.func
def zyx(a: float, b: float, c: float):
    """``Rz(c) Ry(b) Rx(a)`` as a quaternion."""
    return (
        wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), c)
        * wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), b)
        * wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), a)
    )


@wp.func
def turn_effectors(chain: IKChain, s: IKScratch, n: int, a: int, pivot: wp.vec3, turn: wp.quat):
    for g in range(chain.goal_joint.shape[0]):
        if chain.affects[g, a] != 0:
            s.eff_pos[n, g] = pivot + wp.quat_rotate(turn, s.eff_pos[n, g] - pivot)
            s.eff_rot[n, g] = turn * s.eff_rot[n, g]


@wp.func
def ball_step(
    skel: SkeletonModel,
    chain: IKChain,
    params: IKParams,
    dofs: wp.array2d(dtype=float),
    t_pos: wp.array2d(dtype=wp.vec3),
    t_rot: wp.array2d(dtype=wp.quat),
    s: IKScratch,
    n: int,
    a: int,
):
    """Turn the ball joint whose rx is active DOF a (ry, rz follow it)."""
    d = chain.dofs[a]
    j = chain.dof_joint[a]
    axis, pivot = dof_frame(skel, dofs, n, d, j, s.world)
    p = skel.parent[j]
    q_pw = wp.quat_identity(dtype=float)
    if p >= 0:
        q_pw = wp.transform_get_rotation(s.world[n, p])
    B = wp.mat33(0.0)
    pairs = int(0)
    u1 = wp.vec3(0.0)
    v1 = wp.vec3(0.0)
    for g in range(chain.goal_joint.shape[0]):
        if chain.affects[g, a] != 0:
            w = chain.goal_weight[g]
            if w > 0.0:
                u1 = s.eff_pos[n, g] - pivot
                v1 = t_pos[n, g] - pivot
                B += w * wp.outer(v1, u1)
                pairs += 1
            wr = chain.goal_rot_weight[g]
            if chain.goal_rot_row[g] >= 0 and wr > 0.0:
                aim = chain.goal_aim[g]
                if wp.length(aim) > 0.0:
                    u1 = wp.quat_rotate(s.eff_rot[n, g], aim)
                    v1 = t_pos[n, g] - s.eff_pos[n, g]
                    if wp.length(v1) > 1.0e-9:
                        v1 = wp.normalize(v1)
                    B += wr * wp.outer(v1, u1)
                    pairs += 1
                else:
                    for k in range(3):
                        e_k = wp.vec3(0.0)
                        e_k[k] = 1.0
                        u1 = wp.quat_rotate(s.eff_rot[n, g], e_k)
                        v1 = wp.quat_rotate(t_rot[n, g], e_k)
                        B += wr * wp.outer(v1, u1)
                    pairs += 3
    turn = wp.quat_identity(dtype=float)
    if pairs == 1:
        # the shortest arc from u to v
        c = wp.cross(u1, v1)
        lc = wp.length(c)
        if lc > 1.0e-12:
            turn = wp.quat_from_axis_angle(c / lc, wp.atan2(lc, wp.dot(u1, v1)))
    elif pairs > 1:
        U = wp.mat33()
        sig = wp.vec3()
        V = wp.mat33()
        wp.svd3(B, U, sig, V)
        det = wp.determinant(U * wp.transpose(V))
        D = wp.diag(wp.vec3(1.0, 1.0, wp.sign(det)))
        turn = wp.quat_from_matrix(U * D * wp.transpose(V))
    # at most max_angle per step
    tv = wp.vec3(turn[0], turn[1], turn[2])
    tw = turn[3]
    if tw < 0.0:
        tv = -tv
        tw = -tw
    lv = wp.length(tv)
    ang = 2.0 * wp.atan2(lv, tw)
    if ang > params.max_angle and lv > 1.0e-12:
        turn = wp.quat_from_axis_angle(tv / lv, params.max_angle)
    # into the joint's frame: L' = R_pw^T turn R_pw L
    a0 = dofs[n, d]
    b0 = dofs[n, d + 1]
    c0 = dofs[n, d + 2]
    q_old = zyx(a0, b0, c0)
    q_new = wp.quat_inverse(q_pw) * turn * q_pw * q_old
    e = euler_zyx(wp.quat_to_matrix(q_new), a0, b0, c0)
    na = wp.clamp(e[0], skel.dof_min[d], skel.dof_max[d])
    nb = wp.clamp(e[1], skel.dof_min[d + 1], skel.dof_max[d + 1])
    nc = wp.clamp(e[2], skel.dof_min[d + 2], skel.dof_max[d + 2])
    dofs[n, d] = na
    dofs[n, d + 1] = nb
    dofs[n, d + 2] = nc
    # the turn actually made (after the limits), in world space
    applied = q_pw * zyx(na, nb, nc) * wp.quat_inverse(q_old) * wp.quat_inverse(q_pw)
    turn_effectors(chain, s, n, a, pivot, applied)


@wp.func
def dof_step(
    skel: SkeletonModel,
    chain: IKChain,
    params: IKParams,
    dofs: wp.array2d(dtype=float),
    t_pos: wp.array2d(dtype=wp.vec3),
    t_rot: wp.array2d(dtype=wp.quat),
    s: IKScratch,
    n: int,
    a: int,
):
    """Set active DOF a alone (rotation by the exact atan2 angle, translation by the mean)."""
    G = chain.goal_joint.shape[0]
    d = chain.dofs[a]
    axis, pivot = dof_frame(skel, dofs, n, d, chain.dof_joint[a], s.world)
    old = dofs[n, d]
    if skel.dof_kind[d] == DOF_ROTATE:
        sn = float(0.0)
        cs = float(0.0)
        for g in range(G):
            if chain.affects[g, a] != 0:
                wpos = chain.goal_weight[g]
                if wpos > 0.0:
                    u = s.eff_pos[n, g] - pivot
                    v = t_pos[n, g] - pivot
                    u = u - axis * wp.dot(axis, u)
                    v = v - axis * wp.dot(axis, v)
                    sn += wpos * wp.dot(axis, wp.cross(u, v))
                    cs += wpos * wp.dot(u, v)
                wr = chain.goal_rot_weight[g]
                if chain.goal_rot_row[g] >= 0 and wr > 0.0:
                    aim = chain.goal_aim[g]
                    if wp.length(aim) > 0.0:
                        u = wp.quat_rotate(s.eff_rot[n, g], aim)
                        v = t_pos[n, g] - s.eff_pos[n, g]
                        if wp.length(v) > 1.0e-9:
                            v = wp.normalize(v)
                        u = u - axis * wp.dot(axis, u)
                        v = v - axis * wp.dot(axis, v)
                        sn += wr * wp.dot(axis, wp.cross(u, v))
                        cs += wr * wp.dot(u, v)
                    else:
                        for k in range(3):
                            e_k = wp.vec3(0.0)
                            e_k[k] = 1.0
                            u = wp.quat_rotate(s.eff_rot[n, g], e_k)
                            v = wp.quat_rotate(t_rot[n, g], e_k)
                            u = u - axis * wp.dot(axis, u)
                            v = v - axis * wp.dot(axis, v)
                            sn += wr * wp.dot(axis, wp.cross(u, v))
                            cs += wr * wp.dot(u, v)
        ang = wp.clamp(wp.atan2(sn, cs), -params.max_angle, params.max_angle)
        new = wp.clamp(old + ang, skel.dof_min[d], skel.dof_max[d])
        dofs[n, d] = new
        turn_effectors(chain, s, n, a, pivot, wp.quat_from_axis_angle(axis, new - old))
    else:
        num = float(0.0)
        den = float(0.0)
        for g in range(G):
            if chain.affects[g, a] != 0 and chain.goal_weight[g] > 0.0:
                num += chain.goal_weight[g] * wp.dot(axis, t_pos[n, g] - s.eff_pos[n, g])
                den += chain.goal_weight[g]
        if den > 0.0:
            step = wp.clamp(num / den, -params.max_step, params.max_step)
            new = wp.clamp(old + step, skel.dof_min[d], skel.dof_max[d])
            dofs[n, d] = new
            for g in range(G):
                if chain.affects[g, a] != 0:
                    s.eff_pos[n, g] = s.eff_pos[n, g] + axis * (new - old)


@wp.func
def ccd_sweep(
    skel: SkeletonModel,
    chain: IKChain,
    params: IKParams,
    dofs: wp.array2d(dtype=float),
    t_pos: wp.array2d(dtype=wp.vec3),
    t_rot: wp.array2d(dtype=wp.quat),
    s: IKScratch,
    n: int,
):
    """One CCD iteration over ``chain.order`` (effector end to root); effectors follow each turn."""
    for o in range(chain.order.shape[0]):
        a = chain.order[o]
        if chain.ccd_ball[o] != 0:
            ball_step(skel, chain, params, dofs, t_pos, t_rot, s, n, a)
        else:
            dof_step(skel, chain, params, dofs, t_pos, t_rot, s, n, a)
