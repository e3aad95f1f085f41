"""PCISPH kernels (Solenthaler & Pajarola 2009) on the Verlet lists and boundary particles."""

import warp as wp

from .common import Periodic, boundary_density_sum, density_sum, kernel_grad, min_image

wp.set_module_options({"enable_backward": False})


@wp.func
def may_meet_boundary(
    i: int, xi: wp.vec3, near: wp.array(dtype=wp.int32), x_ref: wp.array(dtype=wp.vec3), half_skin: float
):
    """False only when no boundary particle can lie within h of the predicted position xi:
    particle i had none within h + skin at the list build (``near[i] == 0``,
    ``kernels.sph.boundary_near``) and xi is less than half the skin from where it was
    then. Skipping the boundary query there changes no sum (it would add nothing)."""
    if near[i] != 0:
        return True
    return wp.length(xi - x_ref[i]) >= half_skin


@wp.kernel
def pcisph_predict(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    f_other: wp.array(dtype=wp.vec3),
    fp: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    dt: float,
    xp: wp.array(dtype=wp.vec3),
    done: wp.array(dtype=wp.int32),
):
    """Predicted position ``x* = x + dt (v + dt (f_other + f_p) / m)`` (symplectic Euler)."""
    i = wp.tid() + wp.max(first, 0)
    if done[0] != 0:
        return
    if alive[i] == 0:
        xp[i] = x[i]
        return
    xp[i] = x[i] + dt * (v[i] + dt * inv_mass[i] * (f_other[i] + fp[i]))


@wp.kernel
def pcisph_correct(
    first: int,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    xp: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    use_boundary: int,
    near: wp.array(dtype=wp.int32),
    x_ref: wp.array(dtype=wp.vec3),
    half_skin: float,
    h: float,
    rho0: float,
    delta: float,
    rho: wp.array(dtype=float),
    p: wp.array(dtype=float),
    err_sum: wp.array(dtype=float),
    err: wp.array(dtype=float),
    accumulate: int,
    per: Periodic,
    slot: int,
    done: wp.array(dtype=wp.int32),
    kind: int,
):
    """Predicted density (fluid and boundary), its compression ``max(rho* - rho0, 0)`` and the
    pressure update ``p += delta * err`` (Solenthaler & Pajarola 2009, eq. 8)."""
    i = wp.tid() + wp.max(first, 0)
    if alive[i] == 0 or done[0] != 0:
        return
    xi = xp[i]
    s = density_sum(i, xi, nbr, count, xp, mass, h, per, kind)
    if use_boundary != 0 and may_meet_boundary(i, xi, near, x_ref, half_skin):
        s += boundary_density_sum(bgrid, xb, psi, xi, h, kind)
    rho[i] = s
    e = wp.max(s - rho0, 0.0)
    p[i] = p[i] + delta * e
    err[i] = e
    if accumulate != 0:  # CUDA: a true atomic there; the CPU sums err in converge
        wp.atomic_add(err_sum, slot, e)


@wp.kernel
def pcisph_pressure_force(
    first: int,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    xp: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    use_boundary: int,
    near: wp.array(dtype=wp.int32),
    x_ref: wp.array(dtype=wp.vec3),
    half_skin: float,
    p: wp.array(dtype=float),
    h: float,
    rho0: float,
    fp: wp.array(dtype=wp.vec3),
    per: Periodic,
    done: wp.array(dtype=wp.int32),
    kind: int,
):
    """``f_p,i = -m_i [sum_j m_j (p_i + p_j) / rho0^2 grad W + sum_b psi_b p_i / rho0^2 grad W]``
    at the predicted positions (the fluid's pressure kernel)."""
    i = wp.tid() + wp.max(first, 0)
    if alive[i] == 0 or done[0] != 0:
        return
    xi = xp[i]
    h2 = h * h
    pi = p[i] / (rho0 * rho0)
    acc = wp.vec3(0.0)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        d = min_image(xi - xp[j], per)
        r2 = wp.length_sq(d)
        if r2 < h2 and r2 > 1.0e-24:
            acc = acc - (mass[j] * (pi + p[j] / (rho0 * rho0))) * kernel_grad(d, wp.sqrt(r2), h, kind)
        c += 1
    if use_boundary != 0 and may_meet_boundary(i, xi, near, x_ref, half_skin):
        q = wp.hash_grid_query(bgrid, xi, h)
        b = int(0)
        while wp.hash_grid_query_next(q, b):
            d = xi - xb[b]
            acc = acc - (psi[b] * pi) * kernel_grad(d, wp.length(d), h, kind)
    fp[i] = mass[i] * acc


@wp.kernel
def add_vec3(first: int, a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3)):
    i = wp.tid() + wp.max(first, 0)
    a[i] = a[i] + b[i]


@wp.kernel
def pcisph_k(first: int, p: wp.array(dtype=float), inv_rho0_sq: float, k: wp.array(dtype=float)):
    """``k_i = p_i / rho0^2``: the pressure term of the final force, for the boundary reactions."""
    i = wp.tid() + wp.max(first, 0)
    k[i] = p[i] * inv_rho0_sq
