"""Pressure projection on the MAC grid (Chorin 1968; Bridson ch. 4): the
divergence right-hand side, the matrix-free Poisson operator and Jacobi
preconditioner for Warp's CG, the pressure-gradient update, and the solid-face
boundary pass.

Unknown ``phi = p dt / rho`` (m^2/s) per cell; the system is
``(n_open phi_c - sum_fluid phi_n) / dx^2 = -div u*`` with Neumann rows at
solid faces and ``phi = 0`` beyond open sides; solid cells carry identity rows.
"""

import warp as wp

from .mac import AIR, FLUID, cell_kind, classify, face_fixed, face_fixed_value, flatten, unflatten

wp.set_module_options({"enable_backward": False})


@wp.func
def cell_divergence(
    u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float), c: wp.vec3i, dim: int
):
    """``sum_a (u_a[c + e_a] - u_a[c])`` (times 1/dx for the divergence in 1/s)."""
    i = c[0]
    j = c[1]
    k = c[2]
    d = u[i + 1, j, k] - u[i, j, k] + v[i, j + 1, k] - v[i, j, k]
    if dim == 3:
        d += w[i, j, k + 1] - w[i, j, k]
    return d


@wp.kernel
def fill_kinds(
    solid: wp.array3d(dtype=wp.int32), bc: wp.array(dtype=wp.int32), n: wp.vec3i, kind: wp.array3d(dtype=wp.int32)
):
    """``kind[c + 1]`` = FLUID / SOLID / AIR for every cell and the ghost layer around the grid."""
    i, j, k = wp.tid()
    kind[i, j, k] = classify(solid, bc, wp.vec3i(i - 1, j - 1, k - 1), n)


@wp.kernel
def classify_cells(
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
    flags: wp.array(dtype=wp.int32),
    diag: wp.array(dtype=float),
):
    """Per cell, once per solve: bit ``2 a + s`` set when neighbour ``c +- e_a`` is fluid, bit 6 when
    the cell itself is a fluid row; ``diag`` = its count of non-solid neighbours (1 for identity rows)."""
    t = wp.tid()
    c = unflatten(t, n)
    bits = int(0)
    d = float(0.0)
    if cell_kind(kind, bc, c, n) == FLUID:
        for ax in range(dim):
            for s in range(2):
                nb = c
                nb[ax] = c[ax] + 2 * s - 1
                nk = cell_kind(kind, bc, nb, n)
                if nk == FLUID:
                    d += 1.0
                    bits = bits | (1 << (2 * ax + s))
                elif nk == AIR:
                    d += 1.0
        if d > 0.0:
            bits = bits | 64
    if d == 0.0:
        d = 1.0
    flags[t] = bits
    diag[t] = d


@wp.kernel
def poisson_matvec(
    x: wp.array(dtype=float),
    y: wp.array(dtype=float),
    z: wp.array(dtype=float),
    alpha: float,
    beta: float,
    flags: wp.array(dtype=wp.int32),
    diag: wp.array(dtype=float),
    n: wp.vec3i,
    inv_dx2: float,
):
    """``z = alpha A x + beta y`` for the pressure Poisson operator A (1/m^2; identity rows off the fluid)."""
    t = wp.tid()
    f = flags[t]
    ax = x[t] * inv_dx2
    if f & 64:
        sx = n[1] * n[2]
        sy = n[2]
        off = float(0.0)
        if f & 1:
            off += x[t - sx]
        if f & 2:
            off += x[t + sx]
        if f & 4:
            off += x[t - sy]
        if f & 8:
            off += x[t + sy]
        if f & 16:
            off += x[t - 1]
        if f & 32:
            off += x[t + 1]
        ax = (diag[t] * x[t] - off) * inv_dx2
    if beta == 0.0:
        z[t] = alpha * ax
    else:
        z[t] = alpha * ax + beta * y[t]


@wp.kernel
def poisson_jacobi(
    x: wp.array(dtype=float),
    y: wp.array(dtype=float),
    z: wp.array(dtype=float),
    alpha: float,
    beta: float,
    diag: wp.array(dtype=float),
    dx2: float,
):
    """``z = alpha D^-1 x + beta y``: the Jacobi (diagonal) preconditioner of the Poisson operator."""
    t = wp.tid()
    mx = alpha * x[t] * dx2 / diag[t]
    if beta == 0.0:
        z[t] = mx
    else:
        z[t] = mx + beta * y[t]


