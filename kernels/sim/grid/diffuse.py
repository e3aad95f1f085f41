"""Implicit (backward Euler) viscosity and scalar diffusion on the MAC grid:
``(I - nu dt L) u^{n+1} = u^n``, unconditionally stable (Stam 1999), solved by
Warp's CG through these matrix-free operators.

Velocity rows: a face touching a solid is fixed (identity row); a neighbour face
that is fixed is a Dirichlet value moved to the right-hand side; a neighbour
beyond a no-slip wall is the ghost ``2 u_wall - u`` (the wall half a cell away),
beyond a free-slip wall or an open side the mirror ``u`` (zero normal gradient).
With ``obstacle_slip = 1`` tangential neighbours inside obstacles are mirrored too.
A no-slip obstacle's Dirichlet value sits on its cell's face row, i.e. the wall is
placed at the obstacle cell's centre (first order, half a cell inside); domain
walls use the ghost at the true half-cell position (second order).
"""

import warp as wp

from .mac import NO_SLIP, cell_kind, face_fixed, flatten, unflatten

wp.set_module_options({"enable_backward": False})


@wp.func
def velocity_row(
    x: wp.array(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    wall_vel: wp.array(dtype=wp.vec3),
    t: int,
    n: wp.vec3i,
    axis: int,
    dim: int,
    s: float,
    obstacle_slip: int,
    rhs: int,
):
    """Row ``t`` of the ``axis`` face system: ``(A x)[t]``, or with ``rhs`` its boundary terms
    (the known values times their coefficients, read from ``x``)."""
    nf = n
    nf[axis] = n[axis] + 1
    f = unflatten(t, nf)
    if face_fixed(kind, bc, axis, f, n) != 0:
        if rhs != 0:
            return x[t]
        return x[t]
    diag = float(1.0)
    off = float(0.0)
    known = float(0.0)
    for ax in range(dim):
        for sg in range(2):
            g = f
            g[ax] = f[ax] + 2 * sg - 1
            if g[ax] < 0 or g[ax] >= nf[ax]:
                side = 2 * ax + sg
                if ax != axis and bc[side] == NO_SLIP:
                    diag += 2.0 * s
                    known += 2.0 * s * wall_vel[side][axis]
            elif face_fixed(kind, bc, axis, g, n) != 0:
                if ax == axis or obstacle_slip == NO_SLIP:
                    diag += s
                    known += s * x[flatten(g, nf)]
            else:
                diag += s
                off += s * x[flatten(g, nf)]
    if rhs != 0:
        return x[t] + known
    return diag * x[t] - off


@wp.kernel
def velocity_matvec(
    x: wp.array(dtype=float),
    y: wp.array(dtype=float),
    z: wp.array(dtype=float),
    alpha: float,
    beta: float,
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    wall_vel: wp.array(dtype=wp.vec3),
    n: wp.vec3i,
    axis: int,
    dim: int,
    s: float,
    obstacle_slip: int,
):
    """``z = alpha A x + beta y`` for ``A = I - nu dt L`` on the ``axis`` faces (``s = nu dt / dx^2``)."""
    t = wp.tid()
    ax = velocity_row(x, kind, bc, wall_vel, t, n, axis, dim, s, obstacle_slip, 0)
    if beta == 0.0:
        z[t] = alpha * ax
    else:
        z[t] = alpha * ax + beta * y[t]


@wp.kernel
def velocity_rhs(
    x: wp.array(dtype=float),
    b: wp.array(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    wall_vel: wp.array(dtype=wp.vec3),
    n: wp.vec3i,
    axis: int,
    dim: int,
    s: float,
    obstacle_slip: int,
):
    """``b = u^n + known boundary terms`` for the implicit viscosity solve."""
    t = wp.tid()
    b[t] = velocity_row(x, kind, bc, wall_vel, t, n, axis, dim, s, obstacle_slip, 1)


@wp.kernel
def scalar_matvec(
    x: wp.array(dtype=float),
    y: wp.array(dtype=float),
    z: wp.array(dtype=float),
    alpha: float,
    beta: float,
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
    s: float,
):
    """``z = alpha (I - kappa dt L) x + beta y`` for a cell scalar, zero flux at solids and walls
    (``s = kappa dt / dx^2``); solid cells are identity rows."""
    t = wp.tid()
    c = unflatten(t, n)
    ax = x[t]
    if cell_kind(kind, bc, c, n) == 0:
        acc = float(0.0)
        for a in range(dim):
            for sg in range(2):
                nb = c
                nb[a] = c[a] + 2 * sg - 1
                nk = cell_kind(kind, bc, nb, n)
                if nk == 0:
                    acc += s * (x[t] - x[flatten(nb, n)])
                elif nk == 2:
                    acc += s * x[t]
        ax = x[t] + acc
    if beta == 0.0:
        z[t] = alpha * ax
    else:
        z[t] = alpha * ax + beta * y[t]
