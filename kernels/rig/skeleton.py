"""Forward kinematics for batched skeletons (CSE169 review, "Skeletons").

Each joint's local matrix is ``L = T(offset + sum t_k axis_k) * R_m ... R_1``
with its rotational DOFs applied in order (the course's ball joint: X, then
Y, then Z, so ``L = T(offset) Rz Ry Rx``) and ``W = W_parent * L``.
Column vectors: ``v_world = W v_local``.

The pieces are ``@wp.func`` so that other kernels (IK, constraints, the USD
export) evaluate joints inside their own threads: :func:`joint_local` (one
joint from its DOF values), :func:`compose_affine` (``W_parent L``) and
:func:`joint_world` (a joint's world transform by walking its chain to the
root, without the other joints' results). :func:`forward_kinematics` is the
whole-skeleton pass; it writes world (and, when asked, local) matrices.

The FK pass runs one thread per character, split over CPU threads
by ``warpanim.parallel.launch`` (``first`` is the chunk's first character;
each thread writes only its own characters' rows). It composes each joint's
rotation as a quaternion with the axis-angle product written out
(:func:`turn`: no axis normalisation, the host stores unit axes; a rotation
about a coordinate axis drops the product's zero terms, a joint's first
rotation skips the product with the identity; ``dof_code``), builds the
local rotation once (:func:`quat_rotation`), and multiplies only the 3x4
parts with the parent (:func:`compose_rt`). :func:`fk_kernel_for` builds the
same pass with one skeleton's topology, DOF kinds, axes, limits and offsets
compiled in as constants (loops unrolled: no per-DOF loads or branches);
both kernels perform the same IEEE operations in the same order with
floating-point contraction off (``fuse_fp``), so they agree bit for bit.
"""

import warp as wp

wp.set_module_options({"enable_backward": False, "fuse_fp": False})

DOF_ROTATE = 0
DOF_TRANSLATE = 1

# FK's DOF codes (SkeletonModel.dof_code): the axis of a rotation or translation, when it is a
# coordinate axis (fewer operations), else the general formula with the stored unit axis.
ROT_X = 0
ROT_Y = 1
ROT_Z = 2
ROT_AXIS = 3
SLIDE_X = 4
SLIDE_Y = 5
SLIDE_Z = 6
SLIDE_AXIS = 7


@wp.struct
class SkeletonModel:
    """A skeleton's static arrays on the device (see :class:`warpanim.rig.skeleton.Skeleton`).

    ``dof_start[j] .. dof_start[j + 1]`` are joint j's DOFs; limits clamp them.
    """

    parent: wp.array(dtype=wp.int32)
    offset: wp.array(dtype=wp.vec3)
    dof_start: wp.array(dtype=wp.int32)
    dof_kind: wp.array(dtype=wp.int32)
    dof_axis: wp.array(dtype=wp.vec3)
    dof_min: wp.array(dtype=float)
    dof_max: wp.array(dtype=float)
    dof_code: wp.array(dtype=wp.int32)


@wp.func
def joint_local(skel: SkeletonModel, dofs: wp.array2d(dtype=float), n: int, j: int):
    """Joint j's local transform for instance n: ``(translation, rotation)`` as a ``wp.transform``.

    Rotations compose as quaternions, each DOF after the ones before it
    (``q = q_axis(value) * q``); translations add along their axes to the offset.
    Values are clamped to the DOF's limits; a NaN stays NaN (for the writers' checks).
    """
    q = wp.quat_identity(dtype=float)
    t = skel.offset[j]
    d = int(skel.dof_start[j])
    d_end = skel.dof_start[j + 1]
    while d < d_end:
        val = dofs[n, d]
        # clamp with comparisons, which keep a NaN a NaN (wp.clamp would make it a limit)
        if val < skel.dof_min[d]:
            val = skel.dof_min[d]
        if val > skel.dof_max[d]:
            val = skel.dof_max[d]
        if skel.dof_kind[d] == DOF_ROTATE:
            q = wp.quat_from_axis_angle(skel.dof_axis[d], val) * q
        else:
            t = t + val * skel.dof_axis[d]
        d += 1
    return wp.transform(t, q)


