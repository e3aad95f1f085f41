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
whole-skeleton pass built on them; it writes local and world matrices.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

DOF_ROTATE = 0
DOF_TRANSLATE = 1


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
    r = wp.quat_to_matrix(wp.transform_get_rotation(x))
    t = wp.transform_get_translation(x)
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


@wp.kernel
def forward_kinematics(
    dofs: wp.array2d(dtype=float),
    skel: SkeletonModel,
    local: wp.array2d(dtype=wp.mat44),
    world: wp.array2d(dtype=wp.mat44),
):
    """Local and world matrices ``[n, j]`` for instance n in one pass; joints are parent-before-child."""
    n = wp.tid()
    j = int(0)
    j_end = skel.parent.shape[0]
    while j < j_end:
        m = rigid_matrix(joint_local(skel, dofs, n, j))
        local[n, j] = m
        p = skel.parent[j]
        if p >= 0:
            m = compose_affine(world[n, p], m)
        world[n, j] = m
        j += 1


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
