"""Device selection: ``"cuda:0"`` when present, otherwise ``"cpu"``; the active ``wp.Tape``."""

from __future__ import annotations

import warp as wp

wp.config.log_level = 30  # keep Warp's start-up and compile chatter quiet


def resolve_device(device=None) -> wp.context.Device:
    """Return the Warp device for ``device`` (None picks the default).

    The default is the first CUDA device when one is present, else the CPU.
    """
    if device is None:
        wp.init()
        return wp.get_device("cuda:0" if wp.get_cuda_device_count() > 0 else "cpu")
    return wp.get_device(device)


def active_tape():
    """The ``wp.Tape`` recording now, or None (in-place kernels refuse to be recorded)."""
    try:
        from warp._src import context
    except ImportError:  # warp before 1.10
        from warp import context
    runtime = context.runtime  # read each time: Warp binds it on init
    return None if runtime is None else runtime.tape
