"""Device selection: ``"cuda:0"`` when present, otherwise ``"cpu"``."""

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