@wp.func
def rigid_matrix(x: wp.transform):
    """The 4x4 matrix (column vectors) of a rigid transform."""
    return affine(wp.quat_to_matrix(wp.transform_get_rotation(x)), wp.transform_get_translation(x))


@wp.func
def compose_affine(parent: wp.mat44, local: wp.mat44):
    """``W = W_parent L`` for affine matrices (last rows ``0 0 0 1``):
    ``R_w = R_p R_l``, ``t_w = R_p t_l + t_p``, about half the work of a 4x4 product."""
    rp = wp.mat33(
        parent[0, 0],
        parent[0, 1],
        parent[0, 2],
        parent[1, 0],
        parent[1, 1],
        parent[1, 2],
        parent[2, 0],
        parent[2, 1],
        parent[2, 2],
    )
    rl = wp.mat33(
        local[0, 0],
        local[0, 1],
        local[0, 2],
        local[1, 0],
        local[1, 1],
        local[1, 2],
        local[2, 0],
        local[2, 1],
        local[2, 2],
    )
    r = rp * rl
    t = rp * wp.vec3(local[0, 3], local[1, 3], local[2, 3]) + wp.vec3(parent[0, 3], parent[1, 3], parent[2, 3])
    return wp.mat44(
        r[0, 0],
        r[0, 1],
        r[0, 2],
        t[0],
        r[1, 0],
        r[1, 1],
        r[1, 2],
        t[1],
        r[2, 0],
        r[2, 1],
        r[2, 2],
        t[2],
        0.0,
        0.0,
        0.0,
        1.0,
    )


@wp.func
def joint_world(skel: SkeletonModel, dofs: wp.array2d(dtype=float), n: int, j: int):
    """Joint j's world transform for instance n, ``L_root ... L_parent L_j``, by walking
    its chain up to the root (one :func:`joint_local` per ancestor; nothing stored)."""
    w = joint_local(skel, dofs, n, j)
    p = skel.parent[j]
    while p >= 0:
        w = wp.transform_multiply(joint_local(skel, dofs, n, p), w)
        p = skel.parent[p]
    return w


@wp.func
def turn(q: wp.quat, code: int, a: wp.vec3, h: float, fresh: int):
    """``(a sin h, cos h) * q``: ``q`` followed by a rotation of ``2 h`` rad about the unit axis ``a``
    (the Hamilton product ``w = c q_w - s a.q_v``, ``v = c q_v + s q_w a + s a x q_v`` written out).

    ``code`` (:data:`ROT_X`, :data:`ROT_Y`, :data:`ROT_Z`, :data:`ROT_AXIS`) drops the zero
    terms of a coordinate axis; ``fresh`` (``q`` is the identity) skips the product.
    """
    s = wp.sin(h)
    c = wp.cos(h)
    if fresh != 0:
        if code == ROT_X:
            return wp.quat(s, 0.0, 0.0, c)
        if code == ROT_Y:
            return wp.quat(0.0, s, 0.0, c)
        if code == ROT_Z:
            return wp.quat(0.0, 0.0, s, c)
        return wp.quat(a[0] * s, a[1] * s, a[2] * s, c)
    if code == ROT_X:
        return wp.quat(c * q[0] + s * q[3], c * q[1] - s * q[2], c * q[2] + s * q[1], c * q[3] - s * q[0])
    if code == ROT_Y:
        return wp.quat(c * q[0] + s * q[2], c * q[1] + s * q[3], c * q[2] - s * q[0], c * q[3] - s * q[1])
    if code == ROT_Z:
        return wp.quat(c * q[0] - s * q[1], c * q[1] + s * q[0], c * q[2] + s * q[3], c * q[3] - s * q[2])
    ax = a[0] * s
    ay = a[1] * s
    az = a[2] * s
    return wp.quat(
        c * q[0] + ax * q[3] + ay * q[2] - az * q[1],
        c * q[1] - ax * q[2] + ay * q[3] + az * q[0],
        c * q[2] + ax * q[1] - ay * q[0] + az * q[3],
        c * q[3] - ax * q[0] - ay * q[1] - az * q[2],
    )


