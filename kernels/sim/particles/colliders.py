"""Cloth kernels: aerodynamic triangles, moving pins, sphere/capsule/mesh colliders,
self-collision repulsion (CSE169 review, "Cloth" and "Collisions").

Every kernel but :func:`set_pins` (a few pins, launched once a frame) takes
``first`` (``i = wp.tid() + first``) so ``warpanim.parallel.launch`` can split
it over CPU threads: the colliders write only their own particle, and
:func:`aero_triangles` runs over two-coloured blocks as the springs do
(``kernels/sim/particles/forces.py``).
"""

import warp as wp

from .constraints import resolve_plane

wp.set_module_options({"enable_backward": False})


@wp.kernel
def set_pins(
    index: wp.array(dtype=wp.int32),
    target: wp.array(dtype=wp.vec3),
    target_next: wp.array(dtype=wp.vec3),
    inv_frame_dt: float,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
):
    """Put pinned (kinematic, inv_mass 0) particle on its target, moving to the next one.

    With ``v = (next - now) / frame_dt`` the integrator carries it to ``next``
    exactly by the end of the frame, through every substep.
    """
    p = wp.tid()
    i = index[p]
    x[i] = target[p]
    v[i] = (target_next[p] - target[p]) * inv_frame_dt


@wp.func
def resolve_round(
    x: wp.vec3,
    v: wp.vec3,
    c: wp.vec3,
    collider_r: float,
    vo: wp.vec3,
    r: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    dt: float,
):
    """Resolve a particle of radius r against a ball of radius ``collider_r`` at ``c``
    moving at ``vo`` (the tangent plane at the closest point, relative velocity)."""
    d = x - c
    dist = wp.length(d)
    if dist >= collider_r + r:
        return x, v
    n = wp.vec3(0.0, 1.0, 0.0)
    if dist > 1.0e-9:
        n = d / dist
    xo, vr = resolve_plane(x, v - vo, n, wp.dot(n, c) + collider_r, r, restitution, mu_static, mu_dynamic, 0.0, dt)
    return xo, vr + vo


@wp.kernel
def sphere_contact(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    center: wp.array(dtype=wp.vec3),
    sphere_v: wp.array(dtype=wp.vec3),
    sphere_r: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    dt: float,
    status: wp.array(dtype=wp.int32),
    clock: wp.array(dtype=wp.int32),
):
    """Keep particles outside the (moving) sphere; the impulse uses the relative velocity.

    The sphere moves through the frame's substeps: its centre at the end of
    this step is ``center + v (steps since move) dt`` (``status[0]`` counts steps).
    """
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0 or inv_mass[i] == 0.0:  # dead, or kinematic (pinned)
        return
    c = center[0] + sphere_v[0] * (float(status[0] - clock[0]) * dt)
    xo, vo = resolve_round(x[i], v[i], c, sphere_r, sphere_v[0], radius[i], restitution, mu_static, mu_dynamic, dt)
    x[i] = xo
    v[i] = vo


@wp.kernel
def capsule_contact(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    ends: wp.array(dtype=wp.vec3),
    capsule_v: wp.array(dtype=wp.vec3),
    capsule_r: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    dt: float,
    status: wp.array(dtype=wp.int32),
    clock: wp.array(dtype=wp.int32),
):
    """Keep particles outside the capsule around segment ``ends[0] - ends[1]``.

    Each end moves at its own velocity ``capsule_v[0]``, ``capsule_v[1]``
    through the frame's substeps (so the capsule may turn), and the impulse
    uses the velocity of the closest point.
    """
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0 or inv_mass[i] == 0.0:  # dead, or kinematic (pinned)
        return
    elapsed = float(status[0] - clock[0]) * dt
    a = ends[0] + capsule_v[0] * elapsed
    b = ends[1] + capsule_v[1] * elapsed
    ab = b - a
    s = wp.clamp(wp.dot(x[i] - a, ab) / wp.max(wp.dot(ab, ab), 1.0e-12), 0.0, 1.0)
    vo = capsule_v[0] + s * (capsule_v[1] - capsule_v[0])
    xo, vn = resolve_round(x[i], v[i], a + s * ab, capsule_r, vo, radius[i], restitution, mu_static, mu_dynamic, dt)
    x[i] = xo
    v[i] = vn


@wp.kernel
def mesh_contact(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    mesh: wp.uint64,
    thickness: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    dt: float,
):
    """Keep particles ``thickness`` away from a static triangle mesh (either side),
    using ``wp.mesh_query_point_no_sign`` for the closest point."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0 or inv_mass[i] == 0.0:  # dead, or kinematic (pinned)
        return
    r = radius[i] + thickness
    q = wp.mesh_query_point_no_sign(mesh, x[i], r)
    if not q.result:
        return
    p = wp.mesh_eval_position(mesh, q.face, q.u, q.v)
    d = x[i] - p
    dist = wp.length(d)
    n = wp.mesh_eval_face_normal(mesh, q.face)
    if dist > 1.0e-9:
        n = d / dist
    xo, vo = resolve_plane(x[i], v[i], n, wp.dot(n, p), r, restitution, mu_static, mu_dynamic, 0.0, dt)
    x[i] = xo
    v[i] = vo


@wp.kernel
def self_repulsion(
    first: int,
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    thickness: float,
    stiffness: float,
    damping: float,
    f: wp.array(dtype=wp.vec3),
):
    """Penalty ``k (h - d) n - c (v_rel . n) n`` between particles closer than ``h`` (HashGrid)."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    xi = x[i]
    acc = wp.vec3(0.0)
    query = wp.hash_grid_query(grid, xi, thickness)
    j = int(0)
    while wp.hash_grid_query_next(query, j):
        if j != i:
            d = xi - x[j]
            dist = wp.length(d)
            if dist < thickness and dist > 1.0e-9:
                n = d / dist
                vr = wp.dot(v[i] - v[j], n)
                acc = acc + (stiffness * (thickness - dist) - damping * wp.min(vr, 0.0)) * n
    f[i] = f[i] + acc
