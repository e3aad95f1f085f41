"""Weakly compressible SPH kernels (Müller 2003; Becker & Teschner 2007): densities and Tait
pressures, pair forces, Akinci 2012 boundary particles, XSPH and the colour field,
all over the Verlet lists of :mod:`warpanim.kernels.sim.sph.neighbors`.

Kernels taking ``first`` write only their own particle's (or grid node's) slots and are
launched through ``warpanim.parallel.launch`` (split over CPU threads, bit-identical for
any thread count). Reductions over particles are written so that no two host threads
share a slot: :func:`max_displacement_blocks` (one slot per fixed block of particles) and
:func:`converge` (a one-thread serial sum of per-particle errors); :func:`count_live`
(a shared ``wp.atomic_add``) runs on CUDA only."""

import warp as wp

from .common import PI, Periodic, boundary_density_sum, cohesion_spline, density_sum, kernel_grad, kernel_w, min_image

wp.set_module_options({"enable_backward": False})

# ORDER: the boundary passes run over the fluid particles in the cell order of the fluid's
# HashGrid (``order``, ``wp.hash_grid_point_id``) rather than by index: particles near a wall
# are then spread evenly over the chunks of a split launch (by index, a wall's particles
# fill one chunk: 0.73 balance at 2 threads on the dam break, 0.95+ in cell order). Each
# particle's own result does not depend on the order.


@wp.kernel
def splat_field(
    first: int,
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    rho: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    h: float,
    origin: wp.vec3,
    spacing: float,
    kind: int,
    field: wp.array3d(dtype=float),
):
    """The SPH colour field ``c(x) = sum_j m_j / rho_j W(x - x_j)`` (the fluid's kernel) at each grid node
    (about 1 inside the fluid, 0 outside; the surface is its 0.5 level)."""
    a, b, c = wp.tid()
    a += wp.max(first, 0)
    pos = origin + wp.vec3(float(a), float(b), float(c)) * spacing
    s = float(0.0)
    q = wp.hash_grid_query(grid, pos, h)
    j = int(0)
    while wp.hash_grid_query_next(q, j):
        if alive[j] != 0:
            s += mass[j] / rho[j] * kernel_w(wp.length_sq(pos - x[j]), h, kind)
    field[a, b, c] = s


@wp.kernel
def density_pressure_list(
    first: int,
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
    kind: int,
):
    """``rho_i = sum_j m_j W`` over the Verlet list (self term added explicitly) and the
    Tait pressure ``B ((rho/rho0)^7 - 1)``, clamped at 0 (no tension at the free surface);
    also ``p / rho^2`` for the force pass."""
    i = wp.tid() + wp.max(first, 0)
    if alive[i] == 0:
        return
    s = density_sum(i, x[i], nbr, count, x, mass, h, per, kind)
    rho[i] = s
    r = s / rho0
    r2 = r * r
    pi = wp.max(stiffness * (r2 * r2 * r2 * r - 1.0), 0.0)
    p[i] = pi
    p_over_rho2[i] = pi / (s * s)


@wp.kernel
def pressure_viscosity_list(
    first: int,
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
    kind: int,
):
    """Symmetric pressure force ``-m_i sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad W`` (the fluid's
    pressure kernel: spiky, cubic or Wendland),
    Laplacian viscosity ``mu m_i sum_j m_j (v_j - v_i) / (rho_i rho_j) lap W_visc``
    (Müller 2003 eqs. 10 and 14, momentum-conserving forms) and Monaghan's artificial
    viscosity for approaching pairs, ``Pi_ij = -nu (v_ij . x_ij) / (|x_ij|^2 + 0.01 h^2)``
    with ``nu = 2 alpha h c / (rho_i + rho_j)`` (Becker & Teschner 2007), which damps
    WCSPH's acoustic noise; ``alpha_ch = alpha c h``. With ``cohesion = gamma > 0`` also
    Akinci 2013's cohesion ``-gamma m_i m_j 2 rho0 / (rho_i + rho_j) C(r) r_hat`` (surface
    tension). Over the Verlet list."""
    i = wp.tid() + wp.max(first, 0)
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
            acc = acc - (mj * pij) * kernel_grad(d, r, h, kind) - (mu * mj * (-kg) * hr / (rhoi * rhoj)) * vij
            if cohesion > 0.0:  # surface tension: -gamma m_i m_j K_ij C(r) r_hat (Akinci 2013 eqs. 1, 4)
                acc = acc - (cohesion * mj * 2.0 * rho0 / (rhoi + rhoj) * cohesion_spline(r, h) / r) * d
        c += 1
    f[i] = f[i] + mass[i] * acc


