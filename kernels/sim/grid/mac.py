"""Shared device functions of the MAC (staggered) grid fluid: cell kinds, face
classification and trilinear sampling.

Index space: cell ``(i, j, k)`` has its centre at ``(i + 1/2, j + 1/2, k + 1/2)``
cells from the grid origin; the x-velocity ``u[i, j, k]`` sits on the face
between cells ``i - 1`` and ``i`` (at ``(i, j + 1/2, k + 1/2)``), likewise ``v``
and ``w`` (Harlow & Welch 1965; Bridson, *Fluid Simulation for Computer
Graphics*, ch. 2). Domain sides are ``0: -x, 1: +x, 2: -y, 3: +y, 4: -z, 5: +z``
with a boundary code each: ``0`` no-slip wall, ``1`` free-slip wall, ``2`` open.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

FLUID = wp.constant(0)
SOLID = wp.constant(1)
AIR = wp.constant(2)
NO_SLIP = wp.constant(0)
FREE_SLIP = wp.constant(1)
OPEN = wp.constant(2)


@wp.func
def unflatten(t: int, n: wp.vec3i):
    k = t % n[2]
    r = t // n[2]
    return wp.vec3i(r // n[1], r % n[1], k)


@wp.func
def flatten(c: wp.vec3i, n: wp.vec3i):
    return (c[0] * n[1] + c[1]) * n[2] + c[2]


@wp.func
def classify(solid: wp.array3d(dtype=wp.int32), bc: wp.array(dtype=wp.int32), c: wp.vec3i, n: wp.vec3i):
    """FLUID, SOLID (an obstacle cell or beyond a wall) or AIR (beyond an open side) for cell ``c``
    (which may lie one cell outside the grid) from the obstacle mask and the side codes."""
    for ax in range(3):
        side = -1
        if c[ax] < 0:
            side = 2 * ax
        if c[ax] >= n[ax]:
            side = 2 * ax + 1
        if side >= 0:
            if bc[side] == OPEN:
                return AIR
            return SOLID
    if solid[c[0], c[1], c[2]] != 0:
        return SOLID
    return FLUID


@wp.func
def cell_kind(kind: wp.array3d(dtype=wp.int32), bc: wp.array(dtype=wp.int32), c: wp.vec3i, n: wp.vec3i):
    """The kind of cell ``c`` from the ghosted ``kind`` grid (``[nx + 2, ny + 2, nz + 2]``, cell
    ``c`` at ``c + 1``) that :func:`classify` filled once per step: one load."""
    return kind[c[0] + 1, c[1] + 1, c[2] + 1]


@wp.func
def solid_velocity(solid_vel: wp.array3d(dtype=wp.vec3), wall_vel: wp.array(dtype=wp.vec3), c: wp.vec3i, n: wp.vec3i):
    """Velocity (m/s) of the solid in cell ``c``: an obstacle cell's, or a wall's beyond the domain."""
    for ax in range(3):
        if c[ax] < 0:
            return wall_vel[2 * ax]
        if c[ax] >= n[ax]:
            return wall_vel[2 * ax + 1]
    return solid_vel[c[0], c[1], c[2]]


@wp.func
def face_cells(axis: int, f: wp.vec3i):
    lo = f
    lo[axis] = f[axis] - 1
    return lo


@wp.func
def face_fixed(kind: wp.array3d(dtype=wp.int32), bc: wp.array(dtype=wp.int32), axis: int, f: wp.vec3i, n: wp.vec3i):
    """1 when the ``axis`` face ``f`` touches a solid cell (its normal velocity is the solid's)."""
    lo = face_cells(axis, f)
    if cell_kind(kind, bc, lo, n) == SOLID or cell_kind(kind, bc, f, n) == SOLID:
        return 1
    return 0


@wp.func
def face_fixed_value(
    kind: wp.array3d(dtype=wp.int32),
    solid_vel: wp.array3d(dtype=wp.vec3),
    wall_vel: wp.array(dtype=wp.vec3),
    bc: wp.array(dtype=wp.int32),
    axis: int,
    f: wp.vec3i,
    n: wp.vec3i,
):
    lo = face_cells(axis, f)
    if cell_kind(kind, bc, lo, n) == SOLID:
        return solid_velocity(solid_vel, wall_vel, lo, n)[axis]
    return solid_velocity(solid_vel, wall_vel, f, n)[axis]


@wp.func
def sample(field: wp.array3d(dtype=float), q: wp.vec3):
    """Trilinear sample at continuous index ``q`` (node ``(i, j, k)`` at ``q = (i, j, k)``), clamped."""
    s = wp.vec3i(field.shape[0], field.shape[1], field.shape[2])
    i0 = wp.vec3i()
    i1 = wp.vec3i()
    fr = wp.vec3()
    for a in range(3):
        g = wp.clamp(q[a], 0.0, float(s[a] - 1))
        b = wp.min(int(wp.floor(g)), wp.max(s[a] - 2, 0))
        i0[a] = b
        i1[a] = wp.min(b + 1, s[a] - 1)
        fr[a] = g - float(b)
    if s[2] == 1:  # a 2D grid: bilinear, half the loads
        b0 = wp.lerp(field[i0[0], i0[1], 0], field[i1[0], i0[1], 0], fr[0])
        b1 = wp.lerp(field[i0[0], i1[1], 0], field[i1[0], i1[1], 0], fr[0])
        return wp.lerp(b0, b1, fr[1])
    c00 = wp.lerp(field[i0[0], i0[1], i0[2]], field[i1[0], i0[1], i0[2]], fr[0])
    c10 = wp.lerp(field[i0[0], i1[1], i0[2]], field[i1[0], i1[1], i0[2]], fr[0])
    c01 = wp.lerp(field[i0[0], i0[1], i1[2]], field[i1[0], i0[1], i1[2]], fr[0])
    c11 = wp.lerp(field[i0[0], i1[1], i1[2]], field[i1[0], i1[1], i1[2]], fr[0])
    return wp.lerp(wp.lerp(c00, c10, fr[1]), wp.lerp(c01, c11, fr[1]), fr[2])


@wp.func
def sample_range(field: wp.array3d(dtype=float), q: wp.vec3):
    """Min and max of the (up to) 8 nodes :func:`sample` blends at ``q`` (MacCormack's clamp)."""
    s = wp.vec3i(field.shape[0], field.shape[1], field.shape[2])
    i0 = wp.vec3i()
    i1 = wp.vec3i()
    for a in range(3):
        g = wp.clamp(q[a], 0.0, float(s[a] - 1))
        b = wp.min(int(wp.floor(g)), wp.max(s[a] - 2, 0))
        i0[a] = b
        i1[a] = wp.min(b + 1, s[a] - 1)
    lo = field[i0[0], i0[1], i0[2]]
    hi = lo
    corners = 8
    if s[2] == 1:
        corners = 4
    for c in range(corners):
        x = i0[0]
        y = i0[1]
        z = i0[2]
        if c & 1:
            x = i1[0]
        if c & 2:
            y = i1[1]
        if c & 4:
            z = i1[2]
        val = field[x, y, z]
        lo = wp.min(lo, val)
        hi = wp.max(hi, val)
    return wp.vec2(lo, hi)


@wp.func
def velocity_at(
    u: wp.array3d(dtype=float), v: wp.array3d(dtype=float), w: wp.array3d(dtype=float), p: wp.vec3, dim: int
):
    """MAC velocity (grid units/s, i.e. m/s) at index-space point ``p`` (cell centres at half-integers)."""
    vx = sample(u, wp.vec3(p[0], p[1] - 0.5, p[2] - 0.5))
    vy = sample(v, wp.vec3(p[0] - 0.5, p[1], p[2] - 0.5))
    vz = float(0.0)
    if dim == 3:
        vz = sample(w, wp.vec3(p[0] - 0.5, p[1] - 0.5, p[2]))
    return wp.vec3(vx, vy, vz)
