"""SPH kernels (Müller, Charypar & Gross 2003) and neighbour structures, normalised in 3D.

With support radius h and r = |x_i - x_j| <= h:

- poly6, for density (Müller 2003 eq. 20): ``W = 315 / (64 pi h^9) (h^2 - r^2)^3``
- spiky gradient, for pressure (eq. 21): ``grad W = -45 / (pi h^6) (h - r)^2 r_hat``
  (of ``W = 15 / (pi h^6) (h - r)^3``)
- viscosity Laplacian (eq. 22): ``lap W = 45 / (pi h^6) (h - r)``
  (of ``W = 15 / (2 pi h^3) (-r^3 / (2 h^3) + r^2 / h^2 + h / (2 r) - 1)``)

Neighbours come either from ``wp.HashGrid`` or from the course's spatial
hash: cells hashed with the primes 73856093, 19349663, 83492791 into a
table of about the particle count, particles sorted by hash so that each
occupied bucket is one contiguous run (Ihmsen et al. 2011, compact storage).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

PI = 3.141592653589793


@wp.func
def poly6(r2: float, h: float):
    h2 = h * h
    if r2 >= h2:
        return 0.0
    d = h2 - r2
    return 315.0 / (64.0 * PI * h2 * h2 * h2 * h2 * h) * d * d * d


@wp.func
def spiky_grad(d: wp.vec3, r: float, h: float):
    """Gradient of the spiky kernel w.r.t. x_i for ``d = x_i - x_j``."""
    if r >= h or r <= 1.0e-12:
        return wp.vec3(0.0)
    q = h - r
    return (-45.0 / (PI * h * h * h * h * h * h) * q * q / r) * d


@wp.func
def visc_lap(r: float, h: float):
    if r >= h:
        return 0.0
    return 45.0 / (PI * h * h * h * h * h * h) * (h - r)


@wp.func
def cohesion_spline(r: float, h: float):
    """Akinci, Akinci & Teschner 2013 eq. 2, ``C(r) = 32 / (pi h^9) (h - r)^3 r^3`` for
    ``h/2 < r <= h`` and ``2 (h - r)^3 r^3 - h^6 / 64`` for ``0 < r <= h/2`` (1/m^3):
    attractive at long range, repulsive close in, zero beyond h."""
    if r >= h or r <= 0.0:
        return 0.0
    q = (h - r) * (h - r) * (h - r) * r * r * r
    h3 = h * h * h
    if 2.0 * r <= h:
        q = 2.0 * q - h3 * h3 / 64.0
    return 32.0 / (PI * h3 * h3 * h3) * q


# -- the course's hash table ---------------------------------------------------------------
@wp.func
def cell_of(x: wp.vec3, inv_cell: float):
    return wp.vec3i(int(wp.floor(x[0] * inv_cell)), int(wp.floor(x[1] * inv_cell)), int(wp.floor(x[2] * inv_cell)))


@wp.func
def hash_cell(c: wp.vec3i, table_size: int):
    hv = (c[0] * 73856093) ^ (c[1] * 19349663) ^ (c[2] * 83492791)
    m = hv % table_size
    if m < 0:
        m += table_size
    return m


@wp.kernel
def hash_particles(x: wp.array(dtype=wp.vec3), inv_cell: float, table_size: int, keys: wp.array(dtype=wp.int32), values: wp.array(dtype=wp.int32)):
    i = wp.tid()
    keys[i] = hash_cell(cell_of(x[i], inv_cell), table_size)
    values[i] = i


@wp.kernel
def bucket_ranges(keys: wp.array(dtype=wp.int32), n: int, start: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32)):
    """After sorting by key: ``start[k]``/``end[k]`` bracket bucket k's run (empty buckets stay -1)."""
    i = wp.tid()
    k = keys[i]
    if i == 0 or keys[i - 1] != k:
        start[k] = i
    if i == n - 1 or keys[i + 1] != k:
        end[k] = i + 1


