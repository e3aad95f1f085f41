"""Pose blending in rotation space: each joint's local rotation as a unit quaternion.

A joint's rotation DOFs compose as in FK (:mod:`warpanim.kernels.rig.skeleton`):
``q = q_m ... q_2 q_1`` with ``q_k`` the rotation of DOF k about its axis
(clamped to its limits), so a joint with DOFs ``rx ry rz`` has
``R = Rz Ry Rx``. The blends work on those quaternions and convert the result
back to the joint's own DOFs (:func:`dofs_from_quat`): exactly for one
rotation DOF (the twist about its axis) and for three about distinct
coordinate axes (Tait-Bryan angles of that order); a joint with two
rotation DOFs about coordinate axes gets the Tait-Bryan angles of the order
completed by the third axis, with the third dropped (exact when the blended
rotation is reachable); other layouts (general axes, repeated axes, more
than three) blend their DOFs as values along the shortest arc, as
:func:`warpanim.kernels.anim.blend.lerp_poses` does. Of the Euler solutions
(two branches, each angle modulo 2 pi) the one inside the limits and nearest
the DOF-space blend is written, so a blend stays continuous in time, and it
is clamped to the limits as FK would clamp it.

Layout per joint (:class:`RotationLayout`, built on the host):
``mode`` 0 no rotation DOFs, 1 one rotation DOF, 3 Euler (two or three
coordinate axes), 2 DOF-space fallback; ``rot_dof`` the DOF index of the
first, second and third rotation (-1: a phantom axis); ``rot_axis`` their
coordinate axes (0 x, 1 y, 2 z).

Translations (and the fallback DOFs) blend linearly. Every kernel takes
``first`` (``warpanim.parallel.launch``) and writes only its own rows.
"""

import warp as wp

from ..rig.skeleton import DOF_ROTATE, SkeletonModel

wp.set_module_options({"enable_backward": False})

MODE_NONE = 0
MODE_SINGLE = 1
MODE_FALLBACK = 2
MODE_EULER = 3

TWO_PI = 6.283185307179586
PI = 3.141592653589793


@wp.struct
class RotationLayout:
    """Per joint: ``mode``, ``rot_dof`` (DOF indices, -1 phantom), ``rot_axis`` (0, 1, 2)."""

    mode: wp.array(dtype=wp.int32)
    rot_dof: wp.array(dtype=wp.vec3i)
    rot_axis: wp.array(dtype=wp.vec3i)


@wp.func
def shortest(d: float):
    return d - TWO_PI * wp.round(d / TWO_PI)


@wp.func
def clamp_dof(skel: SkeletonModel, d: int, v: float):
    return wp.clamp(v, skel.dof_min[d], skel.dof_max[d])


@wp.func
def joint_quat(skel: SkeletonModel, pose: wp.array2d(dtype=float), n: int, j: int):
    """Joint j's local rotation in pose row n: ``q_m ... q_1`` of its (clamped) rotation DOFs."""
    q = wp.quat_identity(dtype=float)
    for d in range(skel.dof_start[j], skel.dof_start[j + 1]):
        if skel.dof_kind[d] == DOF_ROTATE:
            q = wp.quat_from_axis_angle(skel.dof_axis[d], clamp_dof(skel, d, pose[n, d])) * q
    return q


@wp.func
def joint_quat3(skel: SkeletonModel, pose: wp.array3d(dtype=float), layer: int, n: int, j: int):
    """:func:`joint_quat` of row ``pose[layer, n]``."""
    q = wp.quat_identity(dtype=float)
    for d in range(skel.dof_start[j], skel.dof_start[j + 1]):
        if skel.dof_kind[d] == DOF_ROTATE:
            q = wp.quat_from_axis_angle(skel.dof_axis[d], clamp_dof(skel, d, pose[layer, n, d])) * q
    return q


