"""A fused Jacobi-preconditioned CG for the pressure Poisson system (Hestenes &
Stiefel 1952; Saad, *Iterative Methods*, alg. 9.1): four launches an iteration
(``q = A p`` with ``p.q``; the x/r/z update with ``r.z`` and ``r.r``; the scalar
step; ``p = z + beta p``), the dot products accumulated in float64.

Scalars ``s`` (float64): 0 ``r.z``, 1 ``p.q``, 2 new ``r.z``, 3 ``r.r``, 4 new
``r.r``, 5 beta, 6 tolerance^2; ``state`` (int32): 0 iterations, 1 go on (the
``capture_while`` condition), 2 the iteration cap.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def poisson_apply(
    p: wp.array(dtype=float),
    flags: wp.array(dtype=wp.int32),
    diag: wp.array(dtype=float),
    t: int,
    n: wp.vec3i,
    inv_dx2: float,
):
    f = flags[t]
    ax = p[t] * inv_dx2
    if f & 64:
        sx = n[1] * n[2]
        sy = n[2]
        off = float(0.0)
        if f & 1:
            off += p[t - sx]
        if f & 2:
            off += p[t + sx]
        if f & 4:
            off += p[t - sy]
        if f & 8:
            off += p[t + sy]
        if f & 16:
            off += p[t - 1]
        if f & 32:
            off += p[t + 1]
        ax = (diag[t] * p[t] - off) * inv_dx2
    return ax


@wp.kernel
def pcg_start(
    b: wp.array(dtype=float),
    diag: wp.array(dtype=float),
    dx2: float,
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
    z: wp.array(dtype=float),
    p: wp.array(dtype=float),
    s: wp.array(dtype=wp.float64),
):
    """``x = 0, r = b, z = p = D^-1 r``; accumulate ``r.z`` and ``r.r``."""
    t = wp.tid()
    rt = b[t]
    zt = rt * dx2 / diag[t]
    x[t] = 0.0
    r[t] = rt
    z[t] = zt
    p[t] = zt
    wp.atomic_add(s, 0, wp.float64(rt * zt))
    wp.atomic_add(s, 3, wp.float64(rt * rt))


@wp.kernel
def pcg_tolerance(s: wp.array(dtype=wp.float64), state: wp.array(dtype=wp.int32), tol: float, atol: float):
    """``tol^2 = max(tol^2 ||b||^2, atol^2)``; go on while ``r.r`` is above it."""
    a = wp.max(wp.float64(tol) * wp.float64(tol) * s[3], wp.float64(atol) * wp.float64(atol))
    s[6] = a
    state[0] = 0
    state[1] = wp.where(s[3] > a and state[2] > 0, 1, 0)


@wp.kernel
def pcg_apply(
    p: wp.array(dtype=float),
    flags: wp.array(dtype=wp.int32),
    diag: wp.array(dtype=float),
    n: wp.vec3i,
    inv_dx2: float,
    q: wp.array(dtype=float),
    s: wp.array(dtype=wp.float64),
):
    """``q = A p``; accumulate ``p.q``."""
    t = wp.tid()
    qt = poisson_apply(p, flags, diag, t, n, inv_dx2)
    q[t] = qt
    wp.atomic_add(s, 1, wp.float64(p[t] * qt))


@wp.kernel
def pcg_update(
    p: wp.array(dtype=float),
    q: wp.array(dtype=float),
    diag: wp.array(dtype=float),
    dx2: float,
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
    z: wp.array(dtype=float),
    s: wp.array(dtype=wp.float64),
):
    """``alpha = r.z / p.q; x += alpha p; r -= alpha q; z = D^-1 r``; accumulate the new ``r.z``, ``r.r``."""
    t = wp.tid()
    alpha = float(s[0] / s[1]) if s[1] != wp.float64(0.0) else 0.0
    x[t] = x[t] + alpha * p[t]
    rt = r[t] - alpha * q[t]
    zt = rt * dx2 / diag[t]
    r[t] = rt
    z[t] = zt
    wp.atomic_add(s, 2, wp.float64(rt * zt))
    wp.atomic_add(s, 4, wp.float64(rt * rt))


@wp.kernel
def pcg_scalars(s: wp.array(dtype=wp.float64), state: wp.array(dtype=wp.int32)):
    """``beta = new r.z / r.z``; roll the accumulators; count; go on while ``r.r > tol^2``."""
    beta = wp.float64(0.0)
    if s[0] != wp.float64(0.0):
        beta = s[2] / s[0]
    s[5] = beta
    s[0] = s[2]
    s[3] = s[4]
    s[1] = wp.float64(0.0)
    s[2] = wp.float64(0.0)
    s[4] = wp.float64(0.0)
    it = state[0] + 1
    state[0] = it
    state[1] = wp.where(s[3] > s[6] and it < state[2], 1, 0)


@wp.kernel
def pcg_direction(z: wp.array(dtype=float), s: wp.array(dtype=wp.float64), p: wp.array(dtype=float)):
    """``p = z + beta p``."""
    t = wp.tid()
    p[t] = z[t] + float(s[5]) * p[t]


@wp.kernel
def pcg_update_r(
    p: wp.array(dtype=float),
    q: wp.array(dtype=float),
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
    s: wp.array(dtype=wp.float64),
):
    """``alpha = r.z / p.q; x += alpha p; r -= alpha q``; accumulate the new ``r.r`` (an outside
    preconditioner then gives ``z`` and ``r.z``)."""
    t = wp.tid()
    alpha = float(s[0] / s[1]) if s[1] != wp.float64(0.0) else 0.0
    x[t] = x[t] + alpha * p[t]
    rt = r[t] - alpha * q[t]
    r[t] = rt
    wp.atomic_add(s, 4, wp.float64(rt * rt))
