"""Kernels of the semi-implicit backward-Euler step for spring-damper systems
(Baraff & Witkin 1998, "Large steps in cloth simulation", eqs. 15-18).

One linearised backward-Euler step solves

    (M - h df/dv - h^2 df/dx) dv = h (f0 + h df/dx v0)

for the velocity change dv with preconditioned conjugate gradients, then sets
``v = v0 + dv`` and ``x = x0 + h v``. For a spring from particle a to b with
``d = x_b - x_a``, ``l = |d|``, ``e = d / l`` the force on a is
``f_a = (k_s (l - l0) + k_d (v_b - v_a) . e) e`` and its blocks are

    df_a/dx_b = K_x = k_s (e e^T + max(0, 1 - l0 / l) (I - e e^T))
    df_a/dv_b = K_v = k_d e e^T,

with ``df_a/dx_a = -K_x`` and ``df_a/dv_a = -K_v`` (the transverse term is
clamped at 0 for compressed springs so the matrix stays positive definite,
Choi & Ko 2002). With ``K = h K_v + h^2 K_x`` per spring the system matrix
is ``A = M + sum_s L_s (x) K_s`` (a spring's graph Laplacian), so
``(A p)_a = m_a p_a + sum K (p_a - p_b)``. Pinned and dead particles are
filtered (their dv stays 0, Baraff & Witkin section 5.3), and the
preconditioner is the inverse of A's 3x3 block diagonal.

Springs use the grouped-by-one-end (CSR) layout of
:func:`warpanim.kernels.sim.particles.forces.spring_dampers`. CG runs a fixed number of
iterations so the whole step can be captured in a graph; the scalars of
iteration k live in ``scal[3 k .. 3 k + 2]`` (``r.z``, ``p.Ap``).
"""

import warp as wp

from .integrators import age_and_check, fused_planes

wp.set_module_options({"enable_backward": False})


@wp.func
def free(i: int, inv_mass: wp.array(dtype=float), alive: wp.array(dtype=wp.int32)):
    """1.0 for a particle CG may move, 0.0 for a pinned or dead one (the filter S)."""
    if alive[i] == 0 or inv_mass[i] == 0.0:
        return 0.0
    return 1.0


@wp.kernel
def spring_jacobians(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    owner: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    other: wp.array(dtype=wp.int32),
    params: wp.array(dtype=wp.vec3),
    h: float,
    k_blocks: wp.array(dtype=wp.mat33),
    diag: wp.array(dtype=wp.mat33),
    b: wp.array(dtype=wp.vec3),
):
    """Per spring ``K = h K_v + h^2 K_x``; adds K to both ends' diagonal blocks and
    ``h^2 K_x (v_b - v_a)`` (the ``h^2 df/dx v0`` term) to the right-hand side."""
    o = wp.tid()
    a = owner[o]
    xa = x[a]
    va = v[a]
    acc = wp.vec3(0.0)
    dacc = wp.mat33(0.0)
    s = int(start[o])
    s_end = start[o + 1]
    while s < s_end:
        j = other[s]
        p = params[s]
        d = x[j] - xa
        l = wp.length(d)
        kb = wp.mat33(0.0)
        if l > 1.0e-12:
            e = d / l
            ee = wp.outer(e, e)
            t = wp.max(0.0, 1.0 - p[0] / l)
            kx = p[1] * (ee + t * (wp.identity(n=3, dtype=float) - ee))
            kb = h * p[2] * ee + h * h * kx
            rhs = h * h * (kx * (v[j] - va))
            acc += rhs
            wp.atomic_sub(b, j, rhs)
            wp.atomic_add(diag, j, kb)
            dacc += kb
        k_blocks[s] = kb
        s += 1
    wp.atomic_add(b, a, acc)
    wp.atomic_add(diag, a, dacc)


