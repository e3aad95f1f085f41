"""Direct split launches handed to workers that wait in native code.

A worker of :data:`TEAM` sits in :func:`warpanim.kernels.parallel.native.serve`, a
one-thread kernel that polls its control row and calls each posted chunk's
kernel entry point (``<kernel>_cpu_forward(bounds, args)``) itself, without the
GIL. Posting a chunk is a few stores into that row and the caller polls the
"done" epoch, so a hand-off costs microseconds instead of the two futex wakes
and GIL hand-offs of a lock-based pool (about 80 us median here). A worker idle
for ``IDLE_MS`` returns to Python and blocks on a lock until the next post.

The chunks' arguments are the packed argument struct of the first chunk's
launch, copied with a different ``first``; bounds are Warp's own
``launch_bounds_t``. x86-64 only (the posting stores rely on its store
ordering); elsewhere :func:`available` is False and the lock pool is used.
"""

from __future__ import annotations

import atexit
import ctypes
import platform
import threading
import time
import warnings

import numpy as np
import warp as wp

from ..kernels.parallel import native as _k
from .capture import YIELD

IDLE_MS = 2.0
CAPACITY = 256  # control rows (threads) allocated on first use
_ROW = 8  # posted, done, fn, bounds, args


# Warp releases whose kernel entry points (``<kernel>_cpu_forward(bounds, args)``), packed
# argument structs and ``launch_bounds_t`` this hand-off was tested against; pyproject.toml
# pins the same range. Outside it the lock pool (Warp's public launch API) is used.
TESTED_WARP = ((1, 19), (1, 20))


def _warp_tested() -> bool:
    try:
        major, minor = (int(p) for p in wp.config.version.split(".")[:2])
    except ValueError:
        return False
    return TESTED_WARP[0] <= (major, minor) <= TESTED_WARP[1]


def available() -> bool:
    """Whether the native hand-off may be used on this host: x86-64 and a tested Warp release
    (the start-up check of :meth:`Team.can_serve` still runs before the first use)."""
    return platform.machine().lower() in ("x86_64", "amd64") and _warp_tested()


class _Worker:
    def __init__(self, team, k: int):
        self.team, self.k = team, k
        self.state = threading.Lock()
        self.wake = threading.Lock()
        self.wake.acquire()
        self.sleeping = False
        self.thread = threading.Thread(target=self._run, name=f"warpanim-native-{k}", daemon=True)
        self.thread.start()

    def _run(self):
        t = self.team
        cmd = wp.launch(
            _k.serve,
            1,
            inputs=[t.ctl, self.k, wp.uint64(t.idle_cycles), wp.uint64(YIELD)],
            device="cpu",
            record_cmd=True,
        )
        row = t.rows[self.k]
        while True:
            cmd.launch()  # native: serves posted chunks until idle (or told to stop)
            if t.stopping:
                return
            with self.state:
                if row[0] != row[1]:
                    continue  # posted just as the loop timed out
                self.sleeping = True
            self.wake.acquire()


