"""Body forces, sources and the non-finite check of the grid fluid.

Forces accumulate accelerations (m/s^2) on the faces, as particle forces
accumulate into ``f``: gravity is uniform; smoke buoyancy on the vertical faces
is ``f = (-alpha rho + beta (T - T_amb)) up`` (Fedkiw, Stam & Jensen 2001,
"Visual Simulation of Smoke", eq. 8), with rho and T averaged to the face.
"""

import warp as wp

from .mac import face_fixed

wp.set_module_options({"enable_backward": False})

NO_FAULT = 2147483647


@wp.kernel
def clear_face_forces(
    fu: wp.array3d(dtype=float),
    fv: wp.array3d(dtype=float),
    fw: wp.array3d(dtype=float),
    g: wp.vec3,
    status: wp.array(dtype=wp.int32),
):
    """Set every face acceleration to gravity ``g`` (m/s^2); thread 0 advances the step counter."""
    i, j, k = wp.tid()
    if i < fu.shape[0] and j < fu.shape[1] and k < fu.shape[2]:
        fu[i, j, k] = g[0]
    if i < fv.shape[0] and j < fv.shape[1] and k < fv.shape[2]:
        fv[i, j, k] = g[1]
    if i < fw.shape[0] and j < fw.shape[1] and k < fw.shape[2]:
        fw[i, j, k] = g[2]
    if i == 0 and j == 0 and k == 0:
        status[0] = status[0] + 1


@wp.kernel
def buoyancy(
    density: wp.array3d(dtype=float),
    temperature: wp.array3d(dtype=float),
    fv: wp.array3d(dtype=float),
    alpha: float,
    beta: float,
    t_amb: float,
):
    """``fv += -alpha rho + beta (T - T_amb)`` on the y faces (y is up); launched over fv's shape."""
    i, j, k = wp.tid()
    ny = density.shape[1]
    lo = wp.max(j - 1, 0)
    hi = wp.min(j, ny - 1)
    rho = 0.5 * (density[i, lo, k] + density[i, hi, k])
    t = 0.5 * (temperature[i, lo, k] + temperature[i, hi, k])
    fv[i, j, k] = fv[i, j, k] - alpha * rho + beta * (t - t_amb)


@wp.func
def add_face(
    vel: wp.array3d(dtype=float),
    acc: wp.array3d(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    axis: int,
    f: wp.vec3i,
    n: wp.vec3i,
    dt: float,
):
    if f[0] < vel.shape[0] and f[1] < vel.shape[1] and f[2] < vel.shape[2]:
        if face_fixed(kind, bc, axis, f, n) == 0:
            vel[f[0], f[1], f[2]] = vel[f[0], f[1], f[2]] + dt * acc[f[0], f[1], f[2]]


@wp.kernel
def apply_face_forces(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    fu: wp.array3d(dtype=float),
    fv: wp.array3d(dtype=float),
    fw: wp.array3d(dtype=float),
    kind: wp.array3d(dtype=wp.int32),
    bc: wp.array(dtype=wp.int32),
    n: wp.vec3i,
    dim: int,
    dt: float,
):
    """``u += dt f`` on free faces (launched over ``n + 1``)."""
    i, j, k = wp.tid()
    f = wp.vec3i(i, j, k)
    add_face(u, fu, kind, bc, 0, f, n, dt)
    add_face(v, fv, kind, bc, 1, f, n, dt)
    if dim == 3:
        add_face(w, fw, kind, bc, 2, f, n, dt)


@wp.kernel
def inject(
    density: wp.array3d(dtype=float),
    temperature: wp.array3d(dtype=float),
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    centre: wp.vec3,
    radius: float,
    rho: float,
    temp: float,
    velocity: wp.array(dtype=wp.vec3),
    set_vel: int,
    dx: float,
):
    """Inside the sphere (disc in 2D) of ``radius`` m about ``centre`` (grid-origin frame, m):
    density and temperature rise to at least ``rho``, ``temp``; with ``set_vel`` the faces of
    those cells take the velocity ``vel`` (m/s)."""
    i, j, k = wp.tid()
    p = (wp.vec3(float(i), float(j), float(k)) + wp.vec3(0.5)) * dx
    d = p - centre
    if density.shape[2] == 1:
        d = wp.vec3(d[0], d[1], 0.0)
    if wp.length(d) <= radius:
        vel = velocity[0]
        density[i, j, k] = wp.max(density[i, j, k], rho)
        temperature[i, j, k] = wp.max(temperature[i, j, k], temp)
        if set_vel != 0:
            u[i, j, k] = vel[0]
            u[i + 1, j, k] = vel[0]
            v[i, j, k] = vel[1]
            v[i, j + 1, k] = vel[1]
            if density.shape[2] > 1:
                w[i, j, k] = vel[2]
                w[i, j, k + 1] = vel[2]


@wp.kernel
def check_finite_cells(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    density: wp.array3d(dtype=float),
    temperature: wp.array3d(dtype=float),
    phi: wp.array(dtype=float),
    status: wp.array(dtype=wp.int32),
):
    """Flag the first non-finite cell (its low u, v, w faces, density, temperature or pressure)
    in ``status`` (step, flat cell index)."""
    i, j, k = wp.tid()
    t = (i * density.shape[1] + j) * density.shape[2] + k
    s = u[i, j, k] * 0.0 + v[i, j, k] * 0.0 + w[i, j, k] * 0.0 + density[i, j, k] * 0.0
    s = s + temperature[i, j, k] * 0.0 + phi[t] * 0.0
    if s != 0.0 or not wp.isfinite(s):
        step = status[0] - 1
        wp.atomic_min(status, 1, step)
        if status[1] == step:
            wp.atomic_min(status, 2, t)