@wp.func
def slerp_short(a: wp.quat, b: wp.quat, t: float):
    """Spherical interpolation from ``a`` to ``b`` along the shortest arc (``b`` or ``-b``)."""
    c = wp.dot(a, b)
    bb = b
    if c < 0.0:
        c = -c
        bb = -b
    if c > 0.9995:
        return wp.normalize(a + t * (bb - a))
    th = wp.acos(wp.min(c, 1.0))
    s = wp.sin(th)
    return wp.normalize((wp.sin((1.0 - t) * th) / s) * a + (wp.sin(t * th) / s) * bb)


@wp.func
def violation(v: float, lo: float, hi: float):
    return wp.max(lo - v, 0.0) + wp.max(v - hi, 0.0)


@wp.func
def fit_angle(v: float, ref: float, lo: float, hi: float):
    """``v + 2 pi k``: nearest ``ref``, or, if that leaves ``[lo, hi]``, the neighbour that violates less."""
    w = v + TWO_PI * wp.round((ref - v) / TWO_PI)
    best = w
    bv = violation(w, lo, hi)
    if bv > 0.0:
        for s in range(2):
            c = w + TWO_PI * (2.0 * float(s) - 1.0)
            cv = violation(c, lo, hi)
            if cv < bv:
                best = c
                bv = cv
    return best


@wp.func
def parity(i: int, j: int):
    """+1 for a cyclic axis order (x y z, y z x, z x y), -1 otherwise."""
    if j == (i + 1) % 3:
        return 1.0
    return -1.0


@wp.func
def dofs_from_quat(
    skel: SkeletonModel,
    lay: RotationLayout,
    j: int,
    q: wp.quat,
    out: wp.array2d(dtype=float),
    n: int,
):
    """Write joint j's rotation DOFs in ``out[n]`` for rotation ``q``.

    ``out[n]`` holds on entry the DOF-space blend of those DOFs (the reference
    that picks the Euler solution); the chosen values are clamped to the limits.
    """
    mode = lay.mode[j]
    dv = lay.rot_dof[j]
    if mode == MODE_SINGLE:
        d = dv[0]
        axis = skel.dof_axis[d]
        v = 2.0 * wp.atan2(wp.dot(wp.vec3(q[0], q[1], q[2]), axis), q[3])
        lo1 = skel.dof_min[d]
        hi1 = skel.dof_max[d]
        out[n, d] = wp.clamp(fit_angle(v, out[n, d], lo1, hi1), lo1, hi1)
        return
    if mode != MODE_EULER:
        return
    ax = lay.rot_axis[j]
    i0 = ax[0]
    i1 = ax[1]
    i2 = ax[2]
    e = parity(i0, i1)
    r = wp.quat_to_matrix(q)
    # R = R_k(g) R_j(b) R_i(a) for axes i, j, k (i applied first): Tait-Bryan angles of that order
    cb = wp.sqrt(r[i0, i0] * r[i0, i0] + r[i1, i0] * r[i1, i0])
    b = wp.atan2(-e * r[i2, i0], cb)
    a = float(0.0)
    g = float(0.0)
    if cb > 1.0e-6:
        a = wp.atan2(e * r[i2, i1], r[i2, i2])
        g = wp.atan2(e * r[i1, i0], r[i0, i0])
    else:
        # gimbal lock: only a combination of a and g is defined; keep a at its reference and
        # take g from R R_i(-a) = R_k(g) R_j(b), whose column j is R_k(g) e_j
        if dv[0] >= 0:
            a = out[n, dv[0]]
        ei = wp.vec3(0.0)
        ei[i0] = 1.0
        m = wp.quat_to_matrix(q * wp.quat_from_axis_angle(ei, -a))
        g = wp.atan2(-e * m[i0, i1], m[i1, i1])
    ref = wp.vec3(0.0)
    lo = wp.vec3(-1.0e30)
    hi = wp.vec3(1.0e30)
    for k in range(3):
        d = dv[k]
        if d >= 0:
            ref[k] = out[n, d]
            lo[k] = skel.dof_min[d]
            hi[k] = skel.dof_max[d]
    best = wp.vec3(0.0)
    best_cost = float(1.0e38)
    for br in range(2):
        c = wp.vec3(a, b, g)
        if br == 1:
            c = wp.vec3(a + PI, PI - b, g + PI)
        viol = float(0.0)
        dist = float(0.0)
        for k in range(3):
            if dv[k] >= 0:
                c[k] = fit_angle(c[k], ref[k], lo[k], hi[k])
                viol += violation(c[k], lo[k], hi[k])
                dist += (c[k] - ref[k]) * (c[k] - ref[k])
            else:
                # a phantom axis (two-DOF joint): its angle should be 0 modulo 2 pi
                dist += 4.0 * shortest(c[k]) * shortest(c[k])
        cost = 1.0e4 * viol + dist
        if cost < best_cost:
            best_cost = cost
            best = c
    for k in range(3):
        d = dv[k]
        if d >= 0:
            out[n, d] = wp.clamp(best[k], lo[k], hi[k])


