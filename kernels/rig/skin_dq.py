"""Dual-quaternion skinning (Kavan et al. 2008, "Geometric skinning with approximate dual
quaternion blending"), as UsdSkel's ``skinningMethod = "dualQuaternion"`` does it.

Each joint's skinning matrix ``M = W B^-1`` (rigid: rotation ``r``, translation
``t``) becomes a unit dual quaternion ``(r, d)`` with ``d = 1/2 (t, 0) r``, once
per joint per frame. Per vertex: the pivot is the influence of largest weight
(the first of equal ones); every influence whose real part lies in the other
hemisphere from the pivot's has its weight negated; ``b = sum w_k (r_k, d_k)``
is divided by ``|b_real|`` and the point moves to
``p' = b_r p b_r^* + 2 vec(b_d b_r^*)``. Normals turn by ``b_r`` alone.
(OpenUSD ``pxr/usd/usdSkel/utils.cpp``, ``_SkinPointsDQS``; joint scales are
not handled here.) Quaternions are Warp's ``(x, y, z, w)``.

Both kernels take ``first`` and go through ``warpanim.parallel.launch`` (split
over CPU threads; each thread writes only its own rows).
"""

import warp as wp

from .skin import blend_morphs, influence_types, mat34

wp.set_module_options({"enable_backward": False})


@wp.kernel
def dual_quaternions(
    first: int,
    mats: wp.array2d(dtype=mat34),
    real: wp.array2d(dtype=wp.quat),
    dual: wp.array2d(dtype=wp.quat),
):
    """Unit dual quaternions ``(real, dual)`` ``[N, J]`` of rigid skinning matrices ``[N, J]``."""
    n, j = wp.tid()
    n += wp.max(first, 0)
    m = mats[n, j]
    r = wp.quat_from_matrix(wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2]))
    r = wp.normalize(r)
    t = wp.quat(m[0, 3], m[1, 3], m[2, 3], 0.0)
    real[n, j] = r
    dual[n, j] = 0.5 * (t * r)


_CACHE = {}


def skin_dq_kernel(width: int, with_normals: bool, with_morphs: bool = True):
    """The dual-quaternion skinning kernel for influence width ``width`` (compiled once per combination)."""
    key = (width, with_normals, with_morphs)
    if key in _CACHE:
        return _CACHE[key]

    vec_i, vec_w = influence_types(width)

    @wp.kernel(enable_backward=False, module="unique")
    def skin_vertices_dq(
        first: int,
        real: wp.array(dtype=wp.quat),
        dual: wp.array(dtype=wp.quat),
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
        b = tid - n * blocks
        V = base_points.shape[0]
        v0 = b * block
        v1 = wp.min(v0 + block, V)
        mb = n * num_joints
        ob = n * V
        v = int(v0)
        v_end = v1
        while v < v_end:
            p = base_points[v]
            q = base_normals[v]
            if wp.static(with_morphs):
                p, q = blend_morphs(
                    v, n, p, q, morph_start, morph_target, morph_dpos, morph_dnrm, morph_weight, with_normals
                )
            ji = joint_index[v]
            jw = joint_weight[v]
            # pivot: the first influence of largest weight
            pivot = ji[0]
            wmax = jw[0]
            for k in range(1, wp.static(width)):
                if jw[k] > wmax:
                    wmax = jw[k]
                    pivot = ji[k]
            rp = real[mb + pivot]
            br = wp.quat(0.0, 0.0, 0.0, 0.0)
            bd = wp.quat(0.0, 0.0, 0.0, 0.0)
            for k in range(wp.static(width)):
                w = jw[k]
                if w != 0.0:
                    j = ji[k]
                    rk = real[mb + j]
                    if wp.dot(rk, rp) < 0.0:
                        w = -w
                    br = br + w * rk
                    bd = bd + w * dual[mb + j]
            inv = 1.0 / wp.length(br)
            br = br * inv
            bd = bd * inv
            tq = 2.0 * (bd * wp.quat_inverse(br))
            points[ob + v] = wp.quat_rotate(br, p) + wp.vec3(tq[0], tq[1], tq[2])
            if wp.static(with_normals):
                normals[ob + v] = wp.normalize(wp.quat_rotate(br, q))
            v += 1

    _CACHE[key] = skin_vertices_dq
    return skin_vertices_dq
