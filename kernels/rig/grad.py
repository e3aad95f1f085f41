"""Differentiable rig kernels: FK and linear blend skinning that a ``wp.Tape`` runs backwards.

The path :meth:`warpanim.rig.rig.Rig.evaluate_device` takes when its inputs carry
gradients (``requires_grad``). Same equations as :mod:`warpanim.kernels.rig.skeleton`
and :mod:`warpanim.kernels.rig.skin` (CSE169 review, "Skeletons", "Skinning"), written
so Warp's automatic adjoint is exact: every loop that carries a value in registers is
unrolled (``wp.static`` bounds), the loop over joints carries nothing but array
entries written once (parents before children), and outputs are fresh arrays.
This module alone of the rig's is built with ``enable_backward``.
"""

import warp as wp

from .skeleton import DOF_ROTATE, SkeletonModel
from .skin import mat34

wp.set_module_options({"enable_backward": True})

_FK = {}


def fk_kernel(max_dofs: int):
    """FK ``kernel(dofs [N, D], skel, local [N, J], world [N, J])`` for joints of at most
    ``max_dofs`` DOFs each: ``L = T(offset + sum t_k a_k) R_m ... R_1``, ``W = W_parent L``,
    DOF values clamped to their limits (the gradient is zero past a limit)."""
    if max_dofs in _FK:
        return _FK[max_dofs]

    @wp.kernel(module="unique")
    def fk_grad(
        dofs: wp.array2d(dtype=float),
        skel: SkeletonModel,
        local: wp.array2d(dtype=wp.mat44),
        world: wp.array2d(dtype=wp.mat44),
    ):
        n = wp.tid()
        for j in range(skel.parent.shape[0]):
            q = wp.quat_identity(dtype=float)
            t = skel.offset[j]
            d0 = skel.dof_start[j]
            d_end = skel.dof_start[j + 1]
            for k in range(wp.static(max_dofs)):
                d = d0 + k
                if d < d_end:
                    v = wp.clamp(dofs[n, d], skel.dof_min[d], skel.dof_max[d])
                    a = skel.dof_axis[d]
                    if skel.dof_kind[d] == DOF_ROTATE:
                        q = wp.quat_from_axis_angle(a, v) * q
                    else:
                        t = t + v * a
            m = wp.transform_to_matrix(wp.transform(t, q))
            local[n, j] = m
            p = skel.parent[j]
            if p >= 0:
                world[n, j] = world[n, p] * m
            else:
                world[n, j] = m

    _FK[max_dofs] = fk_grad
    return fk_grad


@wp.kernel
def skinning_matrices(
    world: wp.array2d(dtype=wp.mat44), bind_inverse: wp.array(dtype=wp.mat44), out: wp.array2d(dtype=mat34)
):
    """``M[n, j] = W[n, j] B_j^-1`` (top 3 rows)."""
    n, j = wp.tid()
    m = world[n, j] * bind_inverse[j]
    out[n, j] = mat34(
        m[0, 0], m[0, 1], m[0, 2], m[0, 3], m[1, 0], m[1, 1], m[1, 2], m[1, 3], m[2, 0], m[2, 1], m[2, 2], m[2, 3]
    )


@wp.kernel
def morph_points(
    vertex: wp.array(dtype=wp.int32),
    target: wp.array(dtype=wp.int32),
    dpos: wp.array(dtype=wp.vec3),
    dnrm: wp.array(dtype=wp.vec3),
    weight: wp.array2d(dtype=float),
    column: int,
    points: wp.array2d(dtype=wp.vec3),
    normals: wp.array2d(dtype=wp.vec3),
):
    """Blend-shape delta ``e`` of instance n: ``v' += phi dv`` (the course's shape interpolation)
    with ``phi = weight[n, column + target[e]]``, added atomically into ``points``/``normals``,
    which start as the rest shape."""
    n, e = wp.tid()
    phi = weight[n, column + target[e]]
    wp.atomic_add(points, n, vertex[e], phi * dpos[e])
    wp.atomic_add(normals, n, vertex[e], phi * dnrm[e])


@wp.kernel
def rest_shape(
    rest: wp.array(dtype=wp.vec3),
    rest_normals: wp.array(dtype=wp.vec3),
    points: wp.array2d(dtype=wp.vec3),
    normals: wp.array2d(dtype=wp.vec3),
):
    """``points[n, v] = rest[v]`` (the base the blend shapes add to)."""
    n, v = wp.tid()
    points[n, v] = rest[v]
    normals[n, v] = rest_normals[v]


_SKIN = {}


def skin_kernel(width: int):
    """Linear blend skinning of ``width`` influences a vertex: ``A = sum_k w_k M_k``,
    ``p'' = A p'``, ``n'' = cof(A) n' / |cof(A) n'|`` (sign of ``det A``), as
    :func:`warpanim.kernels.rig.skin.store_skinned`; ``kernel(mats, base, base_normals,
    index, weight, points, normals)`` over ``(N, V)``."""
    if width in _SKIN:
        return _SKIN[width]
    vec_i = wp.types.vector(length=width, dtype=wp.int32)
    vec_w = wp.types.vector(length=width, dtype=float)

    @wp.kernel(module="unique")
    def skin_grad(
        mats: wp.array2d(dtype=mat34),
        base: wp.array2d(dtype=wp.vec3),
        base_normals: wp.array2d(dtype=wp.vec3),
        index: wp.array(dtype=vec_i),
        weight: wp.array(dtype=vec_w),
        points: wp.array2d(dtype=wp.vec3),
        normals: wp.array2d(dtype=wp.vec3),
    ):
        n, v = wp.tid()
        ji = index[v]
        jw = weight[v]
        a = mat34()
        for k in range(wp.static(width)):
            a = a + jw[k] * mats[n, ji[k]]
        p = base[n, v]
        q = base_normals[n, v]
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
        s = wp.sign(wp.dot(c0, x12)) / wp.sqrt(wp.dot(nn, nn) + 1.0e-30)
        normals[n, v] = nn * s

    _SKIN[width] = skin_grad
    return skin_grad
