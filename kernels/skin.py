"""Smooth skinning with blend shapes (CSE169 review, "Skinning", "Shape interpolation").

``v' = v_base + sum_i phi_i (v_i - v_base)`` (sparse deltas, per instance
weights), then ``v'' = sum_k w_k M_k v'`` with ``M = W B^-1`` per joint. The
normal uses the inverse transpose of the same blend ``A = sum_k w_k M_k``,
computed as its cofactor matrix (``A^-T = cof(A) / det A``; the scale goes
away when renormalising, the sign is kept).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def skinning_matrices(
    world: wp.array2d(dtype=wp.mat44),
    bind_inverse: wp.array(dtype=wp.mat44),
    out: wp.array2d(dtype=wp.mat44),
):
    """``M[n, j] = W[n, j] * B_j^-1``: once per joint per frame, never per vertex."""
    n, j = wp.tid()
    out[n, j] = world[n, j] * bind_inverse[j]


@wp.kernel
def skin_vertices(
    mats: wp.array2d(dtype=wp.mat44),
    base_points: wp.array(dtype=wp.vec3),
    base_normals: wp.array(dtype=wp.vec3),
    joint_index: wp.array2d(dtype=wp.int32),
    joint_weight: wp.array2d(dtype=float),
    morph_start: wp.array(dtype=wp.int32),
    morph_target: wp.array(dtype=wp.int32),
    morph_dpos: wp.array(dtype=wp.vec3),
    morph_dnrm: wp.array(dtype=wp.vec3),
    morph_weight: wp.array2d(dtype=float),
    points: wp.array2d(dtype=wp.vec3),
    normals: wp.array2d(dtype=wp.vec3),
):
    """Blend shapes then linear blend skinning for vertex v of instance n."""
    n, v = wp.tid()
    p = base_points[v]
    q = base_normals[v]
    for e in range(morph_start[v], morph_start[v + 1]):
        phi = morph_weight[n, morph_target[e]]
        p = p + phi * morph_dpos[e]
        q = q + phi * morph_dnrm[e]
    a = wp.mat44(0.0)
    for k in range(joint_index.shape[1]):
        w = joint_weight[v, k]
        if w != 0.0:
            a = a + w * mats[n, joint_index[v, k]]
    points[n, v] = wp.vec3(
        a[0, 0] * p[0] + a[0, 1] * p[1] + a[0, 2] * p[2] + a[0, 3],
        a[1, 0] * p[0] + a[1, 1] * p[1] + a[1, 2] * p[2] + a[1, 3],
        a[2, 0] * p[0] + a[2, 1] * p[1] + a[2, 2] * p[2] + a[2, 3],
    )
    c0 = wp.vec3(a[0, 0], a[1, 0], a[2, 0])
    c1 = wp.vec3(a[0, 1], a[1, 1], a[2, 1])
    c2 = wp.vec3(a[0, 2], a[1, 2], a[2, 2])
    x12 = wp.cross(c1, c2)
    nn = q[0] * x12 + q[1] * wp.cross(c2, c0) + q[2] * wp.cross(c0, c1)
    if wp.dot(c0, x12) < 0.0:
        nn = -nn
    length = wp.length(nn)
    if length > 0.0:
        nn = nn / length
    normals[n, v] = nn
