"""Geometric multigrid V-cycle for the pressure Poisson system, used as the
preconditioner of CG (Tatebe 1993, "The multigrid preconditioned conjugate
gradient method"): damped Jacobi smoothing, restriction by summing the 2^d
children (the transpose of piecewise-constant prolongation) and coarse
operators that sum the fine faces between coarse cells (coefficient
``2^((d-1) l) / dx^2`` on level ``l``), so the cycle is a symmetric operator.
"""

import warp as wp

from .mac import flatten, unflatten
from .pcg import poisson_apply

wp.set_module_options({"enable_backward": False})


@wp.kernel
def coarsen_solid(fine: wp.array3d(dtype=wp.int32), coarse: wp.array3d(dtype=wp.int32)):
    """A coarse cell is solid when every fine child inside the grid is solid."""
    i, j, k = wp.tid()
    allsolid = int(1)
    for c in range(8):
        fi = 2 * i + (c & 1)
        fj = 2 * j + ((c >> 1) & 1)
        fk = 2 * k + ((c >> 2) & 1)
        if fi < fine.shape[0] and fj < fine.shape[1] and fk < fine.shape[2]:
            if fine[fi, fj, fk] == 0:
                allsolid = 0
    coarse[i, j, k] = allsolid


@wp.kernel
def smooth(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    flags: wp.array(dtype=wp.int32),
    diag: wp.array(dtype=float),
    n: wp.vec3i,
    coef: float,
    omega: float,
    out: wp.array(dtype=float),
):
    """One damped Jacobi sweep ``out = x + omega D^-1 (b - A x)``."""
    t = wp.tid()
    ax = poisson_apply(x, flags, diag, t, n, coef)
    out[t] = x[t] + omega * (b[t] - ax) / (diag[t] * coef)


@wp.kernel
def smooth_from_zero(
    b: wp.array(dtype=float), diag: wp.array(dtype=float), coef: float, omega: float, out: wp.array(dtype=float)
):
    """The first sweep from ``x = 0``: ``out = omega D^-1 b``."""
    t = wp.tid()
    out[t] = omega * b[t] / (diag[t] * coef)


@wp.kernel
def residual_restrict(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    flags: wp.array(dtype=wp.int32),
    diag: wp.array(dtype=float),
    n: wp.vec3i,
    coef: float,
    nc: wp.vec3i,
    bc: wp.array(dtype=float),
):
    """``bc[parent] += b - A x`` (launched over the fine cells; ``bc`` zeroed before)."""
    t = wp.tid()
    r = b[t] - poisson_apply(x, flags, diag, t, n, coef)
    if (flags[t] & 64) != 0:
        c = unflatten(t, n)
        p = wp.vec3i(c[0] // 2, c[1] // 2, c[2] // 2)
        if nc[2] == 1:
            p = wp.vec3i(p[0], p[1], 0)
        wp.atomic_add(bc, flatten(p, nc), r)


@wp.kernel
def prolong_add(
    xc: wp.array(dtype=float), nc: wp.vec3i, flags: wp.array(dtype=wp.int32), n: wp.vec3i, x: wp.array(dtype=float)
):
    """``x += xc[parent]`` on the fine fluid cells."""
    t = wp.tid()
    if (flags[t] & 64) != 0:
        c = unflatten(t, n)
        p = wp.vec3i(c[0] // 2, c[1] // 2, c[2] // 2)
        if nc[2] == 1:
            p = wp.vec3i(p[0], p[1], 0)
        x[t] = x[t] + xc[flatten(p, nc)]


@wp.kernel
def dot_rz(r: wp.array(dtype=float), z: wp.array(dtype=float), s: wp.array(dtype=wp.float64)):
    """``s[2] += r.z`` (the preconditioned product after the V-cycle)."""
    t = wp.tid()
    wp.atomic_add(s, 2, wp.float64(r[t] * z[t]))


@wp.kernel
def dot_rz0(
    r: wp.array(dtype=float), z: wp.array(dtype=float), p: wp.array(dtype=float), s: wp.array(dtype=wp.float64)
):
    """Start: ``p = z``; ``s[0] += r.z``."""
    t = wp.tid()
    p[t] = z[t]
    wp.atomic_add(s, 0, wp.float64(r[t] * z[t]))


@wp.kernel
def fluid_sum(z: wp.array(dtype=float), flags: wp.array(dtype=wp.int32), acc: wp.array(dtype=wp.float64)):
    """``acc += (sum of z, count)`` over the fluid rows."""
    t = wp.tid()
    if (flags[t] & 64) != 0:
        wp.atomic_add(acc, 0, wp.float64(z[t]))
        wp.atomic_add(acc, 1, wp.float64(1.0))


@wp.kernel
def remove_fluid_mean(z: wp.array(dtype=float), flags: wp.array(dtype=wp.int32), acc: wp.array(dtype=wp.float64)):
    """``z -= mean`` on the fluid rows: keeps a closed domain's preconditioned residual out of the
    constant null space (the coarse levels do not resolve it)."""
    t = wp.tid()
    if (flags[t] & 64) != 0 and acc[1] > wp.float64(0.0):
        z[t] = z[t] - float(acc[0] / acc[1])
