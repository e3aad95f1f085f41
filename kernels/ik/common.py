"""Building blocks of the IK solvers, evaluated inside one thread per chain.

A chain is the union of the goal joints' ancestor paths (:class:`IKChain`);
its *active* DOFs are the DOFs on those paths. World transforms come from the
skeleton's own :func:`~warpanim.kernels.rig.skeleton.joint_local`, so IK and FK
agree to the bit.

Jacobian columns (CSE169 review, "IK: Jacobians"; Buss 2004, sec. 2): for a
rotational DOF with world axis ``a`` through the joint's position ``p``,
``de/dphi = a x (e - p)`` and ``dtheta/dphi = a`` (orientation rows); for a
translational DOF, ``de/dphi = a`` and no orientation change. The world axis of
DOF k of a joint is ``R_parent R_m ... R_(k+1) a_k``: the joint's later
rotations are outside it (``L = T R_m ... R_1``).
"""

import warp as wp

from ..rig.skeleton import DOF_ROTATE, SkeletonModel, joint_local

wp.set_module_options({"enable_backward": False})


@wp.struct
class IKChain:
    """Static description of what one solve moves and what it aims for.

    ``dofs[a]`` is the skeleton DOF index of active DOF a (``dof_joint[a]`` its
    joint); ``joints`` the chain's joints parent-before-child; per goal g:
    ``goal_joint``, ``goal_offset`` (m, the effector point in the joint's frame),
    ``goal_aim`` (a local axis to point at the target, zero for none),
    ``goal_weight`` (position rows), ``goal_rot_weight`` (orientation or aim rows,
    0 for none), ``goal_rot_row`` (first orientation row or -1), and
    ``affects[g, a]`` (1 when active DOF a moves goal g). ``order`` is the CCD
    sweep: children before parents, a joint's innermost rotation first;
    ``ccd_ball[o]`` is 1 where step o turns a whole ball joint (three rotations about
    x, y, z, ``L = T Rz Ry Rx``; its rx's index in ``order``, ry and rz left out).
    """

    dofs: wp.array(dtype=wp.int32)
    dof_joint: wp.array(dtype=wp.int32)
    order: wp.array(dtype=wp.int32)
    joints: wp.array(dtype=wp.int32)
    goal_joint: wp.array(dtype=wp.int32)
    goal_offset: wp.array(dtype=wp.vec3)
    goal_aim: wp.array(dtype=wp.vec3)
    goal_weight: wp.array(dtype=float)
    goal_rot_weight: wp.array(dtype=float)
    goal_rot_row: wp.array(dtype=wp.int32)
    affects: wp.array2d(dtype=wp.int32)
    ccd_ball: wp.array(dtype=wp.int32)
    rows: int


@wp.struct
class IKParams:
    method: int
    max_iterations: int
    tolerance: float
    angle_tolerance: float
    beta: float
    max_step: float
    max_angle: float
    damping: float
    adaptive: int
    threshold: float
    stuck_tolerance: float
    patience: int


@wp.struct
class IKScratch:
    """Per-thread working memory (first index: the instance)."""

    world: wp.array2d(dtype=wp.transform)
    jac: wp.array3d(dtype=float)
    mat: wp.array3d(dtype=float)
    evec: wp.array3d(dtype=float)
    vec: wp.array3d(dtype=float)
    dphi: wp.array2d(dtype=float)
    prev: wp.array2d(dtype=float)
    eff_pos: wp.array2d(dtype=wp.vec3)
    eff_rot: wp.array2d(dtype=wp.quat)


@wp.func
def chain_fk(
    skel: SkeletonModel,
    chain: IKChain,
    dofs: wp.array2d(dtype=float),
    n: int,
    world: wp.array2d(dtype=wp.transform),
):
    """World transforms of the chain's joints for instance n (``W = W_parent L``)."""
    for c in range(chain.joints.shape[0]):
        j = chain.joints[c]
        w = joint_local(skel, dofs, n, j)
        p = skel.parent[j]
        if p >= 0:
            w = wp.transform_multiply(world[n, p], w)
        world[n, j] = w


@wp.func
def dof_frame(
    skel: SkeletonModel,
    dofs: wp.array2d(dtype=float),
    n: int,
    d: int,
    j: int,
    world: wp.array2d(dtype=wp.transform),
):
    """``(world axis, pivot)`` of DOF d of joint j: the axis in world space and the
    joint's world position (the rotation centre), from the parent's world transform."""
    p = skel.parent[j]
    wparent = wp.transform_identity(dtype=float)
    if p >= 0:
        wparent = world[n, p]
    t = skel.offset[j]
    q = wp.quat_identity(dtype=float)
    e = int(skel.dof_start[j])
    e_end = skel.dof_start[j + 1]
    while e < e_end:
        val = wp.clamp(dofs[n, e], skel.dof_min[e], skel.dof_max[e])
        if skel.dof_kind[e] == DOF_ROTATE:
            if e > d:
                q = wp.quat_from_axis_angle(skel.dof_axis[e], val) * q
        else:
            t = t + val * skel.dof_axis[e]
        e += 1
    axis = skel.dof_axis[d]
    if skel.dof_kind[d] == DOF_ROTATE:
        axis = wp.quat_rotate(q, axis)
    return wp.quat_rotate(wp.transform_get_rotation(wparent), axis), wp.transform_point(wparent, t)


