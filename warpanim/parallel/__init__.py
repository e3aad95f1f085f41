"""Every CPU core: kernel launches split over host threads.

Warp runs a CPU kernel's threads one after another on one core. Here a hot
kernel's launch is split into contiguous index chunks run by a pool of host
threads (:func:`launch`; the workers wait in native code,
:mod:`warpanim.parallel.native`), and graph capture keeps working with the split
(:class:`ScopedCapture`, :func:`capture_launch`): one graph per thread, joined
by spin barriers. CUDA launches are unchanged. The thread count is
``WARPANIM_CPU_THREADS``, default the usable cores; :func:`using_threads`
changes it for a block.
"""

from .capture import ParallelGraph, ScopedCapture, capture_launch
from .chunks import chunk_bounds, plan_chunks
from .launch import MIN_CHUNK_US, MIN_CHUNK_US_GRAPH, Recorded, launch
from .pool import ENV, set_threads, threads, usable_cores, using_threads

__all__ = [
    "ENV",
    "MIN_CHUNK_US",
    "MIN_CHUNK_US_GRAPH",
    "ParallelGraph",
    "Recorded",
    "ScopedCapture",
    "capture_launch",
    "chunk_bounds",
    "launch",
    "plan_chunks",
    "set_threads",
    "threads",
    "usable_cores",
    "using_threads",
]
