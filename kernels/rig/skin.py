"""Smooth skinning with blend shapes (CSE169 review, "Skinning", "Shape interpolation").

``v' = v_base + sum_i phi_i (v_i - v_base)`` (sparse deltas, per-instance
weights), then ``v'' = sum_k w_k M_k v'`` with ``M = W B^-1`` per joint,
kept as 3x4 (the last row of an affine matrix is constant). The normal uses
the inverse transpose of the same blend ``A = sum_k w_k M_k``, computed as
its cofactor matrix (``A^-T = cof(A) / det A``; the scale goes away when
renormalising, the sign of det is kept).

Kernels are specialised per influence width K (the loop over influences is
unrolled; K may be below the stored width when the last columns hold only
zero weights) and per "with normals"; each thread skins ``block`` consecutive
vertices (32 on the CPU, where Warp's per-thread cost dominates, 1 on CUDA).

The skinning kernels take ``first`` (the first index of their chunk) and are launched
through ``warpanim.parallel.launch``, which splits CPU launches over threads
(:mod:`warpanim.parallel`); each thread writes only the rows of its own indices (no atomics).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

mat34 = wp.types.matrix(shape=(3, 4), dtype=float)


@wp.kernel
def skinning_matrices(
    first: int,
    world: wp.array2d(dtype=wp.mat44),
    bind_inverse: wp.array(dtype=wp.mat44),
    out: wp.array2d(dtype=mat34),
):
    """``M[n, j] = W[n, j] * B_j^-1`` (top 3 rows): once per joint per frame, never per vertex."""
    n, j = wp.tid()
    n += wp.max(first, 0)
    m = world[n, j] * bind_inverse[j]
    out[n, j] = mat34(
        m[0, 0],
        m[0, 1],
        m[0, 2],
        m[0, 3],
        m[1, 0],
        m[1, 1],
        m[1, 2],
        m[1, 3],
        m[2, 0],
        m[2, 1],
        m[2, 2],
        m[2, 3],
    )


_CACHE = {}


@wp.func
def blend_morphs(
    v: int,
    n: int,
    p: wp.vec3,
    q: wp.vec3,
    morph_start: wp.array(dtype=wp.int32),
    morph_target: wp.array(dtype=wp.int32),
    morph_dpos: wp.array(dtype=wp.vec3),
    morph_dnrm: wp.array(dtype=wp.vec3),
    morph_weight: wp.array2d(dtype=float),
    with_normals: bool,
):
    """Vertex ``v``'s point and normal with character ``n``'s blend shapes added (the course's
    shape interpolation, ``v' = v + sum_i phi_i dv_i``; CSR of the sparse deltas by vertex)."""
    e = int(morph_start[v])
    e_end = morph_start[v + 1]
    while e < e_end:
        phi = morph_weight[n, morph_target[e]]
        p = p + phi * morph_dpos[e]
        if with_normals:
            q = q + phi * morph_dnrm[e]
        e += 1
    return p, q


_INFLUENCE_TYPES = {}


def influence_types(width: int):
    """``(index vector, weight vector)`` types of ``width`` components: one vertex's influences,
    read in one load each (``int32`` joint indices, ``float32`` weights)."""
    if width not in _INFLUENCE_TYPES:
        _INFLUENCE_TYPES[width] = (
            wp.types.vector(length=width, dtype=wp.int32),
            wp.types.vector(length=width, dtype=float),
        )
    return _INFLUENCE_TYPES[width]


@wp.func
def store_skinned(
    i: int,
    a: mat34,
    p: wp.vec3,
    q: wp.vec3,
    with_normals: bool,
    points: wp.array(dtype=wp.vec3),
    normals: wp.array(dtype=wp.vec3),
):
    """``points[i] = A p`` and, ``with_normals``, ``normals[i] = cof(A) q / |cof(A) q|`` times the
    sign of ``det A`` (the inverse transpose without the division by the determinant)."""
    points[i] = wp.vec3(
        a[0, 0] * p[0] + a[0, 1] * p[1] + a[0, 2] * p[2] + a[0, 3],
        a[1, 0] * p[0] + a[1, 1] * p[1] + a[1, 2] * p[2] + a[1, 3],
        a[2, 0] * p[0] + a[2, 1] * p[1] + a[2, 2] * p[2] + a[2, 3],
    )
    if with_normals:
        c0 = wp.vec3(a[0, 0], a[1, 0], a[2, 0])
        c1 = wp.vec3(a[0, 1], a[1, 1], a[2, 1])
        c2 = wp.vec3(a[0, 2], a[1, 2], a[2, 2])
        x12 = wp.cross(c1, c2)
        nn = q[0] * x12 + q[1] * wp.cross(c2, c0) + q[2] * wp.cross(c0, c1)
        s = wp.sign(wp.dot(c0, x12)) / wp.sqrt(wp.dot(nn, nn) + 1.0e-30)
        normals[i] = nn * s


def skin_kernel(width: int, with_normals: bool, with_morphs: bool = True):
    """The skinning kernel for influence width ``width`` (compiled once per combination).

    Arrays are flat (``mats[n * J + j]``, ``points[n * V + v]``: one index per access) and a
    vertex's influences are one vector each (:func:`influence_types`). Without blend shapes
    the kernel takes no morph arrays (``first, mats, num_joints, base_points, base_normals,
    joint_index, joint_weight, block, blocks, points, normals``): fewer arguments let the
    compiler keep the arrays' addresses in registers (measured 20% faster on 100k vertices).
    """
    key = (width, with_normals, with_morphs)
    if key in _CACHE:
        return _CACHE[key]
    vec_i, vec_w = influence_types(width)

    if with_morphs:

        @wp.kernel(enable_backward=False, module="unique")
        def skin_vertices(
            first: int,
            mats: wp.array(dtype=mat34),
            num_joints: int,
            base_points: wp.array(dtype=wp.vec3),
            base_normals: wp.array(dtype=wp.vec3),
            joint_index: wp.array(dtype=vec_i),
            joint_weight: wp.array(dtype=vec_w),
            morph_start: wp.array(dtype=wp.int32),
            morph_target: wp.array(dtype=wp.int32),
            morph_dpos: wp.array(dtype=wp.vec3),
            morph_dnrm: wp.array(dtype=wp.vec3),
            morph_weight: wp.array2d(dtype=float),
            block: int,
            blocks: int,
            points: wp.array(dtype=wp.vec3),
            normals: wp.array(dtype=wp.vec3),
        ):
            tid = wp.tid() + wp.max(first, 0)
            n = tid / blocks
            V = base_points.shape[0]
            v = (tid - n * blocks) * block
            v_end = wp.min(v + block, V)
            while v < v_end:
                p, q = blend_morphs(
                    v,
                    n,
                    base_points[v],
                    base_normals[v],
                    morph_start,
                    morph_target,
                    morph_dpos,
                    morph_dnrm,
                    morph_weight,
                    with_normals,
                )
                ji = joint_index[v]
                jw = joint_weight[v]
                a = jw[0] * mats[n * num_joints + ji[0]]
                for k in range(1, wp.static(width)):
                    a = a + jw[k] * mats[n * num_joints + ji[k]]
                store_skinned(n * V + v, a, p, q, wp.static(with_normals), points, normals)
                v += 1

    else:

        @wp.kernel(enable_backward=False, module="unique")
        def skin_vertices(
            first: int,
            mats: wp.array(dtype=mat34),
            num_joints: int,
            base_points: wp.array(dtype=wp.vec3),
            base_normals: wp.array(dtype=wp.vec3),
            joint_index: wp.array(dtype=vec_i),
            joint_weight: wp.array(dtype=vec_w),
            block: int,
            blocks: int,
            points: wp.array(dtype=wp.vec3),
            normals: wp.array(dtype=wp.vec3),
        ):
            tid = wp.tid() + wp.max(first, 0)
            n = tid / blocks
            V = base_points.shape[0]
            v = (tid - n * blocks) * block
            v_end = wp.min(v + block, V)
            while v < v_end:
                q = wp.vec3()
                if wp.static(with_normals):
                    q = base_normals[v]
                ji = joint_index[v]
                jw = joint_weight[v]
                a = jw[0] * mats[n * num_joints + ji[0]]
                for k in range(1, wp.static(width)):
                    a = a + jw[k] * mats[n * num_joints + ji[k]]
                store_skinned(n * V + v, a, base_points[v], q, wp.static(with_normals), points, normals)
                v += 1

    _CACHE[key] = skin_vertices
    return skin_vertices


@wp.kernel
def pack_vec3(src: wp.array2d(dtype=wp.vec3), first: int, out: wp.array(dtype=float), offset: int):
    """``out[offset:]`` = rows ``first + n`` of ``src`` as flat floats ``[n, v, 3]`` (one block to copy out)."""
    n, v = wp.tid()
    p = src[first + n, v]
    k = offset + 3 * (n * src.shape[1] + v)
    out[k] = p[0]
    out[k + 1] = p[1]
    out[k + 2] = p[2]


@wp.kernel
def pack_floats(src: wp.array2d(dtype=float), first: int, cols: int, out: wp.array(dtype=float), offset: int):
    """``out[offset:]`` = the first ``cols`` columns of rows ``first + n`` of ``src``, ``[n, cols]``."""
    n, c = wp.tid()
    out[offset + n * cols + c] = src[first + n, c]