class Team:
    """Workers 1..n-1 serving native chunk posts (row k of ``ctl`` is worker k's)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.workers: dict[int, _Worker] = {}
        self.ctl = None
        self.rows = None
        self.epoch = 0
        self.idle_cycles = 0
        self.stopping = False
        self.checked: bool | None = None  # the start-up check's verdict, once run

    def stop(self) -> None:
        """Bring every worker out of its native loop (at exit, before Warp unloads the code it runs)."""
        self.stopping = True
        for k, w in self.workers.items():
            self.rows[k][5] = 1
            with w.state:
                if w.sleeping:
                    w.sleeping = False
                    w.wake.release()
        for w in self.workers.values():
            w.thread.join(timeout=1.0)

    def _ensure(self, n: int) -> None:
        if self.ctl is None:  # allocated once: running workers hold views of their rows
            size = max(CAPACITY, n)
            self.ctl = wp.zeros(_ROW * size, dtype=wp.int64, device="cpu")
            view = self.ctl.numpy()
            self.rows = [view[_ROW * k : _ROW * (k + 1)] for k in range(size)]
            self.idle_cycles = int(_calibrate() * IDLE_MS)
        for k in range(1, n):
            if k not in self.workers:
                self.workers[k] = _Worker(self, k)

    def can_serve(self, n: int) -> bool:
        """Whether ``n`` chunks fit the control rows and the hand-off passed its start-up check
        (else the caller uses the lock pool)."""
        if self.stopping:
            return False
        if self.checked is None:
            self.checked = self.self_check()
        return self.checked and n <= (len(self.rows) if self.rows is not None else max(CAPACITY, n))

    def self_check(self, timeout: float = 10.0) -> bool:
        """Split a probe kernel over two workers through the hand-off and compare with the
        expected values; on a mismatch, an error or no answer within ``timeout`` s, warn once
        (one line) and return False, so that CPU launches go through the lock pool."""
        n = 4096
        try:
            out = wp.zeros(n, dtype=wp.int64, device="cpu")
            cmd0 = wp.launch(_k.probe, n // 2, inputs=[0, out, wp.int64(3)], device="cpu", record_cmd=True)
            Team.run(self, cmd0, [(0, n // 2), (n // 2, n - n // 2)], timeout=timeout)
            ok = bool(np.array_equal(out.numpy(), 3 * np.arange(n, dtype=np.int64) + 7))
            reason = "wrong results"
        except Exception as exc:  # an internal of Warp's that moved: never crash a launch over it
            ok, reason = False, f"{type(exc).__name__}: {exc}"
        if not ok:
            warnings.warn(
                f"warpanim.parallel: the native thread hand-off failed its start-up check on Warp "
                f"{wp.config.version} ({reason}); CPU launches split through the lock pool instead",
                RuntimeWarning,
                stacklevel=2,
            )
        return ok

    def run(self, cmd0, chunks, timeout: float | None = None) -> None:
        """Run ``cmd0`` (chunk 0, a recorded ``wp.launch``) here and ``chunks[1:]`` (``(first, dim)``)
        on workers, with ``cmd0``'s arguments and ``first`` replaced. ``timeout`` (s): raise
        TimeoutError if a worker has not answered by then (the start-up check)."""
        with self.lock:
            if self.stopping:
                raise RuntimeError("warpanim.parallel: the native workers have stopped (interpreter exit)")
            self._ensure(len(chunks))
            args0, first_field = _pack(cmd0)
            fn = ctypes.cast(cmd0.hooks.forward, ctypes.c_void_p).value
            keep, woken = [], set()
            self.epoch += 1
            e = self.epoch
            for k, (first, dim) in enumerate(chunks[1:], start=1):
                a = type(args0).from_buffer_copy(args0)
                setattr(a, first_field, first)
                b = wp._src.types.launch_bounds_t(dim)
                keep.append((a, b))
                w, row = self.workers[k], self.rows[k]
                with w.state:
                    row[2] = fn
                    row[3] = ctypes.addressof(b)
                    row[4] = ctypes.addressof(a)
                    row[0] = e
                    if w.sleeping:
                        w.sleeping = False
                        w.wake.release()
                        woken.add(k)
            cmd0.hooks.forward(ctypes.byref(cmd0.params[0]), ctypes.byref(args0))  # chunk 0 here, packed once
            deadline = None if timeout is None else time.perf_counter() + timeout
            for k in range(1, len(chunks)):
                row, spins = self.rows[k], 0
                # a woken worker needs the GIL to get back into its native loop: poll without it
                every = 1 if k in woken else 256
                while row[1] != e:
                    spins += 1
                    if spins % every == 0:
                        time.sleep(0)
                        if deadline is not None and time.perf_counter() > deadline:
                            raise TimeoutError(f"worker {k} did not answer within {timeout} s")
            del keep


def _pack(cmd):
    """The argument struct Warp's ``invoke`` would pass for ``cmd`` and the name of its ``first`` field."""
    kernel, params = cmd.kernel, cmd.params
    fields = [(arg.label, type(params[1 + i])) for i, arg in enumerate(kernel.adj.args)]
    key = tuple(fields)
    cache = kernel.__dict__.setdefault("_warpanim_args_struct", {})
    S = cache.get(key)
    if S is None:
        S = cache[key] = type("ArgsStruct", (ctypes.Structure,), {"_fields_": fields})
    a = S()
    for i, (name, _) in enumerate(fields):
        setattr(a, name, params[1 + i])
    return a, fields[0][0]


_rate = None


def _calibrate() -> int:
    """Cycle-counter ticks per millisecond (rdtsc on x86), measured once."""
    global _rate
    if _rate is None:
        out = wp.zeros(1, dtype=wp.uint64, device="cpu")
        wp.launch(_k.read_cycles, 1, inputs=[out], device="cpu")
        c0, t0 = int(out.numpy()[0]), time.perf_counter()
        time.sleep(0.02)
        wp.launch(_k.read_cycles, 1, inputs=[out], device="cpu")
        c1, t1 = int(out.numpy()[0]), time.perf_counter()
        _rate = max(1, int((c1 - c0) / ((t1 - t0) * 1e3)))
    return _rate


TEAM = Team()
atexit.register(TEAM.stop)  # registered after Warp's own exit hook, so it runs first
