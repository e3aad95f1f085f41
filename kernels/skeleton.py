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


@wp.func
def axis_rotation(a: wp.vec3, angle: float):
    """Rodrigues: ``R = c I + s [a]x + (1 - c) a a^T`` for a unit axis ``a`` (radians)."""
    c = wp.cos(angle)
    s = wp.sin(angle)
    k = 1.0 - c
    return wp.mat33(
        c + k * a[0] * a[0], k * a[0] * a[1] - s * a[2], k * a[0] * a[2] + s * a[1],
        k * a[1] * a[0] + s * a[2], c + k * a[1] * a[1], k * a[1] * a[2] - s * a[0],
        k * a[2] * a[0] - s * a[1], k * a[2] * a[1] + s * a[0], c + k * a[2] * a[2],
    )


@wp.func
def local_matrix(
    n: int,
    j: int,
    dofs: wp.array2d(dtype=float),
    offset: wp.array(dtype=wp.vec3),
    dof_start: wp.array(dtype=wp.int32),
    dof_kind: wp.array(dtype=wp.int32),
    dof_axis: wp.array(dtype=wp.vec3),
    dof_min: wp.array(dtype=float),
    dof_max: wp.array(dtype=float),
):
    r = wp.identity(3, dtype=float)
    t = offset[j]
    for d in range(dof_start[j], dof_start[j + 1]):
        val = wp.clamp(dofs[n, d], dof_min[d], dof_max[d])
        if dof_kind[d] == DOF_ROTATE:
            r = axis_rotation(dof_axis[d], val) * r
        else:
            t = t + val * dof_axis[d]
    return wp.mat44(
        r[0, 0], r[0, 1], r[0, 2], t[0],
        r[1, 0], r[1, 1], r[1, 2], t[1],
        r[2, 0], r[2, 1], r[2, 2], t[2],
        0.0, 0.0, 0.0, 1.0,
    )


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
    """World matrices ``world[n, j]`` for instance n; joints are parent-before-child."""
    n = wp.tid()
    for j in range(parent.shape[0]):
        m = local_matrix(n, j, dofs, offset, dof_start, dof_kind, dof_axis, dof_min, dof_max)
        p = parent[j]
        if p >= 0:
            m = world[n, p] * m
        world[n, j] = m