@wp.kernel
def clear_buckets(start: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32)):
    k = wp.tid()
    start[k] = -1
    end[k] = -1


# -- surfaces from particles ------------------------------------------------------------------
@wp.kernel
def splat_field(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    h: float,
    origin: wp.vec3,
    spacing: float,
    field: wp.array3d(dtype=float),
):
    """The SPH colour field ``c(x) = sum_j m_j / rho_j W_poly6(x - x_j)`` at each grid node
    (about 1 inside the fluid, 0 outside; the surface is its 0.5 level)."""
    a, b, c = wp.tid()
    pos = origin + wp.vec3(float(a), float(b), float(c)) * spacing
    s = float(0.0)
    q = wp.hash_grid_query(grid, pos, h)
    j = int(0)
    while wp.hash_grid_query_next(q, j):
        if alive[j] != 0:
            s += mass[j] / rho[j] * poly6(wp.length_sq(pos - x[j]), h)
    field[a, b, c] = s


@wp.kernel
def kernel_samples(r: wp.array(dtype=float), h: float, w: wp.array(dtype=float), g: wp.array(dtype=float), lap: wp.array(dtype=float)):
    """poly6, the radial component of the spiky gradient, and the viscosity Laplacian at distances r."""
    i = wp.tid()
    w[i] = poly6(r[i] * r[i], h)
    d = wp.vec3(r[i], 0.0, 0.0)
    g[i] = spiky_grad(d, r[i], h)[0]
    lap[i] = visc_lap(r[i], h)



# -- periodic domains ---------------------------------------------------------------------
@wp.struct
class Periodic:
    """A periodic box: ``size`` (m) per axis, ``inv = 1 / size`` (0 on open axes), ``lo`` its
    lower corner and ``on`` = 1 when any axis wraps."""

    size: wp.vec3
    inv: wp.vec3
    lo: wp.vec3
    on: int


@wp.func
def min_image(d: wp.vec3, per: Periodic):
    """The shortest periodic image of the separation ``d`` (``d - L round(d / L)`` per axis)."""
    if per.on == 0:
        return d
    return d - wp.cw_mul(per.size, wp.vec3(wp.round(d[0] * per.inv[0]), wp.round(d[1] * per.inv[1]), wp.round(d[2] * per.inv[2])))


@wp.func
def image_shift(xi: wp.vec3, per: Periodic, radius: float, a: int, axis: int):
    """Shift along ``axis`` for image code ``a`` (0: none, 1: +L when near the low face,
    2: -L when near the high face); ``-1`` when that image is not needed."""
    if a == 0:
        return 0.0
    if per.inv[axis] == 0.0:
        return -1.0e30
    u = xi[axis] - per.lo[axis]
    if a == 1 and u < radius:
        return per.size[axis]
    if a == 2 and u > per.size[axis] - radius:
        return -per.size[axis]
    return -1.0e30


# -- Verlet neighbour lists (one grid query reused across steps) ------------------------------
@wp.kernel
def build_neighbor_list(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    radius: float,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x_ref: wp.array(dtype=wp.vec3),
    overflow: wp.array(dtype=wp.int32),
    per: Periodic,
):
    """Neighbours of i within ``radius`` (h plus a skin), self excluded, at most ``nbr.shape[1]``.

    In a periodic box the grid is also queried at the images ``x_i +- L`` of particles
    within ``radius`` of a face (up to 8 queries at a corner); ``L > 2 radius`` keeps
    each neighbour's image unique, and the pair kernels use :func:`min_image`.
    """
    tid = wp.tid()
    i = wp.hash_grid_point_id(grid, tid)
    if i < 0:
        return
    xi = x[i]
    x_ref[i] = xi
    c = int(0)
    cap = nbr.shape[1]
    r2max = radius * radius
    na = int(1)
    if per.on != 0:
        na = 3
    a0 = int(0)
    while a0 < na:
        s0 = image_shift(xi, per, radius, a0, 0)
        a1 = int(0)
        while a1 < na:
            s1 = image_shift(xi, per, radius, a1, 1)
            a2 = int(0)
            while a2 < na:
                s2 = image_shift(xi, per, radius, a2, 2)
                if s0 > -1.0e29 and s1 > -1.0e29 and s2 > -1.0e29:
                    xq = xi + wp.vec3(s0, s1, s2)
                    q = wp.hash_grid_query(grid, xq, radius)
                    j = int(0)
                    while wp.hash_grid_query_next(q, j):
                        if j != i and alive[j] != 0:
                            if wp.length_sq(xq - x[j]) < r2max:
                                if c < cap:
                                    nbr[i, c] = j
                                c += 1
                a2 += 1
            a1 += 1
        a0 += 1
    if c > cap:
        wp.atomic_max(overflow, 0, c)
        c = cap
    count[i] = c


