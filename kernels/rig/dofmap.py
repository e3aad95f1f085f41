"""DOF mapping: drivers from virtual DOFs to real DOFs, blend-shape weights and parameters.

(CSE169 review, "DOF mapping".) A per-instance slot vector holds the inputs
followed by every output; drivers run in order, each reading one slot,
applying a linear map or a piecewise-linear curve (set-driven key), clamping,
and setting, adding to or multiplying one output slot. Chains of drivers
build expressions.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

OP_LINEAR = 0
OP_CURVE = 1
MODE_SET = 0
MODE_ADD = 1
MODE_MUL = 2


@wp.func
def eval_curve(x: float, keys_x: wp.array(dtype=float), keys_y: wp.array(dtype=float), start: int, count: int):
    """Piecewise-linear through ``count`` keys from ``start``; constant beyond the ends."""
    if x <= keys_x[start]:
        return keys_y[start]
    last = start + count - 1
    if x >= keys_x[last]:
        return keys_y[last]
    y = keys_y[last]
    k = int(start)
    k_end = last
    while k < k_end:
        if x < keys_x[k + 1]:
            u = (x - keys_x[k]) / (keys_x[k + 1] - keys_x[k])
            y = keys_y[k] + u * (keys_y[k + 1] - keys_y[k])
            break
        k += 1
    return y


@wp.kernel
def evaluate_drivers(
    first: int,
    inputs: wp.array2d(dtype=float),
    defaults: wp.array(dtype=float),
    src: wp.array(dtype=wp.int32),
    dst: wp.array(dtype=wp.int32),
    op: wp.array(dtype=wp.int32),
    mode: wp.array(dtype=wp.int32),
    gain: wp.array(dtype=float),
    offset: wp.array(dtype=float),
    lo: wp.array(dtype=float),
    hi: wp.array(dtype=float),
    key_start: wp.array(dtype=wp.int32),
    key_count: wp.array(dtype=wp.int32),
    keys_x: wp.array(dtype=float),
    keys_y: wp.array(dtype=float),
    num_drivers: int,
    slots: wp.array2d(dtype=float),
    num_dofs: int,
    dofs: wp.array2d(dtype=float),
    num_morphs: int,
    morphs: wp.array2d(dtype=float),
    num_params: int,
    params: wp.array2d(dtype=float),
):
    """Fill ``slots[n] = [inputs[n], defaults]``, run every driver in order, then copy the
    outputs to ``dofs``, ``morphs`` and ``params`` (``[N, count]`` each) for character
    ``n = first + tid`` (``warpanim.parallel.launch``; a thread touches only its own rows)."""
    n = wp.tid() + wp.max(first, 0)
    ni = inputs.shape[1]
    i = int(0)
    i_end = ni
    while i < i_end:
        slots[n, i] = inputs[n, i]
        i += 1
    o = int(0)
    o_end = defaults.shape[0]
    while o < o_end:
        slots[n, ni + o] = defaults[o]
        o += 1
    d = int(0)
    d_end = num_drivers
    while d < d_end:
        x = slots[n, src[d]]
        y = float(0.0)
        if op[d] == OP_LINEAR:
            y = gain[d] * x + offset[d]
        else:
            y = gain[d] * eval_curve(x, keys_x, keys_y, key_start[d], key_count[d]) + offset[d]
        y = wp.clamp(y, lo[d], hi[d])
        t = dst[d]
        if mode[d] == MODE_ADD:
            y = slots[n, t] + y
        elif mode[d] == MODE_MUL:
            y = slots[n, t] * y
        slots[n, t] = y
        d += 1
    for k in range(num_dofs):
        dofs[n, k] = slots[n, ni + k]
    for k in range(num_morphs):
        morphs[n, k] = slots[n, ni + num_dofs + k]
    for k in range(num_params):
        params[n, k] = slots[n, ni + num_dofs + num_morphs + k]


@wp.kernel
def split_outputs(
    first: int,
    slots: wp.array2d(dtype=float),
    col: int,
    out: wp.array2d(dtype=float),
):
    """``out[n, k] = slots[n, col + k]`` for rows ``n = first + tid``: one column group."""
    n, k = wp.tid()
    n += wp.max(first, 0)
    out[n, k] = slots[n, col + k]
