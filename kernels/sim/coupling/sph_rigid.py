"""Rigid bodies as moving Akinci 2012 boundaries of an SPH fluid: placing a body's boundary
particles from its pose, and the fluid's pressure force on them (the body's share).

A body's boundary particle k sits at ``x_k = X + R(q) r_k`` and moves at ``v_k = V + w x R r_k``
(``r_k`` fixed in the body frame). The fluid's pressure force on fluid particle i from
boundary particle b is ``f_ib = -m_i psi_b K_i grad W_ib`` (Akinci 2012 eq. 10, the fluid
particle's own pressure mirrored, ``K_i = p_i / rho_i^2``); Newton's third law puts
``-f_ib`` on b, summed into its body's force and, about the body's centre of mass, torque
(Akinci 2012 eq. 11).
"""

import warp as wp

from ..sph.common import kernel_grad

wp.set_module_options({"enable_backward": False})


@wp.kernel
def place_body_particles(
    first: int,
    owner: wp.array(dtype=wp.int32),
    r_body: wp.array(dtype=wp.vec3),
    body_x: wp.array(dtype=wp.vec3),
    body_q: wp.array(dtype=wp.quat),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    offset: int,
    xb: wp.array(dtype=wp.vec3),
    vb: wp.array(dtype=wp.vec3),
):
    """``xb[offset + k] = X + R r_k`` and ``vb[offset + k] = V + w x (R r_k)`` for body ``owner[k]``."""
    k = wp.tid() + wp.max(first, 0)
    b = owner[k]
    r = wp.quat_rotate(body_q[b], r_body[k])
    xb[offset + k] = body_x[b] + r
    vb[offset + k] = body_v[b] + wp.cross(body_w[b], r)


@wp.func
def reaction_of(
    i: int,
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    first_body: int,
    owner: wp.array(dtype=wp.int32),
    body_x: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    k1: wp.array(dtype=float),
    k2: wp.array(dtype=float),
    w2: float,
    h: float,
    kind: int,
    force: wp.array2d(dtype=wp.vec3),
    torque: wp.array2d(dtype=wp.vec3),
    row: int,
):
    """Fluid particle i's reaction on every body boundary particle within h, added to
    ``force[row, body]`` and ``torque[row, body]`` (see :func:`body_reaction`)."""
    if alive[i] == 0:
        return
    ki = k1[i] + w2 * k2[i]
    if ki == 0.0:
        return
    xi = x[i]
    h2 = h * h
    q = wp.hash_grid_query(bgrid, xi, h)
    b = int(0)
    while wp.hash_grid_query_next(q, b):
        if b >= first_body:
            d = xi - xb[b]
            r2 = wp.length_sq(d)
            if r2 < h2:
                f = (mass[i] * ki * psi[b]) * kernel_grad(d, wp.sqrt(r2), h, kind)
                o = owner[b - first_body]
                force[row, o] = force[row, o] + f
                torque[row, o] = torque[row, o] + wp.cross(xb[b] - body_x[o], f)


@wp.kernel
def body_reaction(
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    first_body: int,
    owner: wp.array(dtype=wp.int32),
    body_x: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    k1: wp.array(dtype=float),
    k2: wp.array(dtype=float),
    w2: float,
    h: float,
    kind: int,
    force: wp.array2d(dtype=wp.vec3),
    torque: wp.array2d(dtype=wp.vec3),
):
    """Over fluid particles i with ``K_i = k1_i + w2 k2_i``: for each body boundary particle b
    (index ``>= first_body``) within h, ``F = m_i psi_b K_i grad W(x_i - x_b)`` into
    ``force[0, body]`` and ``(x_b - X_body) x F`` into ``torque[0, body]`` (N, N m).

    The CUDA path: its adds are ``wp.atomic_add`` onto one row shared by every thread
    (true atomics on a GPU). On the CPU, where Warp's atomics are plain read-modify-writes
    and host threads would lose updates, :func:`body_reaction_blocks` runs instead."""
    i = wp.tid()
    if alive[i] == 0:
        return
    ki = k1[i] + w2 * k2[i]
    if ki == 0.0:
        return
    xi = x[i]
    h2 = h * h
    q = wp.hash_grid_query(bgrid, xi, h)
    b = int(0)
    while wp.hash_grid_query_next(q, b):
        if b >= first_body:
            d = xi - xb[b]
            r2 = wp.length_sq(d)
            if r2 < h2:
                f = (mass[i] * ki * psi[b]) * kernel_grad(d, wp.sqrt(r2), h, kind)
                o = owner[b - first_body]
                wp.atomic_add(force, 0, o, f)
                wp.atomic_add(torque, 0, o, wp.cross(xb[b] - body_x[o], f))


@wp.kernel
def body_reaction_blocks(
    first: int,
    block: int,
    bgrid: wp.uint64,
    xb: wp.array(dtype=wp.vec3),
    psi: wp.array(dtype=float),
    first_body: int,
    owner: wp.array(dtype=wp.int32),
    body_x: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    k1: wp.array(dtype=float),
    k2: wp.array(dtype=float),
    w2: float,
    h: float,
    kind: int,
    force: wp.array2d(dtype=wp.vec3),
    torque: wp.array2d(dtype=wp.vec3),
):
    """:func:`body_reaction` by blocks (the CPU path): thread t sums fluid particles
    ``t block .. (t + 1) block`` in order into its own row t of ``force``/``torque``
    ([blocks, bodies]), and :func:`sum_body_blocks` adds the rows. The block partition is
    fixed, so the sums are bit-identical for any number of host threads."""
    t = wp.tid() + wp.max(first, 0)
    nb = force.shape[1]
    for o in range(nb):
        force[t, o] = wp.vec3(0.0)
        torque[t, o] = wp.vec3(0.0)
    i = t * block
    end = wp.min(i + block, x.shape[0])
    while i < end:
        reaction_of(i, bgrid, xb, psi, first_body, owner, body_x, x, mass, alive, k1, k2, w2, h, kind, force, torque, t)
        i += 1


@wp.kernel
def sum_body_blocks(
    part_f: wp.array2d(dtype=wp.vec3),
    part_t: wp.array2d(dtype=wp.vec3),
    force: wp.array(dtype=wp.vec3),
    torque: wp.array(dtype=wp.vec3),
):
    """``force[o] = sum_t part_f[t, o]`` (rows in order; likewise the torque): one thread per body."""
    o = wp.tid()
    f = wp.vec3(0.0)
    tq = wp.vec3(0.0)
    for t in range(part_f.shape[0]):
        f = f + part_f[t, o]
        tq = tq + part_t[t, o]
    force[o] = f
    torque[o] = tq


@wp.kernel
def add_body_wrench(
    force: wp.array(dtype=wp.vec3),
    torque: wp.array(dtype=wp.vec3),
    body_f: wp.array(dtype=wp.vec3),
    body_t: wp.array(dtype=wp.vec3),
):
    """``body_f += force``, ``body_t += torque`` (the fluid's last step's wrench on each body)."""
    b = wp.tid()
    body_f[b] = body_f[b] + force[b]
    body_t[b] = body_t[b] + torque[b]