@wp.kernel
def max_displacement(x: wp.array(dtype=wp.vec3), x_ref: wp.array(dtype=wp.vec3), alive: wp.array(dtype=wp.int32), per: Periodic, out: wp.array(dtype=float)):
    i = wp.tid()
    if alive[i] != 0:
        wp.atomic_max(out, 0, wp.length(min_image(x[i] - x_ref[i], per)))


@wp.kernel
def density_pressure_list(
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    h: float,
    rho0: float,
    stiffness: float,
    rho: wp.array(dtype=float),
    p: wp.array(dtype=float),
    p_over_rho2: wp.array(dtype=float),
    per: Periodic,
):
    """``rho_i = sum_j m_j W_poly6`` over the Verlet list (self term added explicitly) and the
    Tait pressure ``B ((rho/rho0)^7 - 1)``, clamped at 0 (no tension at the free surface);
    also ``p / rho^2`` for the force pass."""
    i = wp.tid()
    if alive[i] == 0:
        return
    xi = x[i]
    h2 = h * h
    s = mass[i] * poly6(0.0, h)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        r2 = wp.length_sq(min_image(xi - x[j], per))
        if r2 < h2:
            s += mass[j] * poly6(r2, h)
        c += 1
    rho[i] = s
    r = s / rho0
    r2 = r * r
    pi = wp.max(stiffness * (r2 * r2 * r2 * r - 1.0), 0.0)
    p[i] = pi
    p_over_rho2[i] = pi / (s * s)


@wp.kernel
def pressure_viscosity_list(
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    rho: wp.array(dtype=float),
    p_over_rho2: wp.array(dtype=float),
    h: float,
    mu: float,
    alpha_ch: float,
    f: wp.array(dtype=wp.vec3),
    per: Periodic,
    cohesion: float,
    rho0: float,
):
    """Symmetric pressure force ``-m_i sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W_spiky``,
    Laplacian viscosity ``mu m_i sum_j m_j (v_j - v_i) / (rho_i rho_j) lap W_visc``
    (Müller 2003 eqs. 10 and 14, momentum-conserving forms) and Monaghan's artificial
    viscosity for approaching pairs, ``Pi_ij = -nu (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2)``
    with ``nu = 2 alpha h c / (rho_i + rho_j)`` (Becker & Teschner 2007), which damps
    WCSPH's acoustic noise; ``alpha_ch = alpha c h``. With ``cohesion = gamma > 0`` also
    Akinci 2013's cohesion ``-gamma m_i m_j 2 rho0 / (rho_i + rho_j) C(r) r_hat`` (surface
    tension). Over the Verlet list."""
    i = wp.tid()
    if alive[i] == 0:
        return
    xi = x[i]
    vi = v[i]
    pi = p_over_rho2[i]
    rhoi = rho[i]
    h2 = h * h
    kg = -45.0 / (PI * h2 * h2 * h2)
    acc = wp.vec3(0.0)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        d = min_image(xi - x[j], per)
        r2 = wp.length_sq(d)
        if r2 < h2 and r2 > 1.0e-24:
            r = wp.sqrt(r2)
            hr = h - r
            rhoj = rho[j]
            pij = pi + p_over_rho2[j]
            vij = vi - v[j]
            vx = wp.dot(vij, d)
            if vx < 0.0:
                pij = pij - 2.0 * alpha_ch / (rhoi + rhoj) * vx / (r2 + 0.01 * h2)
            mj = mass[j]
            acc = acc - (mj * pij * kg * hr * hr / r) * d - (mu * mj * (-kg) * hr / (rhoi * rhoj)) * vij
            if cohesion > 0.0:  # surface tension: -gamma m_i m_j K_ij C(r) r_hat (Akinci 2013 eqs. 1, 4)
                acc = acc - (cohesion * mj * 2.0 * rho0 / (rhoi + rhoj) * cohesion_spline(r, h) / r) * d
        c += 1
    f[i] = f[i] + mass[i] * acc


