"""Batched animation state machines: every character has its own state and clocks.

Per character: ``state``, ``state_time``, ``prev`` (the state being blended
out, -1 when none), ``prev_time``, ``blend_elapsed``, ``blend_duration``.
Transitions come from a table ``event_target[state, event]`` (-1: none) and
exit-time transitions ``exit_target[state]`` that fire when a one-shot
state's clip has played to its end.

Every kernel takes ``first`` (its chunk's first character, ``warpanim.parallel.launch``);
character n's thread writes only character n's entries.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def begin(
    n: int,
    dst: int,
    duration: float,
    overflow: float,
    state: wp.array(dtype=wp.int32),
    state_time: wp.array(dtype=float),
    prev: wp.array(dtype=wp.int32),
    prev_time: wp.array(dtype=float),
    blend_elapsed: wp.array(dtype=float),
    blend_duration: wp.array(dtype=float),
):
    # an interrupted blend restarts from the state it was heading to
    prev[n] = state[n]
    prev_time[n] = state_time[n]
    state[n] = dst
    state_time[n] = overflow
    blend_elapsed[n] = overflow
    blend_duration[n] = duration


@wp.kernel
def apply_events(
    first: int,
    events: wp.array(dtype=wp.int32),
    num_events: int,
    event_target: wp.array(dtype=wp.int32),
    event_duration: wp.array(dtype=float),
    state: wp.array(dtype=wp.int32),
    state_time: wp.array(dtype=float),
    prev: wp.array(dtype=wp.int32),
    prev_time: wp.array(dtype=float),
    blend_elapsed: wp.array(dtype=float),
    blend_duration: wp.array(dtype=float),
    fired: wp.array(dtype=wp.int32),
):
    """Apply character n's queued event (-1: none) if its state has a transition for it."""
    n = wp.tid() + wp.max(first, 0)
    e = events[n]
    if e < 0:
        return
    k = state[n] * num_events + e
    dst = event_target[k]
    if dst < 0:
        return
    begin(n, dst, event_duration[k], 0.0, state, state_time, prev, prev_time, blend_elapsed, blend_duration)
    fired[n] = fired[n] + 1


@wp.kernel
def advance_states(
    first: int,
    dt: float,
    state_length: wp.array(dtype=float),
    exit_target: wp.array(dtype=wp.int32),
    exit_duration: wp.array(dtype=float),
    state: wp.array(dtype=wp.int32),
    state_time: wp.array(dtype=float),
    prev: wp.array(dtype=wp.int32),
    prev_time: wp.array(dtype=float),
    blend_elapsed: wp.array(dtype=float),
    blend_duration: wp.array(dtype=float),
    fired: wp.array(dtype=wp.int32),
):
    """Advance the clocks; fire exit-time transitions (at most a few per frame)."""
    n = wp.tid() + wp.max(first, 0)
    state_time[n] = state_time[n] + dt
    if prev[n] >= 0:
        prev_time[n] = prev_time[n] + dt
        blend_elapsed[n] = blend_elapsed[n] + dt
        if blend_elapsed[n] >= blend_duration[n]:
            prev[n] = -1
    for _ in range(4):
        s = state[n]
        dst = exit_target[s]
        if dst < 0 or state_time[n] < state_length[s]:
            break
        over = state_time[n] - state_length[s]
        state_time[n] = state_length[s]
        begin(n, dst, exit_duration[s], over, state, state_time, prev, prev_time, blend_elapsed, blend_duration)
        fired[n] = fired[n] + 1


@wp.kernel
def state_clips(
    first: int,
    state: wp.array(dtype=wp.int32),
    state_time: wp.array(dtype=float),
    prev: wp.array(dtype=wp.int32),
    prev_time: wp.array(dtype=float),
    blend_elapsed: wp.array(dtype=float),
    blend_duration: wp.array(dtype=float),
    clip_a: wp.array(dtype=wp.int32),
    clip_b: wp.array(dtype=wp.int32),
    clip_start: wp.array(dtype=float),
    clip_length: wp.array(dtype=float),
    looping: wp.array(dtype=wp.int32),
    param: wp.array(dtype=float),
    uses_param: wp.array(dtype=wp.int32),
    fixed_weight: wp.array(dtype=float),
    # outputs: 4 clip slots per character (current a/b, previous a/b), their times and weights
    slot_clip: wp.array(dtype=wp.int32),
    slot_time: wp.array(dtype=float),
    weights: wp.array2d(dtype=float),
):
    """Which clips to sample for character n, at what times, and the blend weights.

    ``weights[n] = [w_b(current), w_b(previous), w(current vs previous)]``.
    """
    n = wp.tid() + wp.max(first, 0)
    count = slot_clip.shape[0] / 4
    for side in range(2):
        s = state[n]
        t = state_time[n]
        if side == 1:
            if prev[n] >= 0:
                s = prev[n]
                t = prev_time[n]
        length = clip_length[s]
        if looping[s] != 0 and length > 0.0:
            t = t - wp.floor(t / length) * length
        else:
            t = wp.clamp(t, 0.0, length)
        wb = fixed_weight[s]
        if uses_param[s] != 0:
            wb = wp.clamp(param[n], 0.0, 1.0)
        slot_clip[(2 * side) * count + n] = clip_a[s]
        slot_clip[(2 * side + 1) * count + n] = clip_b[s]
        slot_time[(2 * side) * count + n] = clip_start[s] + t
        slot_time[(2 * side + 1) * count + n] = clip_start[s] + t
        weights[n, side] = wb
    w = float(1.0)
    if prev[n] >= 0 and blend_duration[n] > 0.0:
        u = wp.clamp(blend_elapsed[n] / blend_duration[n], 0.0, 1.0)
        w = u * u * (3.0 - 2.0 * u)
    weights[n, 2] = w


@wp.kernel
def mix_slots(
    first: int,
    sampled: wp.array2d(dtype=float),
    weights: wp.array2d(dtype=float),
    count: int,
    out: wp.array2d(dtype=float),
):
    """``out = lerp(lerp(prev_a, prev_b, w1), lerp(cur_a, cur_b, w0), w2)`` per DOF."""
    n, d = wp.tid()
    n += wp.max(first, 0)
    ca = sampled[n, d]
    cb = sampled[count + n, d]
    pa = sampled[2 * count + n, d]
    pb = sampled[3 * count + n, d]
    cur = ca + weights[n, 0] * (cb - ca)
    pre = pa + weights[n, 1] * (pb - pa)
    out[n, d] = pre + weights[n, 2] * (cur - pre)
