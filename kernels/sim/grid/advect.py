"""Semi-Lagrangian advection on the MAC grid (Stam 1999, "Stable Fluids"): RK2
(midpoint) back-tracing through the staggered velocity, trilinear sampling, and
the MacCormack correction with Selle et al. 2008's clamp to the sampled
neighbours (unconditionally stable, second order where the field is smooth).

Every kernel works on one field given with its stagger ``offset`` (in cells:
``(0, .5, .5)`` for u, ``(.5, .5, .5)`` for a cell-centred scalar), so one
kernel serves u, v, w, density and temperature.
"""

import warp as wp

from .mac import sample, sample_range, velocity_at

wp.set_module_options({"enable_backward": False})


@wp.func
def departure(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    p: wp.vec3,
    h: float,
    dim: int,
):
    """RK2 back-trace of index-space point ``p`` over ``h = dt / dx`` (s/m)."""
    v1 = velocity_at(u, v, w, p, dim)
    mid = p - 0.5 * h * v1
    v2 = velocity_at(u, v, w, mid, dim)
    return p - h * v2


@wp.kernel
def advect(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    src: wp.array3d(dtype=float),
    dst: wp.array3d(dtype=float),
    offset: wp.vec3,
    h: float,
    dim: int,
):
    """``dst(x) = src(x - trace)``: one semi-Lagrangian step of ``src`` (``h = dt / dx``, negative to go back)."""
    i, j, k = wp.tid()
    p = wp.vec3(float(i), float(j), float(k)) + offset
    q = departure(u, v, w, p, h, dim)
    dst[i, j, k] = sample(src, q - offset)


@wp.kernel
def maccormack(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    src: wp.array3d(dtype=float),
    fwd: wp.array3d(dtype=float),
    back: wp.array3d(dtype=float),
    offset: wp.vec3,
    h: float,
    dim: int,
):
    """``back = clamp(fwd + (src - back) / 2)`` to the range ``src`` takes around the departure point."""
    i, j, k = wp.tid()
    p = wp.vec3(float(i), float(j), float(k)) + offset
    q = departure(u, v, w, p, h, dim)
    r = sample_range(src, q - offset)
    val = fwd[i, j, k] + 0.5 * (src[i, j, k] - back[i, j, k])
    if wp.isfinite(val):
        val = wp.clamp(val, r[0], r[1])
    back[i, j, k] = val  # a non-finite value passes through (the step check must see it)
