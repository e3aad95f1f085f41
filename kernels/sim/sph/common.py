"""SPH smoothing kernels (Müller, Charypar & Gross 2003), periodic images and the shared
neighbour sums, normalised in 3D.

With support radius h and r = |x_i - x_j| <= h:

- poly6, for density (Müller 2003 eq. 20): ``W = 315 / (64 pi h^9) (h^2 - r^2)^3``
- spiky gradient, for pressure (eq. 21): ``grad W = -45 / (pi h^6) (h - r)^2 r_hat``
  (of ``W = 15 / (pi h^6) (h - r)^3``)
- viscosity Laplacian (eq. 22): ``lap W = 45 / (pi h^6) (h - r)``
  (of ``W = 15 / (2 pi h^3) (-r^3 / (2 h^3) + r^2 / h^2 + h / (2 r) - 1)``)

and the kernels SPlisHSPlasH uses (Koschier et al. 2019, "Smoothed Particle
Hydrodynamics Techniques for the Physics Based Simulation of Fluids and Solids",
sec. 2; SPlisHSPlasH's ``SPHKernels.h``), with ``q = r / h``:

- cubic spline (its default): ``W = 8 / (pi h^3) (6 q^3 - 6 q^2 + 1)`` for q <= 1/2,
  ``16 / (pi h^3) (1 - q)^3`` for 1/2 < q <= 1
- Wendland C2: ``W = 21 / (2 pi h^3) (1 - q)^4 (1 + 4 q)``

A fluid picks its kernel pair by ``kind``: :data:`MULLER` (0: poly6 for W, spiky
for grad W), :data:`CUBIC` (1) or :data:`WENDLAND` (2), where W and grad W are the
same kernel's (Akinci 2012's boundary force needs a gradient that keeps pushing
close in, which all three have; poly6's own gradient does not).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

PI = 3.141592653589793
MULLER = wp.constant(0)
CUBIC = wp.constant(1)
WENDLAND = wp.constant(2)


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
def cubic(r2: float, h: float):
    """The cubic spline (SPlisHSPlasH's CubicKernel) at squared distance r2 (1/m^3)."""
    r = wp.sqrt(r2)
    q = r / h
    if q >= 1.0:
        return 0.0
    k = 8.0 / (PI * h * h * h)
    if q <= 0.5:
        return k * (6.0 * q * q * q - 6.0 * q * q + 1.0)
    a = 1.0 - q
    return 2.0 * k * a * a * a


@wp.func
def cubic_grad(d: wp.vec3, r: float, h: float):
    """Gradient of :func:`cubic` w.r.t. x_i for ``d = x_i - x_j`` (1/m^4)."""
    q = r / h
    if q >= 1.0 or r <= 1.0e-12:
        return wp.vec3(0.0)
    l = 48.0 / (PI * h * h * h)
    g = float(0.0)
    if q <= 0.5:
        g = l * q * (3.0 * q - 2.0)
    else:
        a = 1.0 - q
        g = -l * a * a
    return (g / (r * h)) * d


@wp.func
def wendland(r2: float, h: float):
    """Wendland C2 in 3D (1/m^3)."""
    q = wp.sqrt(r2) / h
    if q >= 1.0:
        return 0.0
    a = 1.0 - q
    return 21.0 / (2.0 * PI * h * h * h) * a * a * a * a * (1.0 + 4.0 * q)


@wp.func
def wendland_grad(d: wp.vec3, r: float, h: float):
    """Gradient of :func:`wendland` w.r.t. x_i: ``-210 / (pi h^4) q (1 - q)^3 r_hat``."""
    q = r / h
    if q >= 1.0 or r <= 1.0e-12:
        return wp.vec3(0.0)
    a = 1.0 - q
    return (-210.0 / (PI * h * h * h * h) * q * a * a * a / r) * d


@wp.func
def kernel_w(r2: float, h: float, kind: int):
    """The density kernel W of ``kind`` (poly6, cubic spline or Wendland C2)."""
    if kind == CUBIC:
        return cubic(r2, h)
    if kind == WENDLAND:
        return wendland(r2, h)
    return poly6(r2, h)


@wp.func
def kernel_grad(d: wp.vec3, r: float, h: float, kind: int):
    """The pressure kernel's gradient of ``kind`` (spiky, cubic spline or Wendland C2)."""
    if kind == CUBIC:
        return cubic_grad(d, r, h)
    if kind == WENDLAND:
        return wendland_grad(d, r, h)
    return spiky_grad(d, r, h)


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
    return d - wp.cw_mul(
        per.size, wp.vec3(wp.round(d[0] * per.inv[0]), wp.round(d[1] * per.inv[1]), wp.round(d[2] * per.inv[2]))
    )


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


@wp.kernel
def kernel_samples(
    r: wp.array(dtype=float), h: float, w: wp.array(dtype=float), g: wp.array(dtype=float), lap: wp.array(dtype=float)
):
    """poly6, the radial component of the spiky gradient, and the viscosity Laplacian at distances r."""
    i = wp.tid()
    w[i] = poly6(r[i] * r[i], h)
    d = wp.vec3(r[i], 0.0, 0.0)
    g[i] = spiky_grad(d, r[i], h)[0]
    lap[i] = visc_lap(r[i], h)


@wp.kernel
def kernel_pair_samples(
    p: wp.array(dtype=wp.vec3), h: float, kind: int, w: wp.array(dtype=float), g: wp.array(dtype=wp.vec3)
):
    """W and grad W of ``kind`` at the offsets p (for tests: normalisation, finite differences)."""
    i = wp.tid()
    w[i] = kernel_w(wp.length_sq(p[i]), h, kind)
    g[i] = kernel_grad(p[i], wp.length(p[i]), h, kind)


@wp.func
def density_sum(
    i: int,
    xi: wp.vec3,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    h: float,
    per: Periodic,
    kind: int,
):
    """``sum_j m_j W(x_i - x_j)`` over i's Verlet list with the self term (Müller 2003
    eq. 3): the one density sum every solver uses, at the positions ``x``."""
    h2 = h * h
    s = mass[i] * kernel_w(0.0, h, kind)
    c = int(0)
    c_end = count[i]
    while c < c_end:
        j = nbr[i, c]
        r2 = wp.length_sq(min_image(xi - x[j], per))
        if r2 < h2:
            s += mass[j] * kernel_w(r2, h, kind)
        c += 1
    return s


@wp.func
def boundary_density_sum(
    bgrid: wp.uint64, xb: wp.array(dtype=wp.vec3), psi: wp.array(dtype=float), xi: wp.vec3, h: float, kind: int
):
    """``sum_b psi_b W(x_i - x_b)`` over boundary particles (Akinci 2012 eq. 6)."""
    s = float(0.0)
    q = wp.hash_grid_query(bgrid, xi, h)
    b = int(0)
    while wp.hash_grid_query_next(q, b):
        s += psi[b] * kernel_w(wp.length_sq(xi - xb[b]), h, kind)
    return s
