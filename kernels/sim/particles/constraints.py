"""Contact constraints for particles: half-spaces and boxes.

Each contact projects the particle out of the solid, then applies the
collision impulse: restitution on the normal velocity and Coulomb friction on
the tangential velocity, ``|J_t| <= mu |J_n|`` (CSE169 review, "Collisions").
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def resolve_plane(
    x: wp.vec3,
    v: wp.vec3,
    n: wp.vec3,
    offset: float,
    radius: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    rest_speed: float,
    dt: float,
):
    """Resolve one particle against the half-space ``dot(n, x) >= offset``.

    With ``v_n < 0`` the normal impulse per unit mass is ``j_n = -(1 + e) v_n``;
    the tangential velocity stops when ``|v_t| <= mu_s j_n`` (static friction)
    and otherwise loses ``mu_d j_n`` (dynamic friction). Approach speeds below
    ``rest_speed`` bounce with ``e = 0`` so resting contact stays at rest.

    The position is also shifted by ``(v_t' - v_t) dt``: the step's position
    update used the pre-impulse tangential velocity, and without this a block
    held by static friction on a slope would creep ``g sin(theta) dt^2`` a step.
    """
    d = wp.dot(x, n) - offset
    if d >= radius:
        return x, v
    xo = x + (radius - d) * n
    vn = wp.dot(v, n)
    if vn >= 0.0:
        return xo, v
    e = restitution
    if -vn < rest_speed:
        e = 0.0
    jn = -(1.0 + e) * vn
    vt = v - vn * n
    vt_len = wp.length(vt)
    vt_new = wp.vec3(0.0)
    if vt_len > mu_static * jn:
        vt_new = vt * wp.max(0.0, 1.0 - mu_dynamic * jn / vt_len)
    return xo + (vt_new - vt) * dt, vt_new - e * vn * n


@wp.func
def resolve_plane_toi(
    x: wp.vec3,
    v: wp.vec3,
    acc: wp.vec3,
    n: wp.vec3,
    offset: float,
    radius: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    rest_speed: float,
    dt: float,
):
    """:func:`resolve_plane` with a bounce placed at its time within the step.

    ``x, v`` are the step's unconstrained end and ``acc`` its acceleration (m/s^2). The
    particle met the surface ``tau = depth / -v_n`` ago (at most ``dt``) with normal speed
    ``u = v_n - a_n tau``; it leaves with ``-e u`` and moves on for ``tau`` under ``acc``:
    ``d' = r - e u tau + a_n tau^2 / 2``, ``v_n' = -e u + a_n tau``, friction shift
    ``(v_t' - v_t) tau``. This is the time-of-impact-consistent response (Hu et al. 2020,
    DiffTaichi): a bounce moves continuously with the inputs instead of snapping to the
    surface at the step's end, so a rollout's gradient through it follows the continuous
    one. Resting contact (``e`` = 0, or an approach below ``rest_speed``, or one that only
    the step's acceleration made) is :func:`resolve_plane`'s projection.
    """
    d = wp.dot(x, n) - offset
    if d >= radius:
        return x, v
    depth = radius - d
    vn = wp.dot(v, n)
    if vn >= 0.0:
        return x + depth * n, v
    an = wp.dot(acc, n)
    tau = wp.min(depth / -vn, dt)
    u = vn - an * tau
    e = restitution
    if u >= 0.0 or -u < rest_speed or e == 0.0:
        return resolve_plane(x, v, n, offset, radius, 0.0, mu_static, mu_dynamic, rest_speed, dt)
    jn = -(1.0 + e) * u
    vt = v - vn * n
    vt_len = wp.length(vt)
    vt_new = wp.vec3(0.0)
    if vt_len > mu_static * jn:
        vt_new = vt * wp.max(0.0, 1.0 - mu_dynamic * jn / vt_len)
    d_new = radius - e * u * tau + 0.5 * an * tau * tau
    return x + (d_new - d) * n + (vt_new - vt) * tau, vt_new + (an * tau - e * u) * n


@wp.kernel
def plane_contact_toi(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    n: wp.vec3,
    offset: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    rest_speed: float,
    dt: float,
    f: wp.array(dtype=wp.vec3),
):
    """:func:`plane_contact` with the time-of-impact response :func:`resolve_plane_toi`
    (``f`` the step's forces, for the acceleration)."""
    i = wp.tid()
    if alive[i] == 0 or inv_mass[i] == 0.0:
        return
    w = inv_mass[i]
    xo, vo = resolve_plane_toi(
        x[i], v[i], f[i] * w, n, offset, radius[i], restitution, mu_static, mu_dynamic, rest_speed, dt
    )
    x[i] = xo
    v[i] = vo


@wp.kernel
def plane_contact(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    n: wp.vec3,
    offset: float,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    rest_speed: float,
    dt: float,
):
    """Keep particles on the positive side of the plane ``dot(n, x) = offset``."""
    i = wp.tid()
    if alive[i] == 0 or inv_mass[i] == 0.0:  # dead, or kinematic (pinned): not pushed by contacts
        return
    xo, vo = resolve_plane(x[i], v[i], n, offset, radius[i], restitution, mu_static, mu_dynamic, rest_speed, dt)
    x[i] = xo
    v[i] = vo


@wp.kernel
def box_contact(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    inv_mass: wp.array(dtype=float),
    lo: wp.vec3,
    hi: wp.vec3,
    restitution: float,
    mu_static: float,
    mu_dynamic: float,
    rest_speed: float,
    dt: float,
):
    """Keep particles inside the axis-aligned box ``lo <= x <= hi`` (six inward walls)."""
    i = wp.tid()
    if alive[i] == 0 or inv_mass[i] == 0.0:  # dead, or kinematic (pinned): not pushed by contacts
        return
    p = x[i]
    q = v[i]
    r = radius[i]
    for axis in range(3):
        n = wp.vec3(0.0)
        n[axis] = 1.0
        p, q = resolve_plane(p, q, n, lo[axis], r, restitution, mu_static, mu_dynamic, rest_speed, dt)
        p, q = resolve_plane(p, q, -n, -hi[axis], r, restitution, mu_static, mu_dynamic, rest_speed, dt)
    # a friction shift along one wall must not push through the next (corners)
    rv = wp.vec3(r, r, r)
    p = wp.min(wp.max(p, lo + rv), hi - rv)
    x[i] = p
    v[i] = q


@wp.kernel
def periodic_wrap(x: wp.array(dtype=wp.vec3), alive: wp.array(dtype=wp.int32), lo: wp.vec3, size: wp.vec3):
    """Wrap positions into the periodic box ``lo <= x < lo + size`` (velocities unchanged)."""
    i = wp.tid()
    if alive[i] == 0:
        return
    u = x[i] - lo
    u = u - wp.cw_mul(size, wp.vec3(wp.floor(u[0] / size[0]), wp.floor(u[1] / size[1]), wp.floor(u[2] / size[2])))
    x[i] = lo + u
