"""Forces on rigid bodies: gravity, drag, aerodynamics on a body's faces, and springs
between body points and particles (CSE169 review, "Forces", "Aerodynamic force",
"Rigid body dynamics": a force ``f`` at world offset ``r`` from the centre of mass adds
``f`` to ``body_f`` and ``r x f`` to ``body_t``)."""

import warp as wp

from .bodies import point_velocity

wp.set_module_options({"enable_backward": False})


@wp.kernel
def body_gravity(
    first: int, mass: wp.array(dtype=float), inv_mass: wp.array(dtype=float), g: wp.vec3, f: wp.array(dtype=wp.vec3)
):
    """``f += m g`` on dynamic bodies."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] > 0.0:
        f[i] = f[i] + mass[i] * g


@wp.kernel
def body_drag(
    first: int,
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    area: wp.array(dtype=float),
    wind: wp.array(dtype=wp.vec3),
    half_rho_cd: float,
    angular: float,
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
):
    """``f += -1/2 rho c_d a |u| u`` with ``u = v - wind`` at the centre of mass, and the
    linear angular damping ``tau += -c_w w``."""
    i = wp.tid() + wp.max(first, 0)
    if inv_mass[i] == 0.0:
        return
    u = v[i] - wind[0]
    f[i] = f[i] - half_rho_cd * area[i] * wp.length(u) * u
    t[i] = t[i] - angular * w[i]


@wp.kernel
def body_face_aero(
    face_body: wp.array(dtype=wp.int32),
    face_center: wp.array(dtype=wp.vec3),
    face_normal: wp.array(dtype=wp.vec3),
    face_area: wp.array(dtype=float),
    x: wp.array(dtype=wp.vec3),
    q: wp.array(dtype=wp.quat),
    v: wp.array(dtype=wp.vec3),
    w: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    wind: wp.array(dtype=wp.vec3),
    half_rho_cd: float,
    f: wp.array(dtype=wp.vec3),
    t: wp.array(dtype=wp.vec3),
):
    """The course's aerodynamic force on each face of a closed body: ``u`` the face
    centre's velocity relative to the air (``v + w x r - wind``), ``n`` its outward
    normal, exposed area ``a = a0 (u.n)/|u|`` on faces that meet the flow (``u.n > 0``),
    ``f = -1/2 rho |u|^2 c_d a n = -1/2 rho c_d a0 |u| (u.n) n``, applied at the face
    centre (force and torque). Faces in the body's lee feel nothing."""
    k = wp.tid()
    b = face_body[k]
    if inv_mass[b] == 0.0:
        return
    qb = q[b]
    r = wp.quat_rotate(qb, face_center[k])
    n = wp.quat_rotate(qb, face_normal[k])
    u = point_velocity(v[b], w[b], r) - wind[0]
    un = wp.dot(u, n)
    if un <= 0.0:
        return
    fk = (-half_rho_cd * face_area[k] * wp.length(u) * un) * n
    wp.atomic_add(f, b, fk)
    wp.atomic_add(t, b, wp.cross(r, fk))