@wp.kernel
def boundary_volume(
    first: int,
    grid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    h: float,
    scale: float,
    kind: int,
    offset: int,
    psi: wp.array(dtype=float),
):
    """``psi_b = scale / sum_k W(x_b - x_k)`` over boundary neighbours k (Akinci 2012 eq. 4 with
    ``scale = gamma rho0``): a boundary particle's rest mass, corrected for uneven sampling.
    Thread t computes boundary particle ``offset + t`` (a moving body's range)."""
    b = wp.tid() + wp.max(first, 0) + offset
    s = float(0.0)
    q = wp.hash_grid_query(grid, xb[b], h)
    k = int(0)
    while wp.hash_grid_query_next(q, k):
        s += kernel_w(wp.length_sq(xb[b] - xb[k]), h, kind)
    psi[b] = scale / s


@wp.kernel
def boundary_density(
    first: int,
    order: wp.uint64,
    grid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    x: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    h: float,
    rho0: float,
    stiffness: float,
    kind: int,
    near: wp.array(dtype=wp.int32),
    rho: wp.array(dtype=float),
    p: wp.array(dtype=float),
    p_over_rho2: wp.array(dtype=float),
):
    """``rho_i += sum_b psi_b W(x_i - x_b)`` (Akinci 2012 eq. 6), then the Tait pressure again.
    Particles with ``near[i] == 0`` (no boundary particle within reach, :func:`boundary_near`)
    are skipped: their sum is 0 and density_pressure_list's values stand."""
    i = wp.hash_grid_point_id(order, wp.tid() + wp.max(first, 0))  # cell order: see ORDER
    if i < 0:
        return
    if alive[i] == 0 or near[i] == 0:
        return
    s = rho[i] + boundary_density_sum(grid, xb, psi, x[i], h, kind)
    rho[i] = s
    r = s / rho0
    r2 = r * r
    pi = wp.max(stiffness * (r2 * r2 * r2 * r - 1.0), 0.0)
    p[i] = pi
    p_over_rho2[i] = pi / (s * s)


@wp.kernel
def boundary_pressure(
    first: int,
    order: wp.uint64,
    grid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    vb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    rho: wp.array(dtype=float),
    p_over_rho2: wp.array(dtype=float),
    h: float,
    nu_b: wp.array(dtype=float),
    friction: wp.bool,
    kind: int,
    near: wp.array(dtype=wp.int32),
    f: wp.array(dtype=wp.vec3),
):
    """Akinci 2012's boundary forces on fluid particle i (SPlisHSPlasH's
    ``computePressureAccels`` and ``ViscosityStandard``):

    - pressure (eq. 10, the fluid's own pressure mirrored onto the wall):
      ``f_i -= m_i sum_b psi_b (p_i / rho_i^2) grad W_ib``;
    - friction: ``f_i += m_i 10 nu_b sum_b (psi_b / rho_i) (v_ib . x_ib) / (|x_ib|^2 + 0.01 h^2) grad W_ib``
      with ``v_ib = v_i - v_b`` (nu_b kinematic, m^2/s, per boundary particle; 10 = 2 (dim + 2));
      ``friction`` false skips it.

    Particles with ``near[i] == 0`` (:func:`boundary_near`) have no boundary term and are skipped.
    """
    i = wp.hash_grid_point_id(order, wp.tid() + wp.max(first, 0))  # cell order: see ORDER
    if i < 0:
        return
    if alive[i] == 0 or near[i] == 0:
        return
    xi = x[i]
    vi = v[i]
    pi = p_over_rho2[i]
    inv_rho = 1.0 / rho[i]
    h2 = h * h
    acc = wp.vec3(0.0)
    q = wp.hash_grid_query(grid, xi, h)
    b = int(0)
    while wp.hash_grid_query_next(q, b):
        d = xi - xb[b]
        r2 = wp.length_sq(d)
        if r2 < h2:
            g = kernel_grad(d, wp.sqrt(r2), h, kind)
            coef = -psi[b] * pi
            if friction:
                coef += 10.0 * nu_b[b] * psi[b] * inv_rho * wp.dot(vi - vb[b], d) / (r2 + 0.01 * h2)
            acc = acc + coef * g
    f[i] = f[i] + mass[i] * acc


@wp.kernel
def boundary_near(
    first: int,
    order: wp.uint64,
    grid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    radius: float,
    near: wp.array(dtype=wp.int32),
):
    """``near[i] = 1`` when a boundary particle lies within ``radius`` of x_i, else 0.

    Built with the Verlet list at ``radius = h + skin``: while no particle has moved half
    the skin (the list's own rebuild test) and the boundary stands still, a particle with
    ``near[i] == 0`` has no boundary particle within h, so the boundary passes skip its
    grid query (which would add nothing: the same sums, the same bits)."""
    i = wp.hash_grid_point_id(order, wp.tid() + wp.max(first, 0))  # cell order: see ORDER
    if i < 0:
        return
    hit = int(0)
    if alive[i] != 0:
        xi = x[i]
        r2 = radius * radius
        q = wp.hash_grid_query(grid, xi, radius)
        b = int(0)
        while wp.hash_grid_query_next(q, b):
            if wp.length_sq(xi - xb[b]) < r2:
                hit = 1
                break
    near[i] = hit