@wp.kernel
def divergence_rhs(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
    inv_dx: float,
    b: wp.array(dtype=float),
    total: wp.array(dtype=float),
):
    """``b = -div u`` (1/s) on fluid cells, 0 elsewhere; ``total += (sum b, fluid count)``."""
    t = wp.tid()
    c = unflatten(t, n)
    if cell_kind(kind, bc, c, n) == FLUID:
        d = -cell_divergence(u, v, w, c, dim) * inv_dx
        b[t] = d
        wp.atomic_add(total, 0, d)
        wp.atomic_add(total, 1, 1.0)
    else:
        b[t] = 0.0


@wp.kernel
def remove_mean(
    b: wp.array(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    total: wp.array(dtype=float),
):
    """Make a closed domain's Neumann problem consistent: subtract the mean of ``b`` over fluid cells."""
    t = wp.tid()
    if cell_kind(kind, bc, unflatten(t, n), n) == FLUID and total[1] > 0.0:
        b[t] = b[t] - total[0] / total[1]


@wp.func
def phi_at(
    phi: wp.array(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    c: wp.vec3i,
    n: wp.vec3i,
):
    if cell_kind(kind, bc, c, n) == FLUID:
        return phi[flatten(c, n)]
    return 0.0


@wp.func
def subtract_face(
    vel: wp.array3d(dtype=float),
    phi: wp.array(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    axis: int,
    f: wp.vec3i,
    n: wp.vec3i,
    inv_dx: float,
):
    if f[0] < vel.shape[0] and f[1] < vel.shape[1] and f[2] < vel.shape[2]:
        if face_fixed(kind, bc, axis, f, n) == 0:
            lo = f
            lo[axis] = f[axis] - 1
            g = (phi_at(phi, kind, bc, f, n) - phi_at(phi, kind, bc, lo, n)) * inv_dx
            vel[f[0], f[1], f[2]] = vel[f[0], f[1], f[2]] - g


@wp.kernel
def subtract_gradient(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    phi: wp.array(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
    inv_dx: float,
):
    """``u -= grad phi`` on every free face (launched over ``n + 1``)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    subtract_face(u, phi, kind, bc, 0, f, n, inv_dx)
    subtract_face(v, phi, kind, bc, 1, f, n, inv_dx)
    if dim == 3:
        subtract_face(w, phi, kind, bc, 2, f, n, inv_dx)


@wp.func
def fix_face(
    vel: wp.array3d(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    solid_vel: wp.array3d(dtype=wp.vec3),
    wall_vel: wp.array(dtype=wp.vec3),
    bc: wp.array(dtype=wp.int32),
    axis: int,
    f: wp.vec3i,
    n: wp.vec3i,
):
    if f[0] < vel.shape[0] and f[1] < vel.shape[1] and f[2] < vel.shape[2]:
        if face_fixed(kind, bc, axis, f, n) != 0:
            vel[f[0], f[1], f[2]] = face_fixed_value(kind, solid_vel, wall_vel, bc, axis, f, n)


@wp.kernel
def enforce_solid_faces(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    solid_vel: wp.array3d(dtype=wp.vec3),
    wall_vel: wp.array(dtype=wp.vec3),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
):
    """Set every face touching a solid to the solid's normal velocity (launched over ``n + 1``)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    fix_face(u, kind, solid_vel, wall_vel, bc, 0, f, n)
    fix_face(v, kind, solid_vel, wall_vel, bc, 1, f, n)
    if dim == 3:
        fix_face(w, kind, solid_vel, wall_vel, bc, 2, f, n)


@wp.kernel
def max_divergence(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
    inv_dx: float,
    out: wp.array(dtype=float),
):
    """``out[0] = max |div u|`` (1/s) over fluid cells."""
    i, j, k = wp.tid()
    c = wp.vec3i(i, j, k)
    if cell_kind(kind, bc, c, n) == FLUID:
        wp.atomic_max(out, 0, wp.abs(cell_divergence(u, v, w, c, dim)) * inv_dx)
