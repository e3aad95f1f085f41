"""Forward kinematics for batched skeletons (CSE169 review, "Skeletons").

Each joint's local matrix is ``L = T(offset + sum t_k axis_k) * R_m ... R_1``
with its rotational DOFs applied in order (the course's ball joint: X, then
Y, then Z, so ``L = T(offset) Rz Ry Rx``) and ``W = W_parent * L``.
Column vectors: ``v_world = W v_local``.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

DOF_ROTATE = 0
DOF_TRANSLATE = 1


@wp.kernel
def forward_kinematics(
    dofs: wp.array2d(dtype=float),
    parent: wp.array(dtype=wp.int32),
    offset: wp.array(dtype=wp.vec3),
    dof_start: wp.array(dtype=wp.int32),
    dof_kind: wp.array(dtype=wp.int32),
    dof_axis: wp.array(dtype=wp.vec3),
    dof_min: wp.array(dtype=float),
    dof_max: wp.array(dtype=float),
    world: wp.array2d(dtype=wp.mat44),
):
    """World matrices ``world[n, j]`` for instance n; joints are parent-before-child.

    Rotations compose as quaternions (``q = q_axis(val) * q``, applied after
    the DOFs before it) and worlds as affine ``R_w = R_p R_l``,
    ``t_w = R_p t_l + t_p``, which is about half the work of 4x4 products.
    """
    n = wp.tid()
    j = int(0)
    j_end = parent.shape[0]
    while j < j_end:
        q = wp.quat_identity(dtype=float)
        t = offset[j]
        d = int(dof_start[j])
        d_end = dof_start[j + 1]
        while d < d_end:
            val = wp.clamp(dofs[n, d], dof_min[d], dof_max[d])
            if dof_kind[d] == DOF_ROTATE:
                q = wp.quat_from_axis_angle(dof_axis[d], val) * q
            else:
                t = t + val * dof_axis[d]
            d += 1
        r = wp.quat_to_matrix(q)
        p = parent[j]
        if p >= 0:
            w = world[n, p]
            rp = wp.mat33(w[0, 0], w[0, 1], w[0, 2], w[1, 0], w[1, 1], w[1, 2], w[2, 0], w[2, 1], w[2, 2])
            t = rp * t + wp.vec3(w[0, 3], w[1, 3], w[2, 3])
            r = rp * r
        world[n, j] = wp.mat44(
            r[0, 0], r[0, 1], r[0, 2], t[0],
            r[1, 0], r[1, 1], r[1, 2], t[1],
            r[2, 0], r[2, 1], r[2, 2], t[2],
            0.0, 0.0, 0.0, 1.0,
        )
        j += 1
