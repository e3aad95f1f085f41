"""Springs between body points and particles (Hooke + damping along the spring)."""

import warp as wp

from ..rigid.bodies import point_velocity

wp.set_module_options({"enable_backward": False})


@wp.func
def spring_force(
    xb: wp.vec3, qb: wp.quat, vb: wp.vec3, wb: wp.vec3, r_body: wp.vec3, xp: wp.vec3, vp: wp.vec3, prm: wp.vec3
):
    """Spring-damper from the body point (``x + R r``) to the particle: returns the force
    on the particle (N) and the body point's world offset ``r``. ``prm = (l0, ks, kd)``."""
    r = wp.quat_rotate(qb, r_body)
    d = xp - (xb + r)
    l = wp.length(d)
    e = wp.vec3(0.0)
    if l > 1.0e-9:
        e = d / l
    rel = vp - point_velocity(vb, wb, r)
    fp = (-prm[1] * (l - prm[0]) - prm[2] * wp.dot(rel, e)) * e
    return fp, r


@wp.kernel
def body_particle_springs_on_particles(
    body: wp.array(dtype=wp.int32),
    r_body: wp.array(dtype=wp.vec3),
    particle: wp.array(dtype=wp.int32),
    params: wp.array(dtype=wp.vec3),
    bx: wp.array(dtype=wp.vec3),
    bq: wp.array(dtype=wp.quat),
    bv: wp.array(dtype=wp.vec3),
    bw: wp.array(dtype=wp.vec3),
    px: wp.array(dtype=wp.vec3),
    pv: wp.array(dtype=wp.vec3),
    pf: wp.array(dtype=wp.vec3),
    exchange: wp.array(dtype=wp.vec3),
):
    """The springs' forces on their particles (the particle system's side); each force
    is kept in ``exchange[k]`` for the bodies' side to apply the exact reaction."""
    k = wp.tid()
    b = body[k]
    p = particle[k]
    fp, r = spring_force(bx[b], bq[b], bv[b], bw[b], r_body[k], px[p], pv[p], params[k])
    wp.atomic_add(pf, p, fp)
    exchange[k] = fp


@wp.kernel
def body_particle_springs_on_bodies(
    body: wp.array(dtype=wp.int32),
    r_body: wp.array(dtype=wp.vec3),
    bq: wp.array(dtype=wp.quat),
    exchange: wp.array(dtype=wp.vec3),
    bf: wp.array(dtype=wp.vec3),
    bt: wp.array(dtype=wp.vec3),
):
    """The reactions on the bodies: ``-f`` (the force the particle side computed, from the
    same states) at the body point, torque ``r x (-f)``."""
    k = wp.tid()
    b = body[k]
    fp = exchange[k]
    r = wp.quat_rotate(bq[b], r_body[k])
    wp.atomic_sub(bf, b, fp)
    wp.atomic_sub(bt, b, wp.cross(r, fp))