# -- boundary particles (Akinci et al. 2012) ---------------------------------------------------
@wp.kernel
def boundary_volume(grid: wp.uint64, xb: wp.array(dtype=wp.vec3), h: float, scale: float, psi: wp.array(dtype=float)):
    """``psi_b = scale / sum_k W(x_b - x_k)`` over boundary neighbours k (Akinci 2012 eq. 4 with
    ``scale = gamma rho0``): a boundary particle's rest mass, corrected for uneven sampling."""
    b = wp.tid()
    s = float(0.0)
    q = wp.hash_grid_query(grid, xb[b], h)
    k = int(0)
    while wp.hash_grid_query_next(q, k):
        s += poly6(wp.length_sq(xb[b] - xb[k]), h)
    psi[b] = scale / s


@wp.kernel
def boundary_density(grid: wp.uint64, xb: wp.array(dtype=wp.vec3), psi: wp.array(dtype=float), x: wp.array(dtype=wp.vec3), alive: wp.array(dtype=wp.int32), h: float, rho0: float, stiffness: float, rho: wp.array(dtype=float), p: wp.array(dtype=float), p_over_rho2: wp.array(dtype=float)):
    """``rho_i += sum_b psi_b W(x_i - x_b)`` (Akinci 2012 eq. 6), then the Tait pressure again."""
    i = wp.tid()
    if alive[i] == 0:
        return
    xi = x[i]
    s = rho[i]
    q = wp.hash_grid_query(grid, xi, h)
    b = int(0)
    while wp.hash_grid_query_next(q, b):
        s += psi[b] * poly6(wp.length_sq(xi - xb[b]), h)
    rho[i] = s
    r = s / rho0
    r2 = r * r
    pi = wp.max(stiffness * (r2 * r2 * r2 * r - 1.0), 0.0)
    p[i] = pi
    p_over_rho2[i] = pi / (s * s)


@wp.kernel
def boundary_pressure(grid: wp.uint64, xb: wp.array(dtype=wp.vec3), psi: wp.array(dtype=float), x: wp.array(dtype=wp.vec3), mass: wp.array(dtype=float), alive: wp.array(dtype=wp.int32), p_over_rho2: wp.array(dtype=float), h: float, f: wp.array(dtype=wp.vec3)):
    """``f_i -= m_i sum_b psi_b (p_i / rho_i^2) grad W_spiky(x_i - x_b)`` (Akinci 2012 eq. 10)."""
    i = wp.tid()
    if alive[i] == 0:
        return
    xi = x[i]
    acc = wp.vec3(0.0)
    q = wp.hash_grid_query(grid, xi, h)
    b = int(0)
    while wp.hash_grid_query_next(q, b):
        d = xi - xb[b]
        acc = acc - (psi[b] * p_over_rho2[i]) * spiky_grad(d, wp.length(d), h)
    f[i] = f[i] + mass[i] * acc


