"""Batched keyframe-channel evaluation: ``[instances x channels]`` at per-instance times.

Spans are cubic Hermite curves with precomputed coefficients ``(a, b, c, d)``
(``x = ((a u + b) u + c) u + d``, Horner). Extrapolation modes match
:mod:`warpanim.anim.channel`: 0 constant, 1 linear, 2 cycle,
3 cycle_offset, 4 bounce. Several clips can share one launch: instance n
plays clip ``clip_of[n]``, whose channels start at ``channel_base[clip]``.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

CONSTANT = 0
LINEAR = 1
CYCLE = 2
CYCLE_OFFSET = 3
BOUNCE = 4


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


@wp.kernel
def evaluate_channels(
    instance_time: wp.array(dtype=float),
    clip_of: wp.array(dtype=wp.int32),
    channel_base: wp.array(dtype=wp.int32),
    key_start: wp.array(dtype=wp.int32),
    key_count: wp.array(dtype=wp.int32),
    key_time: wp.array(dtype=float),
    key_value: wp.array(dtype=float),
    coef: wp.array(dtype=wp.vec4),
    slope_before: wp.array(dtype=float),
    slope_after: wp.array(dtype=float),
    mode_before: wp.array(dtype=wp.int32),
    mode_after: wp.array(dtype=wp.int32),
    use_cache: int,
    span_cache: wp.array2d(dtype=wp.int32),
    want_derivative: int,
    values: wp.array2d(dtype=float),
    derivatives: wp.array2d(dtype=float),
):
    """``values[n, c]`` (and ``derivatives[n, c]``) of channel c of instance n's clip."""
    n, c = wp.tid()
    ch = channel_base[clip_of[n]] + c
    start = key_start[ch]
    count = key_count[ch]
    t = instance_time[n]
    if count == 1:
        values[n, c] = key_value[start]
        if want_derivative != 0:
            derivatives[n, c] = 0.0
        return
    t0 = key_time[start]
    t1 = key_time[start + count - 1]
    mode = int(-1)
    if t < t0:
        mode = mode_before[ch]
    elif t > t1:
        mode = mode_after[ch]
    if mode == CONSTANT:
        k = start
        if t > t1:
            k = start + count - 1
        values[n, c] = key_value[k]
        if want_derivative != 0:
            derivatives[n, c] = 0.0
        return
    if mode == LINEAR:
        k = start
        v = slope_before[ch]
        if t > t1:
            k = start + count - 1
            v = slope_after[ch]
        values[n, c] = key_value[k] + v * (t - key_time[k])
        if want_derivative != 0:
            derivatives[n, c] = v
        return
    shift = float(0.0)
    sign = float(1.0)
    if mode >= CYCLE:
        span_len = t1 - t0
        r = wp.floor((t - t0) / span_len)
        u = (t - t0) - r * span_len
        t = t0 + u
        if mode == CYCLE_OFFSET:
            shift = r * (key_value[start + count - 1] - key_value[start])
        if mode == BOUNCE:
            if int(r) % 2 != 0:
                t = t1 - u
                sign = -1.0
    guess = int(-1)
    if use_cache != 0:
        guess = span_cache[n, c]
    s = find_span(key_time, start, count, t, guess)
    if use_cache != 0:
        span_cache[n, c] = s
    k = start + s
    a = coef[k]
    dt = key_time[k + 1] - key_time[k]
    uu = (t - key_time[k]) / dt
    values[n, c] = ((a[0] * uu + a[1]) * uu + a[2]) * uu + a[3] + shift
    if want_derivative != 0:
        derivatives[n, c] = sign * ((3.0 * a[0] * uu + 2.0 * a[1]) * uu + a[2]) / dt
