"""Player time stepping and pose blending kernels (CSE169 review, "Animation blending").

Poses are ``[N, D]`` arrays of DOF values; rotations blend as DOF values
(the course's way), optionally along the shortest arc for rotation DOFs.

Every kernel takes ``first`` (its chunk's first character, ``warpanim.parallel.launch``)
and writes only its own characters' entries.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

LOOP_NONE = 0
LOOP_WRAP = 1
LOOP_FREE = 3  # the clock runs on past the ends; channels extrapolate


@wp.kernel
def advance_time(
    first: int,
    time: wp.array(dtype=float),
    speed: wp.array(dtype=float),
    playing: wp.array(dtype=wp.int32),
    loop: wp.array(dtype=wp.int32),
    t0: float,
    t1: float,
    dt: float,
):
    """``t += speed * dt`` while playing; wrap (loop), or clamp and stop at the ends."""
    n = wp.tid() + wp.max(first, 0)
    if playing[n] == 0:
        return
    t = time[n] + speed[n] * dt
    length = t1 - t0
    if loop[n] == LOOP_WRAP and length > 0.0:
        t = t0 + (t - t0) - wp.floor((t - t0) / length) * length
    elif loop[n] != LOOP_FREE and (t > t1 or t < t0):
        t = wp.clamp(t, t0, t1)
        playing[n] = 0
    time[n] = t


@wp.func
def shortest(d: float):
    return d - 6.283185307179586 * wp.round(d / 6.283185307179586)


@wp.kernel
def lerp_poses(
    first: int,
    a: wp.array2d(dtype=float),
    b: wp.array2d(dtype=float),
    t: wp.array(dtype=float),
    wrap: wp.array(dtype=wp.int32),
    out: wp.array2d(dtype=float),
):
    """``out = a + t[n] (b - a)``; DOFs with ``wrap`` take the shortest arc."""
    n, d = wp.tid()
    n += wp.max(first, 0)
    diff = b[n, d] - a[n, d]
    if wrap[d] != 0:
        diff = shortest(diff)
    out[n, d] = a[n, d] + t[n] * diff


@wp.kernel
def axpby_poses(
    first: int,
    a: wp.array2d(dtype=float),
    b: wp.array2d(dtype=float),
    alpha: float,
    beta: float,
    out: wp.array2d(dtype=float),
):
    """``out = alpha a + beta b`` (add: 1, 1; subtract: 1, -1; scale: s, 0)."""
    n, d = wp.tid()
    n += wp.max(first, 0)
    out[n, d] = alpha * a[n, d] + beta * b[n, d]


@wp.kernel
def additive_pose(
    first: int,
    base: wp.array2d(dtype=float),
    layer: wp.array2d(dtype=float),
    ref: wp.array2d(dtype=float),
    weight: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    """``out = base + w[n] (layer - ref)`` (the course's body turn / an additive layer)."""
    n, d = wp.tid()
    n += wp.max(first, 0)
    out[n, d] = base[n, d] + weight[n] * (layer[n, d] - ref[n, d])


@wp.kernel
def clamp_poses(
    first: int,
    a: wp.array2d(dtype=float),
    lo: wp.array(dtype=float),
    hi: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    n, d = wp.tid()
    n += wp.max(first, 0)
    out[n, d] = wp.clamp(a[n, d], lo[d], hi[d])


@wp.kernel
def combine_poses(
    first: int,
    a: wp.array2d(dtype=float),
    b: wp.array2d(dtype=float),
    mask: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    """``out = mask a + (1 - mask) b`` per DOF (1 takes ``a``)."""
    n, d = wp.tid()
    n += wp.max(first, 0)
    m = mask[d]
    out[n, d] = m * a[n, d] + (1.0 - m) * b[n, d]


@wp.kernel
def mirror_poses(
    first: int,
    a: wp.array2d(dtype=float),
    source: wp.array(dtype=wp.int32),
    sign: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    """``out[n, d] = sign[d] * a[n, source[d]]`` (left/right swap with axis flips)."""
    n, d = wp.tid()
    n += wp.max(first, 0)
    out[n, d] = sign[d] * a[n, source[d]]
