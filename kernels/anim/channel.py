"""Batched keyframe-channel evaluation: ``[instances x channels]`` at per-instance times.

Spans are cubic Hermite curves with precomputed coefficients ``(a, b, c, d)``
(``x = ((a u + b) u + c) u + d``, Horner). Extrapolation modes match
:mod:`warpanim.anim.channel`: 0 constant, 1 linear, 2 cycle,
3 cycle_offset, 4 bounce. Several clips can share one launch: instance n
plays clip ``clip_of[n]``, whose channels start at ``channel_base[clip]``.

Keyframe clips and baked clips share this kernel: a baked clip's channels
are linear spans (``a = b = 0``) between uniformly spaced keys, flagged
``uniform`` so the span index comes from ``(t - t0) / dt`` instead of a
search (then checked against the key times like any guess, so the result is
the search's).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

CONSTANT = 0
LINEAR = 1
CYCLE = 2
CYCLE_OFFSET = 3
BOUNCE = 4


vec6 = wp.types.vector(length=6, dtype=float)
vec5i = wp.types.vector(length=5, dtype=wp.int32)


@wp.func
def find_span(times: wp.array(dtype=float), start: int, count: int, t: float, guess: int):
    """Span index s (0..count-2) with ``times[start+s] <= t < times[start+s+1]``.

    Tries the cached ``guess`` and its successor first (time moving forward),
    then binary search.
    """
    last = count - 2
    if guess >= 0 and guess <= last:
        if times[start + guess] <= t and (t < times[start + guess + 1] or guess == last):
            return guess
        if guess < last and times[start + guess + 1] <= t and (t < times[start + guess + 2] or guess + 1 == last):
            return guess + 1
    lo = int(0)
    hi = last
    while lo < hi:
        mid = (lo + hi + 1) / 2
        if times[start + mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    return lo


@wp.func
def eval_channel(
    t: float,
    guess: int,
    ii: vec5i,
    fi: vec6,
    key_time: wp.array(dtype=float),
    coef: wp.array(dtype=wp.vec4),
    inv_dt: wp.array(dtype=float),
):
    """``(value, d/dt, span)`` of one channel at time ``t`` (span -1 outside the keys).

    ``ii = (first key, key count, mode before, mode after, uniform keys)``,
    ``fi = (t_first, t_last, p_first, p_last, slope before, slope after)``.
    """
    start = ii[0]
    count = ii[1]
    if count == 1:
        return fi[2], 0.0, -1
    t0 = fi[0]
    t1 = fi[1]
    mode = int(-1)
    if t < t0:
        mode = ii[2]
    elif t > t1:
        mode = ii[3]
    if mode == CONSTANT:
        if t > t1:
            return fi[3], 0.0, -1
        return fi[2], 0.0, -1
    if mode == LINEAR:
        if t > t1:
            return fi[3] + fi[5] * (t - t1), fi[5], -1
        return fi[2] + fi[4] * (t - t0), fi[4], -1
    shift = float(0.0)
    sign = float(1.0)
    if mode >= CYCLE:
        span_len = t1 - t0
        r = wp.floor((t - t0) / span_len)
        u = (t - t0) - r * span_len
        t = t0 + u
        if mode == CYCLE_OFFSET:
            shift = r * (fi[3] - fi[2])
        if mode == BOUNCE:
            if int(r) % 2 != 0:
                t = t1 - u
                sign = -1.0
    if ii[4] != 0:
        guess = wp.min(int((t - t0) * inv_dt[start]), count - 2)
    s = find_span(key_time, start, count, t, guess)
    k = start + s
    a = coef[k]
    h = inv_dt[k]
    uu = (t - key_time[k]) * h
    value = ((a[0] * uu + a[1]) * uu + a[2]) * uu + a[3] + shift
    deriv = sign * ((3.0 * a[0] * uu + 2.0 * a[1]) * uu + a[2]) * h
    return value, deriv, s


@wp.kernel
def evaluate_channels(
    first: int,
    instance_time: wp.array(dtype=float),
    clip_of: wp.array(dtype=wp.int32),
    channel_base: wp.array(dtype=wp.int32),
    info_i: wp.array(dtype=vec5i),
    info_f: wp.array(dtype=vec6),
    key_time: wp.array(dtype=float),
    coef: wp.array(dtype=wp.vec4),
    inv_dt: wp.array(dtype=float),
    use_cache: int,
    span_cache: wp.array2d(dtype=wp.int32),
    want_derivative: int,
    block: int,
    blocks: int,
    values: wp.array2d(dtype=float),
    derivatives: wp.array2d(dtype=float),
):
    """``values[n, c]`` (and ``derivatives[n, c]``) of channel c of instance n's clip.

    Each thread does ``block`` consecutive channels of one instance (all of
    them on the CPU, where Warp's per-thread cost dominates; one on CUDA). ``first`` is the
    chunk's first thread (``warpanim.parallel.launch``); a thread writes only its own entries.
    """
    tid = wp.tid() + wp.max(first, 0)
    n = tid / blocks
    c0 = (tid - n * blocks) * block
    c1 = wp.min(c0 + block, values.shape[1])
    base = channel_base[clip_of[n]]
    t = instance_time[n]
    c = int(c0)
    c_end = c1
    while c < c_end:
        guess = int(-1)
        if use_cache != 0:
            guess = span_cache[n, c]
        v, dv, s = eval_channel(t, guess, info_i[base + c], info_f[base + c], key_time, coef, inv_dt)
        values[n, c] = v
        if want_derivative != 0:
            derivatives[n, c] = dv
        if use_cache != 0 and s >= 0:
            span_cache[n, c] = s
        c += 1