@wp.func
def slide(t: wp.vec3, code: int, a: wp.vec3, v: float):
    """``t + v a``: a translation DOF of value ``v`` (m) along the unit axis ``a`` (``code``:
    :data:`SLIDE_X`, :data:`SLIDE_Y`, :data:`SLIDE_Z` or :data:`SLIDE_AXIS`)."""
    if code == SLIDE_X:
        return wp.vec3(t[0] + v, t[1], t[2])
    if code == SLIDE_Y:
        return wp.vec3(t[0], t[1] + v, t[2])
    if code == SLIDE_Z:
        return wp.vec3(t[0], t[1], t[2] + v)
    return wp.vec3(t[0] + v * a[0], t[1] + v * a[1], t[2] + v * a[2])


@wp.func
def clamp_keep_nan(v: float, lo: float, hi: float):
    """``v`` clamped to ``[lo, hi]`` by comparisons, so a NaN stays a NaN (for the writers' checks)."""
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@wp.func
def quat_rotation(q: wp.quat):
    """The rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    x2 = q[0] + q[0]
    y2 = q[1] + q[1]
    z2 = q[2] + q[2]
    xx = q[0] * x2
    yy = q[1] * y2
    zz = q[2] * z2
    xy = q[0] * y2
    xz = q[0] * z2
    yz = q[1] * z2
    wx = q[3] * x2
    wy = q[3] * y2
    wz = q[3] * z2
    return wp.mat33(
        1.0 - (yy + zz), xy - wz, xz + wy, xy + wz, 1.0 - (xx + zz), yz - wx, xz - wy, yz + wx, 1.0 - (xx + yy)
    )


@wp.func
def affine(r: wp.mat33, t: wp.vec3):
    """``[[r, t], [0, 1]]``."""
    return wp.mat44(
        r[0, 0],
        r[0, 1],
        r[0, 2],
        t[0],
        r[1, 0],
        r[1, 1],
        r[1, 2],
        t[1],
        r[2, 0],
        r[2, 1],
        r[2, 2],
        t[2],
        0.0,
        0.0,
        0.0,
        1.0,
    )


@wp.func
def compose_rt(parent: wp.mat44, r: wp.mat33, t: wp.vec3):
    """``W_parent [[r, t], [0, 1]]`` for an affine ``W_parent``: ``(R_p r, R_p t + t_p)`` as a mat44."""
    rp = wp.mat33(
        parent[0, 0],
        parent[0, 1],
        parent[0, 2],
        parent[1, 0],
        parent[1, 1],
        parent[1, 2],
        parent[2, 0],
        parent[2, 1],
        parent[2, 2],
    )
    return affine(rp * r, rp * t + wp.vec3(parent[0, 3], parent[1, 3], parent[2, 3]))


@wp.kernel
def forward_kinematics(
    first: int,
    dofs: wp.array2d(dtype=float),
    skel: SkeletonModel,
    with_local: int,
    local: wp.array2d(dtype=wp.mat44),
    world: wp.array2d(dtype=wp.mat44),
):
    """World matrices ``[n, j]`` (and local ones when ``with_local``) of character ``first + tid``;
    joints are parent-before-child, so a parent's world matrix is ready when its child needs it."""
    n = wp.tid() + wp.max(first, 0)
    j = int(0)
    j_end = skel.parent.shape[0]
    while j < j_end:
        q = wp.quat(0.0, 0.0, 0.0, 1.0)
        fresh = int(1)
        t = skel.offset[j]
        d = int(skel.dof_start[j])
        d_end = skel.dof_start[j + 1]
        while d < d_end:
            v = clamp_keep_nan(dofs[n, d], skel.dof_min[d], skel.dof_max[d])
            code = skel.dof_code[d]
            if code <= ROT_AXIS:
                q = turn(q, code, skel.dof_axis[d], 0.5 * v, fresh)
                fresh = 0
            else:
                t = slide(t, code, skel.dof_axis[d], v)
            d += 1
        r = quat_rotation(q)
        if with_local != 0:
            local[n, j] = affine(r, t)
        p = skel.parent[j]
        if p >= 0:
            world[n, j] = compose_rt(world[n, p], r, t)
        else:
            world[n, j] = affine(r, t)
        j += 1