@wp.kernel
def cg_start(
    f: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    h: float,
    b: wp.array(dtype=wp.vec3),
    diag: wp.array(dtype=wp.mat33),
    dv: wp.array(dtype=wp.vec3),
    r: wp.array(dtype=wp.vec3),
    pinv: wp.array(dtype=wp.mat33),
    p: wp.array(dtype=wp.vec3),
    ap: wp.array(dtype=wp.vec3),
    scal: wp.array(dtype=float),
):
    """``r = S (h f0 + b)`` (dv = 0), the block-Jacobi preconditioner, ``p = z = P^-1 r``,
    ``Ap`` primed with ``M p``; accumulates ``r.z`` and ``p.M p`` for iteration 0."""
    i = wp.tid()
    w = free(i, inv_mass, alive)
    dv[i] = wp.vec3(0.0)
    m = mass[i]
    pi = wp.inverse(diag[i] + m * wp.identity(n=3, dtype=float))
    pinv[i] = pi
    ri = w * (h * f[i] + b[i])
    r[i] = ri
    z = w * (pi * ri)
    p[i] = z
    ap[i] = m * z
    wp.atomic_add(scal, 0, wp.dot(ri, z))
    wp.atomic_add(scal, 1, m * wp.dot(z, z))


@wp.kernel
def cg_matvec(
    p: wp.array(dtype=wp.vec3),
    owner: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    other: wp.array(dtype=wp.int32),
    k_blocks: wp.array(dtype=wp.mat33),
    k: int,
    ap: wp.array(dtype=wp.vec3),
    scal: wp.array(dtype=float),
):
    """``Ap += sum_s K (p_a - p_b)`` at both ends (Ap holds ``M p`` already) and
    ``p.Ap += sum_s (p_a - p_b)^T K (p_a - p_b)``."""
    o = wp.tid()
    a = owner[o]
    pa = p[a]
    acc = wp.vec3(0.0)
    quad = float(0.0)
    s = int(start[o])
    s_end = start[o + 1]
    while s < s_end:
        j = other[s]
        dp = pa - p[j]
        kd = k_blocks[s] * dp
        acc += kd
        wp.atomic_sub(ap, j, kd)
        quad += wp.dot(dp, kd)
        s += 1
    wp.atomic_add(ap, a, acc)
    wp.atomic_add(scal, 3 * k + 1, quad)


@wp.kernel
def cg_update(
    inv_mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    p: wp.array(dtype=wp.vec3),
    ap: wp.array(dtype=wp.vec3),
    pinv: wp.array(dtype=wp.mat33),
    k: int,
    dv: wp.array(dtype=wp.vec3),
    r: wp.array(dtype=wp.vec3),
    z: wp.array(dtype=wp.vec3),
    scal: wp.array(dtype=float),
):
    """``alpha = r.z / p.Ap``; ``dv += alpha p``, ``r -= alpha A p``, ``z = S P^-1 r``;
    accumulates the new ``r.z`` for iteration k + 1."""
    i = wp.tid()
    pap = scal[3 * k + 1]
    alpha = float(0.0)
    if pap > 0.0:
        alpha = scal[3 * k] / pap
    w = free(i, inv_mass, alive)
    dv[i] = dv[i] + alpha * p[i]
    ri = w * (r[i] - alpha * ap[i])
    r[i] = ri
    zi = w * (pinv[i] * ri)
    z[i] = zi
    wp.atomic_add(scal, 3 * (k + 1), wp.dot(ri, zi))


@wp.kernel
def cg_direction(
    mass: wp.array(dtype=float),
    z: wp.array(dtype=wp.vec3),
    k: int,
    p: wp.array(dtype=wp.vec3),
    ap: wp.array(dtype=wp.vec3),
    scal: wp.array(dtype=float),
):
    """``beta = r.z_new / r.z``; ``p = z + beta p``; prime ``Ap = M p`` and ``p.M p``
    for iteration k + 1."""
    i = wp.tid()
    rz = scal[3 * k]
    beta = float(0.0)
    if rz > 0.0:
        beta = scal[3 * (k + 1)] / rz
    pn = z[i] + beta * p[i]
    p[i] = pn
    m = mass[i]
    ap[i] = m * pn
    wp.atomic_add(scal, 3 * (k + 1) + 1, m * wp.dot(pn, pn))


@wp.kernel
def implicit_finish(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    dv: wp.array(dtype=wp.vec3),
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
    """``v = v0 + dv``, ``x = x0 + h v``, then the leading plane contacts, ageing and
    the NaN check, as the explicit integrators do."""
    i = wp.tid()
    if alive[i] == 0:
        return
    vn = v[i] + dv[i]
    xn = x[i] + vn * dt
    xn, vn = fused_planes(i, xn, vn, inv_mass[i], radius, planes, plane_params, dt)
    v[i] = vn
    x[i] = xn
    age_and_check(i, xn, vn, age, lifetime, alive, dt, status)
