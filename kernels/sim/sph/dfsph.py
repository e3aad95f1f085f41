"""Divergence-free SPH kernels (Bender & Koschier 2015, 2017), on the Verlet lists and
boundary particles of :mod:`warpanim.kernels.sim.sph.fluid`.

Densities and gradients are the fluid's kernel (``kind``): poly6 densities
(Müller 2003 eq. 20) with the spiky gradient (eq. 21) for ``MULLER`` (poly6's own
gradient vanishes at short range, and particles tunnelled through one-layer
boundaries), or the cubic spline / Wendland C2 for both.

For particle i, ``D_i = |sum_j m_j grad W_ij + sum_b psi_b grad W_ib|^2 +
sum_j |m_j grad W_ij|^2`` (Bender & Koschier 2017 eq. 8, the denominator of the
factor alpha_i, boundary particles in the first sum as in SPlisHSPlasH). A
source ``s_i`` (the density's rate of change, or its predicted excess) gives
``k_i = s_i / (c D_i)`` (``c = dt`` for divergence, ``dt^2`` for density), and the
velocity correction is ``v_i -= dt [sum_j m_j (k_i + k_j) grad W_ij +
sum_b psi_b k_i grad W_ib]``: the symmetric pressure form with
``k = p / rho^2``, so momentum between fluid particles is conserved.
"""

import warp as wp

from .common import Periodic, kernel_grad, min_image

wp.set_module_options({"enable_backward": False})


@wp.func
def grad_w(d: wp.vec3, r2: float, h: float, kind: int):
    """The pressure kernel's gradient with respect to x_i for ``d = x_i - x_j``: spiky
    (Müller 2003 eq. 21), whose gradient stays strong at short range (poly6's
    vanishes there, and particles tunnelled through one-layer boundaries)."""
    return kernel_grad(d, wp.sqrt(r2), h, kind)


@wp.kernel
def dfsph_factor(
    first: int,
    order: wp.uint64,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    vb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    use_boundary: int,
    h: float,
    floor: float,
    per: Periodic,
    kind: int,
    near: wp.array(dtype=wp.int32),
    denom: wp.array(dtype=float),
    gb: wp.array(dtype=wp.vec3),
    gvb: wp.array(dtype=float),
    grad: wp.array2d(dtype=wp.vec3),
):
    """``D_i`` (see the module docstring), at least ``floor``: a particle with few
    neighbours (a splash) would otherwise get an unbounded correction. Positions stay
    fixed through both solves, so the iterations reuse what only positions decide:
    ``grad[i, c] = grad W_ij`` for the c-th entry j of i's Verlet list (the same value
    the solves' passes would compute: they read it instead, with the same bits), and
    ``gb_i = sum_b psi_b grad W_ib`` instead of querying the boundary grid again, with
    ``gvb_i = sum_b psi_b v_b . grad W_ib`` for moving boundary particles."""
    i = wp.hash_grid_point_id(order, wp.tid() + wp.max(first, 0))  # cell order (kernels.sph ORDER)
    if i < 0:
        return
    if alive[i] == 0:
        return
    xi = x[i]
    g = wp.vec3(0.0)
    gbi = wp.vec3(0.0)
    gv = float(0.0)
    sq = float(0.0)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        d = min_image(xi - x[j], per)
        gw_ij = grad_w(d, wp.length_sq(d), h, kind)
        grad[i, c] = gw_ij
        gj = mass[j] * gw_ij
        g += gj
        sq += wp.dot(gj, gj)
        c += 1
    if use_boundary != 0 and near[i] != 0:  # (near: kernels.sph.boundary_near)
        q = wp.hash_grid_query(bgrid, xi, h)
        b = int(0)
        while wp.hash_grid_query_next(q, b):
            d = xi - xb[b]
            gw = psi[b] * grad_w(d, wp.length_sq(d), h, kind)
            gbi += gw
            gv += wp.dot(vb[b], gw)
    g += gbi
    gb[i] = gbi
    gvb[i] = gv
    denom[i] = wp.max(wp.dot(g, g) + sq, floor)


