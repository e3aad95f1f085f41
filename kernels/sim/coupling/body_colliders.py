"""Particles (cloth, hair, fluids) against moving rigid bodies: the signed distance and
outward normal of each body shape in its own frame, and the contact response on the
velocity relative to the body's surface point (CSE169 review, "Collisions")."""

import warp as wp

from ..particles.constraints import resolve_plane
from ..rigid.bodies import point_velocity
from ..rigid.shapes import BOX, CAPSULE, CYLINDER, MESH, SPHERE

wp.set_module_options({"enable_backward": False})


@wp.func
def shape_distance(kind: int, size: wp.vec3, mesh: wp.uint64, p: wp.vec3, max_dist: float):
    """Signed distance (m, negative inside) from body-frame point ``p`` to the shape, and
    the outward unit normal there (body frame). Shapes per
    :mod:`warpanim.kernels.sim.rigid.shapes`; a mesh uses ``wp.mesh_query_point_sign_normal``
    within ``max_dist`` (farther points report ``max_dist``)."""
    d = float(max_dist)
    n = wp.vec3(0.0, 1.0, 0.0)
    if kind == SPHERE:
        l = wp.length(p)
        d = l - size[0]
        if l > 1.0e-9:
            n = p / l
    elif kind == BOX:
        q = wp.vec3(wp.abs(p[0]) - size[0], wp.abs(p[1]) - size[1], wp.abs(p[2]) - size[2])
        out = wp.vec3(wp.max(q[0], 0.0), wp.max(q[1], 0.0), wp.max(q[2], 0.0))
        lo = wp.length(out)
        if lo > 0.0:
            d = lo
            n = wp.vec3(wp.sign(p[0]) * out[0], wp.sign(p[1]) * out[1], wp.sign(p[2]) * out[2]) / lo
        else:  # inside: the nearest face
            k = 0
            if q[1] > q[k]:
                k = 1
            if q[2] > q[k]:
                k = 2
            d = q[k]
            n = wp.vec3(0.0)
            s = wp.sign(p[k])
            if s == 0.0:
                s = 1.0
            n[k] = s
    elif kind == CAPSULE:
        c = wp.vec3(0.0, wp.clamp(p[1], -size[1], size[1]), 0.0)
        r = p - c
        l = wp.length(r)
        d = l - size[0]
        if l > 1.0e-9:
            n = r / l
    elif kind == CYLINDER:
        rho = wp.sqrt(p[0] * p[0] + p[2] * p[2])
        er = wp.vec3(1.0, 0.0, 0.0)
        if rho > 1.0e-9:
            er = wp.vec3(p[0] / rho, 0.0, p[2] / rho)
        dr = rho - size[0]
        dy = wp.abs(p[1]) - size[1]
        ey = wp.vec3(0.0, wp.sign(p[1]), 0.0)
        if p[1] == 0.0:
            ey = wp.vec3(0.0, 1.0, 0.0)
        if dr > 0.0 and dy > 0.0:
            l = wp.sqrt(dr * dr + dy * dy)
            d = l
            n = (er * dr + ey * dy) / l
        elif dr > dy:
            d = dr
            n = er
        else:
            d = dy
            n = ey
    elif kind == MESH:
        sgn = float(0.0)
        face = int(0)
        u = float(0.0)
        v = float(0.0)
        if wp.mesh_query_point_sign_normal(mesh, p, max_dist, sgn, face, u, v):
            cp = wp.mesh_eval_position(mesh, face, u, v)
            delta = p - cp
            l = wp.length(delta)
            d = sgn * l
            if l > 1.0e-9:
                n = delta * (sgn / l)
            else:
                m = wp.mesh_get(mesh)
                a = m.points[m.indices[face * 3 + 0]]
                b = m.points[m.indices[face * 3 + 1]]
                c = m.points[m.indices[face * 3 + 2]]
                n = wp.normalize(wp.cross(b - a, c - a))
    return d, n


