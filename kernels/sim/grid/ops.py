"""Finite-difference operators on cell-centred grids (CSE169 review, "Fluid
dynamics": central first derivatives ``(s[i+1] - s[i-1]) / 2 dx`` and the
Laplacian ``(s[i+1] - 2 s[i] + s[i-1]) / dx^2``), plus the MAC (staggered)
divergence and gradient the projection uses.

Boundaries are explicit: at the first and last cell the derivatives switch to
the second-order one-sided stencils ``(-3 s0 + 4 s1 - s2) / 2 dx`` and
``(2 s0 - 5 s1 + 4 s2 - s3) / dx^2`` (Fornberg 1988), so every operator is
second order up to the boundary. Each 1D stencil depends only on its own axis
index, so the difference operators commute and ``div curl = 0``,
``curl grad = 0`` hold to round-off.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def at(s: wp.array3d(dtype=float), c: wp.vec3i, ax: int, o: int):
    q = c
    q[ax] = c[ax] + o
    return s[q[0], q[1], q[2]]


@wp.func
def d1(s: wp.array3d(dtype=float), c: wp.vec3i, ax: int, inv_dx: float):
    """First derivative along ``ax`` at cell ``c`` (0 along an axis of one cell)."""
    m = s.shape[ax]
    i = c[ax]
    if m < 3:
        return 0.0
    if i == 0:
        return (-3.0 * at(s, c, ax, 0) + 4.0 * at(s, c, ax, 1) - at(s, c, ax, 2)) * 0.5 * inv_dx
    if i == m - 1:
        return (3.0 * at(s, c, ax, 0) - 4.0 * at(s, c, ax, -1) + at(s, c, ax, -2)) * 0.5 * inv_dx
    return (at(s, c, ax, 1) - at(s, c, ax, -1)) * 0.5 * inv_dx


@wp.func
def d2(s: wp.array3d(dtype=float), c: wp.vec3i, ax: int, inv_dx2: float):
    """Second derivative along ``ax`` at cell ``c``."""
    m = s.shape[ax]
    i = c[ax]
    if m < 4:
        return 0.0
    if i == 0:
        return (2.0 * at(s, c, ax, 0) - 5.0 * at(s, c, ax, 1) + 4.0 * at(s, c, ax, 2) - at(s, c, ax, 3)) * inv_dx2
    if i == m - 1:
        return (2.0 * at(s, c, ax, 0) - 5.0 * at(s, c, ax, -1) + 4.0 * at(s, c, ax, -2) - at(s, c, ax, -3)) * inv_dx2
    return (at(s, c, ax, 1) - 2.0 * at(s, c, ax, 0) + at(s, c, ax, -1)) * inv_dx2


@wp.kernel
def gradient(
    s: wp.array3d(dtype=float),
    inv_dx: float,
    out_x: wp.array3d(dtype=float),
    out_y: wp.array3d(dtype=float),
    out_z: wp.array3d(dtype=float),
):
    """``grad s`` at cell centres (components in three arrays)."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    out_x[i, j, k] = d1(s, c, 0, inv_dx)
    out_y[i, j, k] = d1(s, c, 1, inv_dx)
    out_z[i, j, k] = d1(s, c, 2, inv_dx)


@wp.kernel
def divergence(
    vx: wp.array3d(dtype=float),
    vy: wp.array3d(dtype=float),
    vz: wp.array3d(dtype=float),
    inv_dx: float,
    out: wp.array3d(dtype=float),
):
    """``div v`` of a cell-centred vector field."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    out[i, j, k] = d1(vx, c, 0, inv_dx) + d1(vy, c, 1, inv_dx) + d1(vz, c, 2, inv_dx)


@wp.kernel
def curl(
    vx: wp.array3d(dtype=float),
    vy: wp.array3d(dtype=float),
    vz: wp.array3d(dtype=float),
    inv_dx: float,
    out_x: wp.array3d(dtype=float),
    out_y: wp.array3d(dtype=float),
    out_z: wp.array3d(dtype=float),
):
    """``curl v`` of a cell-centred vector field."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    out_x[i, j, k] = d1(vz, c, 1, inv_dx) - d1(vy, c, 2, inv_dx)
    out_y[i, j, k] = d1(vx, c, 2, inv_dx) - d1(vz, c, 0, inv_dx)
    out_z[i, j, k] = d1(vy, c, 0, inv_dx) - d1(vx, c, 1, inv_dx)


@wp.kernel
def laplacian(s: wp.array3d(dtype=float), inv_dx2: float, out: wp.array3d(dtype=float)):
    """``lap s`` at cell centres."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    out[i, j, k] = d2(s, c, 0, inv_dx2) + d2(s, c, 1, inv_dx2) + d2(s, c, 2, inv_dx2)


@wp.kernel
def mac_divergence(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    inv_dx: float,
    out: wp.array3d(dtype=float),
):
    """``div`` of a MAC field at cell centres: one-cell central differences of the face values."""
    i, j, k = wp.tid()
    d = u[i + 1, j, k] - u[i, j, k] + v[i, j + 1, k] - v[i, j, k]
    if w.shape[2] > 1:
        d += w[i, j, k + 1] - w[i, j, k]
    out[i, j, k] = d * inv_dx


@wp.kernel
def mac_gradient_x(s: wp.array3d(dtype=float), inv_dx: float, out: wp.array3d(dtype=float)):
    """``ds/dx`` on the interior x faces (launched over ``(nx - 1, ny, nz)``; face ``i + 1``)."""
    i, j, k = wp.tid()
    out[i + 1, j, k] = (s[i + 1, j, k] - s[i, j, k]) * inv_dx
