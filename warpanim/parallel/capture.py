"""Graph capture whose parallel launches replay on several CPU threads.

Warp 1.20 captures a CPU graph by recording launches and replays them one after
another on the calling thread. :class:`ScopedCapture` is a drop-in for
``wp.ScopedCapture``: on CUDA, or with one CPU thread, it is exactly Warp's.
With ``T`` CPU threads, each :func:`warpanim.parallel.launch` recorded inside it
becomes a *phase*: thread 0's graph (Warp's own capture, which also holds every
other operation of the block, in order) gets chunk 0, and a graph per extra
thread gets that thread's chunk; a spin barrier (``kernels/parallel/native.py``) after
each phase, and before it when thread 0 ran anything since the last barrier,
keeps every read after the writes it depends on. :func:`capture_launch` replays
the ``T`` graphs at once, one per thread, so a frame costs one worker hand-off
in all instead of one per launch.
"""

from __future__ import annotations

import threading
from functools import partial

import warp as wp

from ..errors import WarpanimError
from ..kernels.parallel import native as _k
from .chunks import sub_dim
from .pool import POOL, threads

_active = threading.local()


def active():
    """The :class:`ScopedCapture` recording on this thread, or None."""
    return getattr(_active, "capture", None)


def foreign_capture(device) -> bool:
    """True while a plain ``wp.ScopedCapture`` records on ``device`` (launches must stay single)."""
    rt = wp._src.context.runtime
    cap = getattr(rt, "_apic_capture", None)
    return cap is not None and device.is_cpu


def _yield_address() -> int:
    """The C library's ``sched_yield`` (0 where there is none): the barrier's back-off."""
    try:
        import ctypes

        return int(ctypes.cast(ctypes.CDLL(None).sched_yield, ctypes.c_void_p).value or 0)
    except (OSError, AttributeError, TypeError):
        return 0


YIELD = _yield_address()


def _op_count() -> int:
    return int(wp._src.context.runtime._apic_capture.operation_count)


class ParallelGraph:
    """``T`` CPU graphs replayed together, one per thread (thread 0 holds the serial work)."""

    def __init__(self, graphs, flags: wp.array, phases: int):
        self.graphs = graphs
        self.flags = flags
        self.nthreads = len(graphs)
        self.phases = phases
        self._flags = flags.numpy()  # a view: a CPU array's numpy() shares its memory

    def _replay(self, k: int) -> None:
        try:
            wp.capture_launch(self.graphs[k])
        except BaseException:
            self._flags[self.nthreads] = 1  # release the others from their barriers
            raise

    def launch(self) -> None:
        n = self.nthreads
        try:
            POOL.run([partial(self._replay, k) for k in range(n)])
        finally:
            if self._flags[n] or self._flags[n + 1]:
                self._flags[:] = 0
                raise WarpanimError("a parallel CPU graph replay failed on one thread; the frame is incomplete")


class ScopedCapture:
    """``with ScopedCapture(device) as cap: ...``; then ``capture_launch(cap.graph)``."""

    def __init__(self, device=None, force_module_load=False):
        self.device = wp.get_device(device)
        self.force_module_load = force_module_load
        self.nthreads = threads() if self.device.is_cpu else 1
        self.graph = None

    def __enter__(self):
        if self.nthreads > 1:
            if active() is not None:
                raise RuntimeError("parallel graph capture already in progress")
            wp.load_module(_k.barrier.module.name, device=self.device)
            self.flags = wp.zeros(self.nthreads + 2, dtype=wp.int64, device=self.device)
            self.plans = [[] for _ in range(self.nthreads - 1)]
            self.phases = 0
            self._ops_at_barrier = None
        self._cap = wp.ScopedCapture(device=self.device, force_module_load=self.force_module_load)
        self._cap.__enter__()
        if self.nthreads > 1:
            self._ops_at_barrier = _op_count()
            _active.capture = self
        return self

    def __exit__(self, exc_type, exc, tb):
        if self.nthreads > 1:
            _active.capture = None
        self._cap.__exit__(exc_type, exc, tb)
        if exc_type is not None:
            return False
        if self.nthreads == 1 or self.phases == 0:
            self.graph = self._cap.graph
            return False
        graphs = [self._cap.graph]
        for plan in self.plans:
            with wp.ScopedCapture(device=self.device, force_module_load=False) as c:
                for op in plan:
                    op()
            graphs.append(c.graph)
        self.graph = ParallelGraph(graphs, self.flags, self.phases)
        return False

    def phase(self, kernel, dim, bounds, inputs) -> None:
        """Record one chunked launch: chunk 0 now on thread 0, chunk k in thread k's plan."""
        if _op_count() != self._ops_at_barrier:
            self._barrier()
        s, e = bounds[0]
        wp.launch(kernel, sub_dim(dim, s, e), inputs=[s, *inputs], device=self.device)
        for k, plan in enumerate(self.plans, start=1):
            if k < len(bounds):
                s, e = bounds[k]
                plan.append(partial(wp.launch, kernel, sub_dim(dim, s, e), inputs=[s, *inputs], device=self.device))
        self.phases += 1
        self._barrier()

    def _barrier(self) -> None:
        n = self.nthreads
        wp.launch(_k.barrier, 1, inputs=[self.flags, 0, n, YIELD], device=self.device)
        for k, plan in enumerate(self.plans, start=1):
            plan.append(partial(wp.launch, _k.barrier, 1, inputs=[self.flags, k, n, YIELD], device=self.device))
        self._ops_at_barrier = _op_count()


def capture_launch(graph) -> None:
    """Replay a graph from :class:`ScopedCapture` (or a plain Warp graph)."""
    if isinstance(graph, ParallelGraph):
        graph.launch()
    else:
        wp.capture_launch(graph)