@wp.func
def respond_to_body(
    b: int, xi: wp.vec3, vi: wp.vec3, ri: float, shape_type: wp.array(dtype=wp.int32),
    shape_size: wp.array(dtype=wp.vec3), shape_mesh: wp.array(dtype=wp.uint64), shape_radius: wp.array(dtype=float),
    body_x: wp.array(dtype=wp.vec3), body_q: wp.array(dtype=wp.quat), body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3), restitution: float, mu_static: float, mu_dynamic: float, dt: float,
):  # fmt: skip
    """Particle (``xi``, ``vi``, reach ``ri``) against body b, already known to be within its
    bounding sphere: pushed out along the shape's normal, the velocity resolved relative to
    the surface point's; returns the new position and velocity."""
    xb = body_x[b]
    rel = xi - xb
    reach = shape_radius[b] + ri
    qb = body_q[b]
    p = wp.quat_rotate_inv(qb, rel)
    d, nb = shape_distance(shape_type[b], shape_size[b], shape_mesh[b], p, reach)
    if d >= ri:
        return xi, vi
    n = wp.quat_rotate(qb, nb)
    surf = xi - d * n  # the closest surface point (world)
    vs = point_velocity(body_v[b], body_w[b], surf - xb)
    xo, vr = resolve_plane(xi, vi - vs, n, wp.dot(n, surf), ri, restitution, mu_static, mu_dynamic, 0.0, dt)
    return xo, vr + vs


@wp.kernel
def particle_body_contact(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    bodies: wp.array(dtype=wp.int32),
    shape_type: wp.array(dtype=wp.int32),
    shape_size: wp.array(dtype=wp.vec3),
    shape_mesh: wp.array(dtype=wp.uint64),
    shape_radius: wp.array(dtype=float),
    body_x: wp.array(dtype=wp.vec3),
    body_q: wp.array(dtype=wp.quat),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    thickness: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    dt: float,
):
    """Keep particle i at least ``radius + thickness`` outside every listed body: push it
    out along the shape's normal and resolve its velocity relative to the body's surface
    velocity ``v_b + w_b x r`` (restitution, Coulomb friction) on the tangent plane; the
    bodies in list order (brute force over them)."""
    i = wp.tid() + wp.max(first, 0)
    if alive[i] == 0 or inv_mass[i] == 0.0:
        return
    xi = x[i]
    vi = v[i]
    ri = radius[i] + thickness
    for k in range(bodies.shape[0]):
        b = bodies[k]
        rel = xi - body_x[b]
        reach = shape_radius[b] + ri
        if wp.dot(rel, rel) > reach * reach:
            continue
        xi, vi = respond_to_body(
            b, xi, vi, ri, shape_type, shape_size, shape_mesh, shape_radius, body_x, body_q, body_v, body_w,
            restitution, mu_static, mu_dynamic, dt,
        )  # fmt: skip
    x[i] = xi
    v[i] = vi


@wp.kernel
def particle_body_contact_grid(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    grid: wp.uint64,
    rank: wp.array(dtype=wp.int32),
    max_body_radius: float,
    shape_type: wp.array(dtype=wp.int32),
    shape_size: wp.array(dtype=wp.vec3),
    shape_mesh: wp.array(dtype=wp.uint64),
    shape_radius: wp.array(dtype=float),
    body_x: wp.array(dtype=wp.vec3),
    body_q: wp.array(dtype=wp.quat),
    body_v: wp.array(dtype=wp.vec3),
    body_w: wp.array(dtype=wp.vec3),
    thickness: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    dt: float,
):
    """:func:`particle_body_contact` with the bodies found through a ``wp.HashGrid`` over
    their centres instead of a loop over all of them. ``rank[b]`` is body b's place in the
    collider's list (-1: not listed); the bodies within reach are taken in rank order, one
    grid query each (query, the lowest rank above the last one within reach at the
    particle's current position, respond, repeat), so the result is bit for bit the
    brute-force loop's."""
    i = wp.tid() + wp.max(first, 0)
    if alive[i] == 0 or inv_mass[i] == 0.0:
        return
    xi = x[i]
    vi = v[i]
    ri = radius[i] + thickness
    last = int(-1)
    while True:
        best = int(2147483647)
        bb = int(-1)
        q = wp.hash_grid_query(grid, xi, ri + max_body_radius)
        j = int(0)
        while wp.hash_grid_query_next(q, j):
            r = rank[j]
            if r > last and r < best:
                rel = xi - body_x[j]
                reach = shape_radius[j] + ri
                if wp.dot(rel, rel) <= reach * reach:
                    best = r
                    bb = j
        if bb < 0:
            break
        last = best
        xi, vi = respond_to_body(
            bb, xi, vi, ri, shape_type, shape_size, shape_mesh, shape_radius, body_x, body_q, body_v, body_w,
            restitution, mu_static, mu_dynamic, dt,
        )  # fmt: skip
    x[i] = xi
    v[i] = vi
