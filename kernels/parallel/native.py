"""A spin barrier for CPU graphs replayed on several threads (warpanim.parallel).

Warp's CPU atomics are plain read-modify-writes (``warp/native/builtin.h``: no
``__atomic`` on the host), so the barrier is written as a native snippet with the
compiler's ``__atomic`` builtins. Each thread ``k`` owns counter ``flags[k]``: it
increments its own counter (release) and waits until every counter has reached
the same value (acquire), so all stores before the barrier on any thread are
visible after it on every thread (Warp's JIT has no inline assembly, so the yield
is a function pointer from the host). ``flags[n]`` is an abort flag set by the host
when a thread failed; a waiting thread then leaves at once and sets
``flags[n + 1]`` so the host can raise instead of hanging.
"""

import warp as wp

_BARRIER = """
    typedef int yield_fn_t(void);  // (Warp defines int(x) as a macro: no "int (" here)
    long long* f = (long long*)flags.data;
    int spins = 0;
    long long mine = __atomic_add_fetch(&f[k], 1LL, __ATOMIC_ACQ_REL);
    for (int j = 0; j < n; ++j) {
        while (__atomic_load_n(&f[j], __ATOMIC_ACQUIRE) < mine) {
            if (__atomic_load_n(&f[n], __ATOMIC_ACQUIRE) != 0) return 1;
            if (++spins < 128) {
#if defined(__x86_64__) || defined(__i386__)
                __builtin_ia32_pause();
#endif
            } else if (yield_fn != 0) {
                // more threads than free cores: give the core to the thread being waited for
                ((yield_fn_t*)yield_fn)();
            }
        }
    }
    return 0;
"""


@wp.func_native(_BARRIER)
def spin_barrier(flags: wp.array(dtype=wp.int64), k: int, n: int, yield_fn: wp.uint64) -> int: ...


@wp.kernel
def barrier(flags: wp.array(dtype=wp.int64), k: int, n: int, yield_fn: wp.uint64):
    """Thread ``k`` of ``n`` waits here until all ``n`` have arrived (launch with dim 1).

    After 128 spins it calls ``yield_fn`` (the address of the C library's
    ``sched_yield``, passed in by the host; 0 for none) on each further spin, so
    more threads than free cores still make progress."""
    if spin_barrier(flags, k, n, yield_fn) != 0:
        flags[n + 1] = wp.int64(1)


_SERVE = """
    typedef void task_fn_t(void*, void*);
    typedef int yield_fn_t(void);
    long long* c = (long long*)ctl.data + 8 * k;
    long long seen = __atomic_load_n(&c[1], __ATOMIC_ACQUIRE);
    unsigned long long t0 = __builtin_readcyclecounter();
    int spins = 0;
    while (true) {
        long long p = __atomic_load_n(&c[0], __ATOMIC_ACQUIRE);
        if (p != seen) {
            ((task_fn_t*)c[2])((void*)c[3], (void*)c[4]);
            seen = p;
            __atomic_store_n(&c[1], p, __ATOMIC_RELEASE);
            t0 = __builtin_readcyclecounter();
            spins = 0;
            continue;
        }
        if (++spins < 128) {
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#endif
        } else {
            if (yield_fn != 0) ((yield_fn_t*)yield_fn)();
            if (__builtin_readcyclecounter() - t0 > idle_cycles) return 0;
            if (__atomic_load_n(&c[5], __ATOMIC_ACQUIRE) != 0) return 0;  // the host is exiting
        }
    }
    return 0;
"""


@wp.func_native(_SERVE)
def serve_tasks(ctl: wp.array(dtype=wp.int64), k: int, idle_cycles: wp.uint64, yield_fn: wp.uint64) -> int: ...


@wp.kernel
def serve(ctl: wp.array(dtype=wp.int64), k: int, idle_cycles: wp.uint64, yield_fn: wp.uint64):
    """A worker thread's native loop (launch with dim 1): row ``k`` of ``ctl`` (8 int64 each:
    posted epoch, done epoch, task function, its launch bounds, its argument struct, stop) is
    polled; each newly posted task, a kernel's CPU entry point, is called with its bounds
    and arguments and its epoch marked done. Returns after ``idle_cycles`` of the CPU's
    cycle counter without a task, so an idle worker goes back to blocking in Python."""
    serve_tasks(ctl, k, idle_cycles, yield_fn)


@wp.func_native("return (unsigned long long)__builtin_readcyclecounter();")
def cycle_counter() -> wp.uint64: ...


@wp.kernel
def read_cycles(out: wp.array(dtype=wp.uint64)):
    """``out[0]`` = the CPU's cycle counter (to calibrate the workers' idle timeout)."""
    out[0] = cycle_counter()


@wp.kernel
def probe(first: int, out: wp.array(dtype=wp.int64), scale: wp.int64):
    """The start-up check of the native hand-off: ``out[i] = scale i + 7`` over each chunk."""
    i = wp.tid() + wp.max(first, 0)
    out[i] = scale * wp.int64(i) + wp.int64(7)
