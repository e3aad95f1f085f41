"""Chunked CPU launches: one kernel launch split over host threads.

A kernel made for this takes the first index of its chunk as its first argument
and adds it to ``wp.tid()`` (for a 2D/3D launch, to the first coordinate)::

    @wp.kernel
    def integrate(first: int, x: wp.array(dtype=wp.vec3), ...):
        i = wp.tid() + wp.max(first, 0)

(``wp.max(first, 0)``, not ``first``: Warp then knows the index is not negative
and drops its negative-index wrap on every array access, measured 2.9x on a
light kernel.)

``launch(kernel, dim, inputs)`` passes ``first`` itself. On CUDA, and on the CPU
with one thread, it is one ordinary launch with ``first = 0``. On the CPU with
``T`` threads it splits the first dimension into up to ``T`` contiguous chunks
and runs them at once (Warp's CPU launch releases the GIL). Each element is
still computed by exactly the same code from the same inputs, so the output is
bit-identical for any thread count, provided the kernel only writes elements of
its own index range: a kernel that scatters with ``wp.atomic_add`` must stay on
one thread (Warp's CPU atomics are not atomic across host threads; see
``tests/test_parallel.py``), or be rewritten as a gather.

Small launches stay on one thread: the caller gives ``cost_ns``, the kernel's
cost per element measured on the build machine, and a launch is split only into
chunks of at least ``MIN_CHUNK_US`` of work (a hand-off to the native workers of
:mod:`warpanim.parallel.native` costs about 15 us here, a lock-pool hand-off
40-80 us; a smaller chunk saves less than that). Inside a
:class:`warpanim.parallel.ScopedCapture` the hand-off is paid once per replayed
graph instead, so the threshold there is ``MIN_CHUNK_US_GRAPH``.
"""

from __future__ import annotations

import warp as wp

from . import capture as _capture
from . import native as _native
from .chunks import chunk_bounds, first_extent, plan_chunks, sub_dim
from .pool import POOL, threads

# direct launch: a chunk must carry this much work (us). Measured on the 2-core build machine:
# a split of two tiny chunks costs 15 us more than one launch with the native workers
# (warpanim.parallel.native), 40-80 us with the lock pool (non-x86 hosts).
MIN_CHUNK_US = 25.0 if _native.available() else 60.0
MIN_CHUNK_US_GRAPH = 5.0  # captured phase: barrier + imbalance cost per chunk (us)


def launch(kernel, dim, inputs, device=None, cost_ns: float = 20.0) -> None:
    """Launch ``kernel(first, *inputs)`` over ``dim``, split over CPU threads when it pays.

    ``cost_ns``: the kernel's measured cost per element on one CPU core (ns), used
    only to decide whether to split. Results do not depend on the split.
    """
    dev = wp.get_device(device)
    if dev.is_cpu:
        cap = _capture.active()
        if cap is not None and cap.device == dev:
            n = plan_chunks(dim, cost_ns, cap.nthreads, MIN_CHUNK_US_GRAPH)
            if n > 1:
                cap.phase(kernel, dim, chunk_bounds(first_extent(dim), n), inputs)
                return
        elif not _capture.foreign_capture(dev):
            n = plan_chunks(dim, cost_ns, threads(), MIN_CHUNK_US)
            if n > 1:
                bounds = chunk_bounds(first_extent(dim), n)
                if _native.available() and _native.TEAM.can_serve(n):
                    s, e = bounds[0]
                    cmd0 = wp.launch(kernel, sub_dim(dim, s, e), inputs=[s, *inputs], device=dev, record_cmd=True)
                    _native.TEAM.run(cmd0, [(s, sub_dim(dim, s, e)) for s, e in bounds])
                    return
                cmds = [
                    wp.launch(kernel, sub_dim(dim, s, e), inputs=[s, *inputs], device=dev, record_cmd=True)
                    for s, e in bounds
                ]
                POOL.run([c.launch for c in cmds])
                return
    wp.launch(kernel, dim, inputs=[0, *inputs], device=dev)


class Recorded:
    """A split launch packed once and run many times, changing only some scalars.

    ``Recorded(kernel, inputs, device, cost_ns)`` records ``kernel(first, *inputs)``
    (``wp.launch(..., record_cmd=True)``); :meth:`run` sets the inputs named by index
    (``run(dim, {1: start, 2: count})``: input 1 and 2 of ``inputs``) and launches over
    ``dim``, split as :func:`launch` splits. Packing a launch's arguments (several
    ``wp.struct`` bundles) costs tens of microseconds in Python; a solver that launches
    the same kernel a hundred times a step with new offsets (the rigid contact solver's
    colours) pays it once. Inside a :class:`warpanim.parallel.ScopedCapture`, or any
    graph capture, it falls back to :func:`launch`.
    """

    def __init__(self, kernel, inputs, device=None, cost_ns: float = 20.0):
        self.kernel, self.inputs, self.cost_ns = kernel, list(inputs), cost_ns
        self.device = wp.get_device(device)
        self.cmd = wp.launch(kernel, 1, inputs=[0, *self.inputs], device=self.device, record_cmd=True)

    def run(self, dim: int, changes: dict | None = None) -> None:
        dev, cmd = self.device, self.cmd
        for k, v in (changes or {}).items():
            self.inputs[k] = v
            cmd.set_param_at_index(k + 1, v)
        if dim <= 0:
            return
        if dev.is_cpu and (_capture.active() is not None or _capture.foreign_capture(dev)):
            launch(self.kernel, dim, self.inputs, device=dev, cost_ns=self.cost_ns)
            return
        n = plan_chunks(dim, self.cost_ns, threads(), MIN_CHUNK_US) if dev.is_cpu else 1
        if n > 1 and _native.available() and _native.TEAM.can_serve(n):
            bounds = chunk_bounds(dim, n)
            s, e = bounds[0]
            cmd.set_param_at_index(0, s)
            cmd.set_dim(e - s)
            _native.TEAM.run(cmd, [(s, sub_dim(dim, s, e)) for s, e in bounds])
            return
        if n > 1:
            launch(self.kernel, dim, self.inputs, device=dev, cost_ns=self.cost_ns)
            return
        cmd.set_param_at_index(0, 0)
        cmd.set_dim(dim)
        cmd.launch()