@wp.kernel
def xsph_velocity(
    first: int,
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
    kind: int,
    v_out: wp.array(dtype=wp.vec3),
):
    """``v_i + eps sum_j 2 m_j / (rho_i + rho_j) (v_j - v_i) W_poly6(x_ij)`` into ``v_out``
    (Monaghan 1989's XSPH): neighbours move more alike, and since the pair terms are
    antisymmetric once weighted by m_i, momentum is unchanged. Pinned and dead
    particles keep their velocity."""
    i = wp.tid() + wp.max(first, 0)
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
            acc += (2.0 * mass[j] / (rhoi + rho[j]) * kernel_w(r2, h, kind)) * (v[j] - vi)
        c += 1
    v_out[i] = vi + eps * acc


@wp.kernel
def count_live(alive: wp.array(dtype=wp.int32), live: wp.array(dtype=wp.int32)):
    """``live[0] += 1`` per live particle (zero ``live`` first): the pressure solvers'
    average error divides by it on the device. CUDA only (a true atomic there); on the
    CPU :func:`converge` counts the live particles itself."""
    i = wp.tid()
    if alive[i] != 0:
        wp.atomic_add(live, 0, 1)


@wp.kernel
def converge(
    err_sum: wp.array(dtype=float),
    it: int,
    live: wp.array(dtype=wp.int32),
    err: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    serial: int,
    scale: float,
    tolerance: float,
    min_iterations: int,
    count_last: int,
    done: wp.array(dtype=wp.int32),
    report: wp.array(dtype=float),
):
    """After pass ``it`` of an iterative pressure solve (one thread): the average error
    ``sum * scale / live`` goes to ``report[1]`` and the passes made to
    ``report[0]`` (without the converging pass when ``count_last`` is 0: DFSPH's
    last pass only measures); ``done[0] = 1`` once ``it + 1 >= min_iterations``
    (``it >= min_iterations`` when ``count_last`` is 0) and the error is at most
    ``tolerance``. Later passes see ``done`` and return at once, so a fixed
    number of launches (graph-capturable) runs only the passes needed.

    The sum: with ``serial`` (the CPU) this thread adds the pass's per-particle errors
    ``err[i]`` of the live particles in index order and counts them (the pass kernels
    run split over host threads, where a shared ``wp.atomic_add`` would lose updates;
    the serial sum costs about 1 ns a particle against the pass's 0.3-1 us, and adds in
    the order the single-threaded atomic did, so the sum is the same bits); else (CUDA)
    ``err_sum[it]`` and ``live[0]``, which the pass and :func:`count_live` built with
    true atomics."""
    if done[0] != 0:
        return
    total = float(0.0)
    nlive = int(0)
    if serial != 0:
        for i in range(err.shape[0]):
            if alive[i] != 0:
                total += err[i]
                nlive += 1
    else:
        total = err_sum[it]
        nlive = live[0]
    e = total * scale / float(wp.max(nlive, 1))
    report[0] = float(it + 1)
    report[1] = e
    if it + count_last >= min_iterations and e <= tolerance:
        done[0] = 1
        report[0] = float(it + count_last)


@wp.kernel
def max_displacement_blocks(
    first: int,
    block: int,
    x: wp.array(dtype=wp.vec3),
    x_ref: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    per: Periodic,
    valid: wp.array(dtype=wp.int32),
    out: wp.array(dtype=float),
):
    """``out[t]``: the largest distance a live particle of block t (particles
    ``t block .. (t + 1) block``) moved since the Verlet list was built (1e30 when none
    was built: ``valid[0] == 0``). The host takes the max over blocks; a max is exact in
    any order, and each thread writes only its block's slot, so the blocks run split over
    host threads (``kernels.neighbors.max_displacement``, one ``wp.atomic_max`` slot, is
    the CUDA path)."""
    t = wp.tid() + wp.max(first, 0)
    m = float(0.0)
    if valid[0] == 0:
        m = 1.0e30
    else:
        i = t * block
        end = wp.min(i + block, x.shape[0])
        while i < end:
            if alive[i] != 0:
                m = wp.max(m, wp.length(min_image(x[i] - x_ref[i], per)))
            i += 1
    out[t] = m