@wp.func
def blend_joint(
    skel: SkeletonModel,
    lay: RotationLayout,
    a: wp.array2d(dtype=float),
    ra: int,
    b: wp.array2d(dtype=float),
    rb: int,
    u: float,
    quat: int,
    out: wp.array2d(dtype=float),
    ro: int,
    j: int,
):
    """Joint j of ``out[ro]``: from row ``a[ra]`` to row ``b[rb]`` by ``u``; with ``quat`` the
    rotation slerps (shortest arc) and is written back as DOFs, else the rotation DOFs lerp
    along the shortest arc as values; translations lerp."""
    for d in range(skel.dof_start[j], skel.dof_start[j + 1]):
        diff = b[rb, d] - a[ra, d]
        if skel.dof_kind[d] == DOF_ROTATE:
            diff = shortest(diff)
        out[ro, d] = a[ra, d] + u * diff
    mode = lay.mode[j]
    if quat != 0 and (mode == MODE_SINGLE or mode == MODE_EULER):
        q = slerp_short(joint_quat(skel, a, ra, j), joint_quat(skel, b, rb, j), u)
        dofs_from_quat(skel, lay, j, q, out, ro)


@wp.kernel
def slerp_poses(
    first: int,
    skel: SkeletonModel,
    lay: RotationLayout,
    a: wp.array2d(dtype=float),
    b: wp.array2d(dtype=float),
    t: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    """Joint j of pose n: rotation slerped from ``a`` to ``b`` by ``t[n]`` (shortest arc),
    translations lerped, written back as the joint's DOFs."""
    n, j = wp.tid()
    n += wp.max(first, 0)
    blend_joint(skel, lay, a, n, b, n, t[n], 1, out, n, j)


@wp.kernel
def mix_slots_quat(
    first: int,
    skel: SkeletonModel,
    lay: RotationLayout,
    sampled: wp.array2d(dtype=float),
    weights: wp.array2d(dtype=float),
    count: int,
    state: wp.array(dtype=wp.int32),
    prev: wp.array(dtype=wp.int32),
    state_quat: wp.array(dtype=wp.int32),
    dissolve_quat: int,
    scratch: wp.array2d(dtype=float),
    out: wp.array2d(dtype=float),
):
    """The state machine's mix (:func:`warpanim.kernels.anim.statemachine.mix_slots`) joint by joint:
    each state's two clips blend as quaternions where ``state_quat[state]``, the previous and
    current states as quaternions where ``dissolve_quat``; rows ``n`` and ``count + n`` of
    ``scratch`` hold the current and previous states' poses."""
    n, j = wp.tid()
    n += wp.max(first, 0)
    s = state[n]
    blend_joint(skel, lay, sampled, n, sampled, count + n, weights[n, 0], state_quat[s], scratch, n, j)
    p = prev[n]
    pq = int(0)
    if p >= 0:
        pq = state_quat[p]
    blend_joint(skel, lay, sampled, 2 * count + n, sampled, 3 * count + n, weights[n, 1], pq, scratch, count + n, j)
    blend_joint(skel, lay, scratch, count + n, scratch, n, weights[n, 2], dissolve_quat, out, n, j)


@wp.kernel
def blend_layers(
    first: int,
    skel: SkeletonModel,
    lay: RotationLayout,
    poses: wp.array3d(dtype=float),
    weights: wp.array2d(dtype=float),
    joint_weights: wp.array2d(dtype=float),
    rest: wp.array(dtype=float),
    threshold: float,
    add_poses: wp.array3d(dtype=float),
    add_refs: wp.array3d(dtype=float),
    add_weights: wp.array2d(dtype=float),
    add_joint_weights: wp.array2d(dtype=float),
    num_add: int,
    out: wp.array2d(dtype=float),
):
    """ozz-animation's ``BlendingJob`` for joint j of character n.

    Normal layers ``l``: weight ``w = max(weights[l, n], 0) max(joint_weights[l, j], 0)``;
    quaternions summed in one hemisphere (each flipped to agree with the sum so far),
    translations summed; the rest pose adds ``max(threshold - sum w, 0)``; the sums
    are normalised (rotation to unit length, values divided by the total weight).
    Additive layers then apply ``q = q nlerp(1, q_ref^-1 q_layer, w)`` (a negative
    ``w`` applies the inverse delta) and ``t += w (t_layer - t_ref)``.
    """
    n, j = wp.tid()
    n += wp.max(first, 0)
    d0 = skel.dof_start[j]
    d1 = skel.dof_start[j + 1]
    mode = lay.mode[j]
    quat_mode = mode == MODE_SINGLE or mode == MODE_EULER
    for d in range(d0, d1):
        out[n, d] = 0.0
    acc = wp.quat(0.0, 0.0, 0.0, 0.0)
    total = float(0.0)
    for l in range(poses.shape[0]):
        w = wp.max(weights[l, n], 0.0) * wp.max(joint_weights[l, j], 0.0)
        if w > 0.0:
            for d in range(d0, d1):
                out[n, d] = out[n, d] + w * poses[l, n, d]
            if quat_mode:
                q = joint_quat3(skel, poses, l, n, j)
                if total > 0.0 and wp.dot(acc, q) < 0.0:
                    q = -q
                acc = acc + w * q
            total += w
    rw = wp.max(threshold - total, 0.0)
    if rw > 0.0:
        qr = wp.quat_identity(dtype=float)
        for d in range(d0, d1):
            out[n, d] = out[n, d] + rw * rest[d]
            if skel.dof_kind[d] == DOF_ROTATE:
                qr = wp.quat_from_axis_angle(skel.dof_axis[d], clamp_dof(skel, d, rest[d])) * qr
        if total > 0.0 and wp.dot(acc, qr) < 0.0:
            qr = -qr
        acc = acc + rw * qr
        total += rw
    inv = 1.0 / total
    for d in range(d0, d1):
        out[n, d] = out[n, d] * inv
    q = wp.quat_identity(dtype=float)
    if quat_mode:
        q = wp.normalize(acc)
    for l in range(num_add):
        w = add_weights[l, n] * wp.max(add_joint_weights[l, j], 0.0)
        if w != 0.0:
            for d in range(d0, d1):
                out[n, d] = out[n, d] + w * (add_poses[l, n, d] - add_refs[l, n, d])
            if quat_mode:
                delta = wp.quat_inverse(joint_quat3(skel, add_refs, l, n, j)) * joint_quat3(skel, add_poses, l, n, j)
                if w < 0.0:
                    delta = wp.quat_inverse(delta)
                    w = -w
                if delta[3] < 0.0:
                    delta = -delta
                part = wp.normalize(wp.quat(delta[0] * w, delta[1] * w, delta[2] * w, (delta[3] - 1.0) * w + 1.0))
                q = q * part
    if quat_mode:
        dofs_from_quat(skel, lay, j, q, out, n)