@wp.kernel
def dfsph_source(
    first: int,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    grad: wp.array2d(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    gb: wp.array(dtype=wp.vec3),
    gvb: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    denom: wp.array(dtype=float),
    rho0: float,
    dt: float,
    density_mode: int,
    min_neighbors: int,
    k: wp.array(dtype=float),
    err_sum: wp.array(dtype=float),
    err: wp.array(dtype=float),
    accumulate: int,
    slot: int,
    done: wp.array(dtype=wp.int32),
):
    """``drho/dt_i = sum_j m_j (v_i - v_j) . grad W_ij + v_i . gb_i - gvb_i`` (the boundary
    term ``sum_b psi_b (v_i - v_b) . grad W_ib`` with ``gb``, ``gvb`` and the pairs' ``grad W_ij``
    from :func:`dfsph_factor`).

    Divergence mode: ``s = max(drho/dt, 0)`` (0 for particles with fewer than
    ``min_neighbors`` neighbours, at the free surface) and ``k = s / (dt D)``.
    Density mode: ``s = max(rho + dt drho/dt - rho0, 0)`` and ``k = s / (dt^2 D)``.
    ``err_sum[slot]`` accumulates s (for the average error).
    """
    i = wp.tid() + wp.max(first, 0)
    if done[0] != 0:
        return
    if alive[i] == 0:
        k[i] = 0.0
        return
    vi = v[i]
    s = float(0.0)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        s += mass[j] * wp.dot(vi - v[j], grad[i, c])
        c += 1
    s += wp.dot(vi, gb[i]) - gvb[i]
    if density_mode != 0:
        e = wp.max(rho[i] + dt * s - rho0, 0.0)
        k[i] = 0.5 * e / (dt * dt * denom[i])
    else:
        e = wp.max(s, 0.0)
        if c_end < min_neighbors:
            e = 0.0
        k[i] = 0.5 * e / (dt * denom[i])
    err[i] = e
    if accumulate != 0:  # CUDA: a true atomic there; the CPU sums err in converge
        wp.atomic_add(err_sum, slot, e)


@wp.kernel
def dfsph_correct(
    first: int,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    grad: wp.array2d(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    gb: wp.array(dtype=wp.vec3),
    k: wp.array(dtype=float),
    dt: float,
    v: wp.array(dtype=wp.vec3),
    k_total: wp.array(dtype=float),
    done: wp.array(dtype=wp.int32),
):
    """``v_i -= dt [sum_j m_j (k_i + k_j) grad W_ij + k_i gb_i]`` (``gb_i = sum_b psi_b
    grad W_ib``, ``grad W_ij`` from :func:`dfsph_factor`); ``k_total += k`` (the solve's share
    of ``p / rho^2``)."""
    i = wp.tid() + wp.max(first, 0)
    if alive[i] == 0 or inv_mass[i] == 0.0 or done[0] != 0:
        return
    ki = k[i]
    acc = wp.vec3(0.0)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        acc += (mass[j] * (ki + k[j])) * grad[i, c]
        c += 1
    v[i] = v[i] - dt * (acc + ki * gb[i])
    k_total[i] = k_total[i] + ki


@wp.kernel
def predict_velocity(
    first: int,
    v: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    dt: float,
    vs: wp.array(dtype=wp.vec3),
):
    """``v* = v + dt f / m`` (the non-pressure forces)."""
    i = wp.tid() + wp.max(first, 0)
    vs[i] = v[i] + (dt * inv_mass[i]) * f[i]


@wp.kernel
def force_from_velocity(
    first: int,
    v: wp.array(dtype=wp.vec3),
    vs: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    dt: float,
    f: wp.array(dtype=wp.vec3),
):
    """The total force whose symplectic step gives ``v*``: ``f = m (v* - v) / dt``."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] != 0.0:
        f[i] = (mass[i] / dt) * (vs[i] - v[i])


@wp.kernel
def pressure_from_k(
    first: int,
    rho: wp.array(dtype=float),
    k_density: wp.array(dtype=float),
    k_div: wp.array(dtype=float),
    div_weight: float,
    p: wp.array(dtype=float),
):
    """``p = rho^2 (sum k_density + div_weight sum k_div)`` (k is p / rho^2 in the symmetric
    pressure form): the pressure whose force the step applied. With Akinci boundaries that
    hold (``psi_b = rho0 / sum W``), a resting column's density solve alone reads the
    hydrostatic gradient 13% low and both solves 3% low (measured, cubic spline, 2 s):
    the divergence solve carries part of the weight, so both count (div_weight = 1)."""
    i = wp.tid() + wp.max(first, 0)
    p[i] = rho[i] * rho[i] * (k_density[i] + div_weight * k_div[i])


@wp.kernel
def warm_start_mask(
    first: int, k_prev: wp.array(dtype=float), k_now: wp.array(dtype=float), k_warm: wp.array(dtype=float)
):
    """Warm start only where the particle is compressed now (``k_now > 0``, SPlisHSPlasH's
    rule): a surface particle must not be pushed by last step's pressure."""
    i = wp.tid() + wp.max(first, 0)
    w = float(0.0)
    if k_now[i] > 0.0:
        w = k_prev[i]
    k_warm[i] = w