_FK_CACHE = {}


def fk_kernel_for(parents, dof_start, dof_code, dof_axis, dof_min, dof_max, offsets):
    """:func:`forward_kinematics` specialised to one skeleton (a CPU kernel; compiled once per
    skeleton layout, then cached by Warp on disk): ``kernel(first, dofs, with_local, local, world)``.

    Arguments are host sequences as :class:`warpanim.rig.skeleton.Skeleton` stores them
    (limits already finite, every value exactly a float32). The loops over joints
    and DOFs unroll with the layout as constants, which removes the per-DOF loads,
    the kind branch and the loop control; the arithmetic is the generic kernel's.
    """
    key = (
        tuple(int(p) for p in parents),
        tuple(int(x) for x in dof_start),
        tuple(int(x) for x in dof_code),
        tuple(tuple(float(c) for c in a) for a in dof_axis),
        tuple(float(x) for x in dof_min),
        tuple(float(x) for x in dof_max),
        tuple(tuple(float(c) for c in o) for o in offsets),
    )
    if key in _FK_CACHE:
        return _FK_CACHE[key]
    par, ds, code, ax, lo, hi, off = key
    J = len(par)
    # per DOF: is it the joint's first rotation (the product with the identity is skipped)
    fresh = [0] * len(code)
    for j in range(J):
        rots = [d for d in range(ds[j], ds[j + 1]) if code[d] <= ROT_AXIS]
        if rots:
            fresh[rots[0]] = 1

    @wp.kernel(enable_backward=False, module="unique", module_options={"max_unroll": 1 << 20, "fuse_fp": False})
    def forward_kinematics_fixed(
        first: int,
        dofs: wp.array2d(dtype=float),
        with_local: int,
        local: wp.array2d(dtype=wp.mat44),
        world: wp.array2d(dtype=wp.mat44),
    ):
        n = wp.tid() + wp.max(first, 0)
        for j in range(wp.static(J)):
            q = wp.quat(0.0, 0.0, 0.0, 1.0)
            t = wp.vec3(wp.static(off[j][0]), wp.static(off[j][1]), wp.static(off[j][2]))
            for d in range(wp.static(ds[j]), wp.static(ds[j + 1])):
                v = clamp_keep_nan(dofs[n, d], wp.static(lo[d]), wp.static(hi[d]))
                a = wp.vec3(wp.static(ax[d][0]), wp.static(ax[d][1]), wp.static(ax[d][2]))
                if wp.static(code[d] <= ROT_AXIS):
                    q = turn(q, wp.static(code[d]), a, 0.5 * v, wp.static(fresh[d]))
                else:
                    t = slide(t, wp.static(code[d]), a, v)
            r = quat_rotation(q)
            if with_local != 0:
                local[n, j] = affine(r, t)
            if wp.static(par[j] >= 0):
                world[n, j] = compose_rt(world[n, wp.static(par[j])], r, t)
            else:
                world[n, j] = affine(r, t)

    _FK_CACHE[key] = forward_kinematics_fixed
    return forward_kinematics_fixed


@wp.kernel
def joint_samples(
    local: wp.array2d(dtype=wp.mat44),
    first: int,
    out: wp.array(dtype=float),
    t_offset: int,
    q_offset: int,
):
    """UsdSkel's joint samples of instances ``first + n``: translations ``[n, j, 3]`` at
    ``out[t_offset:]`` and unit quaternions ``[n, j, 4]`` ``(i, j, k, real)`` at ``out[q_offset:]``.

    The local matrices are rigid (warpanim's DOFs rotate and translate), so scales are 1.
    """
    n, j = wp.tid()
    m = local[first + n, j]
    k = n * local.shape[1] + j
    q = wp.quat_from_matrix(wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2]))
    out[t_offset + 3 * k] = m[0, 3]
    out[t_offset + 3 * k + 1] = m[1, 3]
    out[t_offset + 3 * k + 2] = m[2, 3]
    out[q_offset + 4 * k] = q[0]
    out[q_offset + 4 * k + 1] = q[1]
    out[q_offset + 4 * k + 2] = q[2]
    out[q_offset + 4 * k + 3] = q[3]
