"""Differentiable particle kernels: the two-state step a ``wp.Tape`` replays backwards.

These are the kernels of :meth:`warpanim.sim.core.System.rollout`. Each reads the
state at step k and writes fresh arrays of step k+1 (never an array it reads), and
forces accumulate with ``wp.atomic_add`` into a zero-initialised ``f``, so Warp's
automatic adjoint is exact. This module alone is built with ``enable_backward``
(the in-place, thread-split kernels of ``advance`` keep it off, so start-up stays fast).

The equations are those of the in-place kernels (CSE169 review, "Particle systems",
"Forces", "Collisions"); the plane contact is the very same
:func:`~warpanim.kernels.sim.particles.constraints.resolve_plane`.
"""

import warp as wp

from .constraints import resolve_plane, resolve_plane_toi

wp.set_module_options({"enable_backward": True})

# The plane loop is unrolled to this many (a loop-carried x, v in a dynamic loop has no
# correct adjoint in Warp); a rollout with more planes is refused on the host.
MAX_PLANES = 6


@wp.kernel
def gravity(mass: wp.array(dtype=float), alive: wp.array(dtype=wp.int32), g: wp.vec3, f: wp.array(dtype=wp.vec3)):
    """``f += m g`` (N) for live particles."""
    i = wp.tid()
    if alive[i] != 0:
        wp.atomic_add(f, i, mass[i] * g)


@wp.kernel
def drag(
    v: wp.array(dtype=wp.vec3),
    area: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    wind: wp.array(dtype=wp.vec3),
    half_rho: float,
    cd: wp.array(dtype=float),
    f: wp.array(dtype=wp.vec3),
):
    """``f += -1/2 rho c_d a |u| u`` with ``u = v - wind`` (as ``aerodynamic_drag``); ``cd[0]``
    and ``wind[0]`` are arrays so a tape carries gradients to them."""
    i = wp.tid()
    if alive[i] == 0:
        return
    u = v[i] - wind[0]
    wp.atomic_add(f, i, -(half_rho * cd[0] * area[i] * wp.length(u)) * u)


@wp.kernel
def springs(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    pairs: wp.array(dtype=wp.vec2i),
    rest: wp.array(dtype=float),
    ks: wp.array(dtype=float),
    kd: wp.array(dtype=float),
    f: wp.array(dtype=wp.vec3),
):
    """One thread per spring-damper (CSE169 review, "Spring-dampers"):
    ``e = (x2 - x1) / l``, ``f1 = (k_s (l - l0) - k_d (v1 - v2).e) e``, ``f2 = -f1``."""
    s = wp.tid()
    p = pairs[s]
    a = p[0]
    b = p[1]
    d = x[b] - x[a]
    l = wp.length(d)
    if l > 1.0e-12:
        inv = 1.0 / l
        v_close = wp.dot(v[a] - v[b], d) * inv
        f1 = ((ks[s] * (l - rest[s]) - kd[s] * v_close) * inv) * d
        wp.atomic_add(f, a, f1)
        wp.atomic_sub(f, b, f1)


@wp.kernel
def integrate(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    age: wp.array(dtype=float),
    lifetime: wp.array(dtype=float),
    radius: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    plane_params: wp.array(dtype=wp.vec4),
    plane_toi: wp.array(dtype=wp.int32),
    dt: float,
    symplectic: int,
    x_out: wp.array(dtype=wp.vec3),
    v_out: wp.array(dtype=wp.vec3),
    alive_out: wp.array(dtype=wp.int32),
    age_out: wp.array(dtype=float),
):
    """One step from ``(x, v, f)`` into ``(x_out, v_out)``: symplectic (``v += f/m dt; x += v dt``)
    or forward Euler, then every plane contact in order (``plane_toi[p]``: the time-of-impact
    response), then ageing and retirement.
    Dead particles are carried over unchanged."""
    i = wp.tid()
    xi = x[i]
    vi = v[i]
    if alive[i] == 0:
        x_out[i] = xi
        v_out[i] = vi
        alive_out[i] = 0
        age_out[i] = age[i]
        return
    w = inv_mass[i]
    vn = vi + f[i] * (w * dt)
    xn = xi + vn * dt
    if symplectic == 0:
        xn = xi + vi * dt
    if w != 0.0:
        r = radius[i]
        n = planes.shape[0]
        for p in range(MAX_PLANES):
            if p < n:
                q = planes[p]
                c = plane_params[p]
                nrm = wp.vec3(q[0], q[1], q[2])
                if plane_toi[p] != 0:
                    xn, vn = resolve_plane_toi(xn, vn, f[i] * w, nrm, q[3], r, c[0], c[1], c[2], c[3], dt)
                else:
                    xn, vn = resolve_plane(xn, vn, nrm, q[3], r, c[0], c[1], c[2], c[3], dt)
    x_out[i] = xn
    v_out[i] = vn
    a = age[i] + dt
    age_out[i] = a
    alive_out[i] = 1
    life = lifetime[i]
    if life > 0.0 and a >= life:
        alive_out[i] = 0