@wp.func
def rotation_vector(q: wp.quat):
    """The rotation vector (axis times angle, rad) of a unit quaternion, shortest way round."""
    v = wp.vec3(q[0], q[1], q[2])
    w = q[3]
    if w < 0.0:
        v = -v
        w = -w
    s = wp.length(v)
    if s < 1.0e-12:
        return 2.0 * v
    return v * (2.0 * wp.atan2(s, w) / s)


@wp.func
def aim_vector(f: wp.vec3, d: wp.vec3):
    """The rotation vector turning unit direction f onto unit direction d (rad)."""
    c = wp.cross(f, d)
    s = wp.length(c)
    ang = wp.atan2(s, wp.dot(f, d))
    if s < 1.0e-9:
        if wp.dot(f, d) > 0.0:
            return wp.vec3(0.0)
        # opposite: any axis perpendicular to f
        c = wp.cross(f, wp.vec3(1.0, 0.0, 0.0))
        if wp.length(c) < 1.0e-3:
            c = wp.cross(f, wp.vec3(0.0, 1.0, 0.0))
        return wp.normalize(c) * ang
    return c * (ang / s)


@wp.func
def goal_rotation_error(
    chain: IKChain,
    g: int,
    q_eff: wp.quat,
    p_eff: wp.vec3,
    t_pos: wp.vec3,
    t_rot: wp.quat,
):
    """The orientation (or aim) error of goal g as a world rotation vector (rad)."""
    aim = chain.goal_aim[g]
    if wp.length(aim) > 0.0:
        to = t_pos - p_eff
        if wp.length(to) < 1.0e-9:
            return wp.vec3(0.0)
        return aim_vector(wp.quat_rotate(q_eff, aim), wp.normalize(to))
    return rotation_vector(t_rot * wp.quat_inverse(q_eff))


@wp.func
def cholesky_solve(a: wp.array3d(dtype=float), b: wp.array3d(dtype=float), n: int, m: int, rb: int, rz: int, ry: int):
    """Solve ``A y = b`` for symmetric positive definite ``A = a[n]`` (m x m, overwritten
    by its Cholesky factor), ``b = b[n, rb]``, result in ``b[n, ry]`` (``b[n, rz]`` scratch)."""
    for j in range(m):
        s = a[n, j, j]
        for k in range(j):
            s -= a[n, j, k] * a[n, j, k]
        ljj = wp.sqrt(wp.max(s, 1.0e-30))
        a[n, j, j] = ljj
        for i in range(j + 1, m):
            s2 = a[n, i, j]
            for k in range(j):
                s2 -= a[n, i, k] * a[n, j, k]
            a[n, i, j] = s2 / ljj
    for i in range(m):
        s = b[n, rb, i]
        for k in range(i):
            s -= a[n, i, k] * b[n, rz, k]
        b[n, rz, i] = s / a[n, i, i]
    for ii in range(m):
        i = m - 1 - ii
        s = b[n, rz, i]
        for k in range(i + 1, m):
            s -= a[n, k, i] * b[n, ry, k]
        b[n, ry, i] = s / a[n, i, i]


@wp.func
def jacobi_eigen(a: wp.array3d(dtype=float), v: wp.array3d(dtype=float), n: int, m: int):
    """Cyclic Jacobi eigen-decomposition of the symmetric ``a[n]`` (m x m): on return
    ``a[n]``'s diagonal holds the eigenvalues and ``v[n]``'s columns the eigenvectors
    (Golub & Van Loan, "Matrix Computations", sec. 8.5)."""
    for i in range(m):
        for j in range(m):
            v[n, i, j] = 0.0
        v[n, i, i] = 1.0
    for _sweep in range(32):
        off = float(0.0)
        diag = float(0.0)
        for p in range(m):
            diag += a[n, p, p] * a[n, p, p]
            for q in range(p + 1, m):
                off += a[n, p, q] * a[n, p, q]
        if off <= 1.0e-14 * diag + 1.0e-30:
            break
        for p in range(m):
            for q in range(p + 1, m):
                apq = a[n, p, q]
                if wp.abs(apq) > 1.0e-30:
                    theta = (a[n, q, q] - a[n, p, p]) / (2.0 * apq)
                    t = 1.0 / (wp.abs(theta) + wp.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                    c = 1.0 / wp.sqrt(t * t + 1.0)
                    s = t * c
                    for k in range(m):
                        akp = a[n, k, p]
                        akq = a[n, k, q]
                        a[n, k, p] = c * akp - s * akq
                        a[n, k, q] = s * akp + c * akq
                    for k in range(m):
                        apk = a[n, p, k]
                        aqk = a[n, q, k]
                        a[n, p, k] = c * apk - s * aqk
                        a[n, q, k] = s * apk + c * aqk
                    for k in range(m):
                        vkp = v[n, k, p]
                        vkq = v[n, k, q]
                        v[n, k, p] = c * vkp - s * vkq
                        v[n, k, q] = s * vkp + c * vkq
