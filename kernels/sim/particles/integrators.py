"""Particle step kernels: clear forces (optionally with gravity), integrate fused with
ageing, retirement and the NaN check.

The course's general Newtonian loop (CSE169 review, "Particle systems"):
``a = f / m; v += a dt; x += v dt`` per step.

Every kernel here takes ``first`` (its chunk's first index) and writes only the
elements of its own index, so ``warpanim.parallel.launch`` splits it over CPU
threads with bit-identical results. The one shared write, the fault flags in
``status``, goes through :func:`atomic_min_int` (a true atomic on the CPU too:
Warp's CPU ``wp.atomic_min`` is a plain read-modify-write).
"""

import warp as wp

from .constraints import resolve_plane

wp.set_module_options({"enable_backward": False})

# Sentinel stored in status[1] / status[2] while no step has gone non-finite.
NO_FAULT = 2147483647


@wp.func
def all_finite(a: wp.vec3, b: wp.vec3):
    """True when every component of ``a`` and ``b`` is finite.

    ``inf * 0`` and ``nan * 0`` are NaN, so the dot products with zero are 0
    exactly when all components are finite; this is ~4x faster than
    ``wp.isfinite`` on vectors on the CPU and cannot overflow.
    """
    z = wp.vec3(0.0)
    return wp.dot(a, z) + wp.dot(b, z) == 0.0


_ATOMIC_MIN = """
    int* p = (int*)a.data + k;
#if defined(__CUDA_ARCH__)
    return atomicMin(p, value);
#else
    int cur = __atomic_load_n(p, __ATOMIC_RELAXED);
    while (value < cur && !__atomic_compare_exchange_n(p, &cur, value, true, __ATOMIC_ACQ_REL, __ATOMIC_RELAXED)) {
    }
    return cur;
#endif
"""


@wp.func_native(_ATOMIC_MIN)
def atomic_min_int(a: wp.array(dtype=wp.int32), k: int, value: int) -> int:
    """``a[k] = min(a[k], value)`` atomically on CPU and CUDA (returns the old value);
    ``a`` must be contiguous."""
    ...


@wp.kernel
def clear_forces(first: int, f: wp.array(dtype=wp.vec3), status: wp.array(dtype=wp.int32)):
    """Zero every force and, on thread 0, advance the step counter status[0]."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    f[i] = wp.vec3(0.0)
    if i == 0:
        status[0] = status[0] + 1


@wp.kernel
def clear_forces_gravity(
    first: int,
    f: wp.array(dtype=wp.vec3),
    status: wp.array(dtype=wp.int32),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    g: wp.vec3,
):
    """``f = m g`` (live particles) or 0, and advance the step counter: clear and
    uniform gravity fused into one pass when gravity is the first force."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] != 0:
        f[i] = mass[i] * g
    else:
        f[i] = wp.vec3(0.0)
    if i == 0:
        status[0] = status[0] + 1


@wp.func
def age_and_check(
    i: int,
    xn: wp.vec3,
    vn: wp.vec3,
    age: wp.array(dtype=float),
    lifetime: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    dt: float,
    status: wp.array(dtype=wp.int32),
):
    """Age particle i, retire it past its lifetime, flag the first non-finite one in ``status``."""
    a = age[i] + dt
    age[i] = a
    life = lifetime[i]
    if life > 0.0 and a >= life:
        alive[i] = 0
        return
    if not all_finite(xn, vn):
        step = status[0] - 1
        atomic_min_int(status, 1, step)
        if status[1] == step:
            atomic_min_int(status, 2, i)


@wp.func
def fused_planes(
    i: int,
    x: wp.vec3,
    v: wp.vec3,
    inv_mass: float,
    radius: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    plane_params: wp.array(dtype=wp.vec4),
    dt: float,
):
    """Apply the leading plane contacts in the integrating thread (saves a pass per plane).

    ``planes[p] = (n, offset)``, ``plane_params[p] = (e, mu_s, mu_d, rest_speed)``,
    as :func:`~warpanim.kernels.sim.particles.constraints.resolve_plane`; pinned particles are skipped.
    """
    if inv_mass == 0.0:
        return x, v
    r = radius[i]
    p = int(0)
    n = planes.shape[0]
    while p < n:
        q = planes[p]
        c = plane_params[p]
        x, v = resolve_plane(x, v, wp.vec3(q[0], q[1], q[2]), q[3], r, c[0], c[1], c[2], c[3], dt)
        p += 1
    return x, v


@wp.kernel
def integrate_symplectic_checked(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    dt: float,
    age: wp.array(dtype=float),
    lifetime: wp.array(dtype=float),
    status: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    plane_params: wp.array(dtype=wp.vec4),
):
    """Symplectic Euler fused with the leading plane contacts (:func:`fused_planes`),
    ageing and the NaN check (:func:`age_and_check`): one pass."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0:
        return
    fi = f[i]
    w = inv_mass[i]
    vn = v[i] + fi * (w * dt)
    xn = x[i] + vn * dt
    xn, vn = fused_planes(i, xn, vn, w, radius, planes, plane_params, dt)
    v[i] = vn
    x[i] = xn
    age_and_check(i, xn, vn, age, lifetime, alive, dt, status)


@wp.kernel
def integrate_forward_euler_checked(
    first: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    dt: float,
    age: wp.array(dtype=float),
    lifetime: wp.array(dtype=float),
    status: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    plane_params: wp.array(dtype=wp.vec4),
):
    """Forward Euler fused with the leading plane contacts (:func:`fused_planes`),
    ageing and the NaN check (:func:`age_and_check`): one pass."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0:
        return
    fi = f[i]
    w = inv_mass[i]
    vo = v[i]
    xn = x[i] + vo * dt
    vn = vo + fi * (w * dt)
    xn, vn = fused_planes(i, xn, vn, w, radius, planes, plane_params, dt)
    v[i] = vn
    x[i] = xn
    age_and_check(i, xn, vn, age, lifetime, alive, dt, status)