# -- PCISPH (Solenthaler & Pajarola 2009) ----------------------------------------------------
@wp.kernel
def pcisph_predict(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    f_other: wp.array(dtype=wp.vec3),
    fp: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    dt: float,
    xp: wp.array(dtype=wp.vec3),
):
    """Predicted position ``x* = x + dt (v + dt (f_other + f_p) / m)`` (symplectic Euler)."""
    i = wp.tid()
    if alive[i] == 0:
        xp[i] = x[i]
        return
    xp[i] = x[i] + dt * (v[i] + dt * inv_mass[i] * (f_other[i] + fp[i]))


@wp.kernel
def pcisph_correct(
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    xp: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    use_boundary: int,
    h: float,
    rho0: float,
    delta: float,
    rho: wp.array(dtype=float),
    p: wp.array(dtype=float),
    err_sum: wp.array(dtype=float),
    per: Periodic,
):
    """Predicted density (fluid and boundary), its compression ``max(rho* - rho0, 0)`` and the
    pressure update ``p += delta * err`` (Solenthaler & Pajarola 2009, eq. 8)."""
    i = wp.tid()
    if alive[i] == 0:
        return
    xi = xp[i]
    h2 = h * h
    s = mass[i] * poly6(0.0, h)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        r2 = wp.length_sq(min_image(xi - xp[j], per))
        if r2 < h2:
            s += mass[j] * poly6(r2, h)
        c += 1
    if use_boundary != 0:
        q = wp.hash_grid_query(bgrid, xi, h)
        b = int(0)
        while wp.hash_grid_query_next(q, b):
            s += psi[b] * poly6(wp.length_sq(xi - xb[b]), h)
    rho[i] = s
    e = wp.max(s - rho0, 0.0)
    p[i] = p[i] + delta * e
    wp.atomic_add(err_sum, 0, e)


@wp.kernel
def pcisph_pressure_force(
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    xp: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    use_boundary: int,
    p: wp.array(dtype=float),
    h: float,
    rho0: float,
    fp: wp.array(dtype=wp.vec3),
    per: Periodic,
):
    """``f_p,i = -m_i [sum_j m_j (p_i + p_j) / rho0^2 grad W + sum_b psi_b p_i / rho0^2 grad W]``
    at the predicted positions (spiky gradient)."""
    i = wp.tid()
    if alive[i] == 0:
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
            acc = acc - (mass[j] * (pi + p[j] / (rho0 * rho0))) * spiky_grad(d, wp.sqrt(r2), h)
        c += 1
    if use_boundary != 0:
        q = wp.hash_grid_query(bgrid, xi, h)
        b = int(0)
        while wp.hash_grid_query_next(q, b):
            d = xi - xb[b]
            acc = acc - (psi[b] * pi) * spiky_grad(d, wp.length(d), h)
    fp[i] = mass[i] * acc


@wp.kernel
def add_vec3(a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    a[i] = a[i] + b[i]


# -- XSPH velocity smoothing (Monaghan 1989) ------------------------------------------------
@wp.kernel
def xsph_velocity(
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    h: float,
    eps: float,
    per: Periodic,
    v_out: wp.array(dtype=wp.vec3),
):
    """``v_i + eps sum_j 2 m_j / (rho_i + rho_j) (v_j - v_i) W_poly6(x_ij)`` into ``v_out``
    (Monaghan 1989's XSPH): neighbours move more alike, and since the pair terms are
    antisymmetric once weighted by m_i, momentum is unchanged. Pinned and dead
    particles keep their velocity."""
    i = wp.tid()
    vi = v[i]
    if alive[i] == 0 or inv_mass[i] == 0.0:
        v_out[i] = vi
        return
    xi = x[i]
    rhoi = rho[i]
    h2 = h * h
    acc = wp.vec3(0.0)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        r2 = wp.length_sq(min_image(xi - x[j], per))
        if r2 < h2:
            acc += (2.0 * mass[j] / (rhoi + rho[j]) * poly6(r2, h)) * (v[j] - vi)
        c += 1
    v_out[i] = vi + eps * acc
