"""CPU launches split over host threads (warpanim.parallel): thread count,
chunking, what Warp's CPU atomics guarantee across threads, and graph replay on
several threads with barriers, bit-identical to one thread."""

import time
from pathlib import Path

import numpy as np
import pytest
import warp as wp

from tests import parallel_kernels as K
from warpanim import parallel
from warpanim.errors import ValidationError, WarpanimError

DEV = "cpu"
N = 60_000  # probe_scale costs ~100 ns an element: 6 ms, so it splits on the direct path


def _arrays(seed=0):
    rng = np.random.default_rng(seed)
    x = wp.array(rng.random((N, 3), dtype=np.float32), dtype=wp.vec3, device=DEV)
    return x, wp.zeros_like(x)


def _frame(x, y, steps=3):
    for _ in range(steps):
        parallel.launch(K.probe_scale, N, [x, y], DEV, cost_ns=100.0)
        y.assign(y)  # a serial Warp operation between two phases (thread 0 only)
        parallel.launch(K.probe_neighbour, N, [y, x], DEV, cost_ns=100.0)


def _reference():
    x, y = _arrays()
    with parallel.using_threads(1):
        _frame(x, y)
    return x.numpy()


def test_thread_count_comes_from_the_environment_then_the_cores(monkeypatch):
    monkeypatch.delenv(parallel.ENV, raising=False)
    assert parallel.threads() == parallel.usable_cores() >= 1
    monkeypatch.setenv(parallel.ENV, "3")
    assert parallel.threads() == 3
    with parallel.using_threads(1):
        assert parallel.threads() == 1
    assert parallel.threads() == 3
    for bad in ("0", "-2", "2.5", "two"):
        monkeypatch.setenv(parallel.ENV, bad)
        with pytest.raises(ValidationError, match=parallel.ENV):
            parallel.threads()
    with pytest.raises(ValidationError, match="threads"):
        parallel.set_threads(0)


def test_chunks_cover_the_range_once_and_small_launches_stay_whole():
    for n, c in [(10, 3), (7, 7), (100_000, 4), (5, 2)]:
        b = parallel.chunk_bounds(n, c)
        assert b[0][0] == 0 and b[-1][1] == n and len(b) == c
        assert all(b[i][1] == b[i + 1][0] for i in range(c - 1))
        sizes = [e - s for s, e in b]
        assert max(sizes) - min(sizes) <= 1
    # 1000 elements at 20 ns = 20 us of work: not worth a 60 us hand-off
    assert parallel.plan_chunks(1000, 20.0, 2, parallel.MIN_CHUNK_US) == 1
    assert parallel.plan_chunks(100_000, 20.0, 2, parallel.MIN_CHUNK_US) == 2
    assert parallel.plan_chunks(100_000, 20.0, 8, parallel.MIN_CHUNK_US) == 8
    assert parallel.plan_chunks(1000, 20.0, 2, parallel.MIN_CHUNK_US_GRAPH) == 2
    assert parallel.plan_chunks((3, 1000), 1e4, 8, parallel.MIN_CHUNK_US) == 3  # first coordinate only
    assert parallel.plan_chunks(100_000, 20.0, 1, parallel.MIN_CHUNK_US) == 1


@pytest.mark.parametrize("threads", sorted({2, 4, parallel.usable_cores()} - {1}))
def test_a_split_launch_is_bit_identical_to_one_thread(threads):
    ref = _reference()
    assert parallel.plan_chunks(N, 100.0, threads, parallel.MIN_CHUNK_US) == threads
    x, y = _arrays()
    with parallel.using_threads(threads):
        _frame(x, y)
    assert np.array_equal(x.numpy(), ref)


@pytest.mark.parametrize("threads", sorted({1, 2, 4, 8, parallel.usable_cores()}))
def test_a_captured_frame_replays_on_every_thread_bit_identically(threads):
    ref = _reference()
    x, y = _arrays()
    x0 = x.numpy().copy()
    with parallel.using_threads(threads):
        with parallel.ScopedCapture(DEV) as cap:
            _frame(x, y)
        # capture records, it does not run
        assert np.array_equal(x.numpy(), x0)
        if threads > 1:
            assert isinstance(cap.graph, parallel.ParallelGraph)
            assert cap.graph.nthreads == threads and cap.graph.phases == 6
        for _ in range(2):  # replays are repeatable: the barrier counters keep counting
            x.assign(x0)
            parallel.capture_launch(cap.graph)
            assert np.array_equal(x.numpy(), ref)


def test_inside_a_plain_warp_capture_launches_stay_on_one_thread():
    ref = _reference()
    x, y = _arrays()
    with parallel.using_threads(2):
        with wp.ScopedCapture(device=DEV) as cap:
            _frame(x, y)
        wp.capture_launch(cap.graph)
    assert np.array_equal(x.numpy(), ref)


def test_a_failing_thread_releases_the_others_and_the_replay_raises():
    x, y = _arrays()
    with parallel.using_threads(2):
        with parallel.ScopedCapture(DEV) as cap:
            _frame(x, y)
    g = cap.graph
    good = g.graphs[1]
    g.graphs[1] = object()  # thread 1 cannot replay: thread 0 must not wait at its barriers forever
    t0 = time.perf_counter()
    with pytest.raises(WarpanimError, match="parallel CPU graph replay failed"):
        g.launch()
    assert time.perf_counter() - t0 < 10.0
    g.graphs[1] = good  # the barrier state was reset: the next replay is whole again
    ref = _reference()
    x.assign(_arrays()[0])
    g.launch()
    assert np.array_equal(x.numpy(), ref)


def test_warp_cpu_atomics_are_exact_on_one_thread_and_lose_updates_across_threads():
    """Warp's CPU ``atomic_add`` is a plain read-modify-write (warp/native/builtin.h): exact
    when one host thread runs the launch, not atomic when two threads hit one address (LLVM
    may even keep the counter in a register for a whole chunk and store it once: one run
    here ended at exactly n/2). This is why scatter kernels stay on one thread or become
    gathers."""
    n = 8_000_000
    counter = wp.zeros(1, dtype=wp.int32, device=DEV)
    old = wp.zeros(n, dtype=wp.int32, device=DEV)
    with parallel.using_threads(1):
        parallel.launch(K.atomic_race, n, [counter, old], DEV, cost_ns=10.0)
    assert int(counter.numpy()[0]) == n
    assert np.array_equal(np.sort(old.numpy()), np.arange(n))
    if parallel.usable_cores() < 2:
        pytest.skip("one usable core: two host threads never run at the same time here")
    lost = 0
    with parallel.using_threads(2):
        # in a parallel graph both threads leave one barrier together, so their chunks overlap
        with parallel.ScopedCapture(DEV) as cap:
            counter.zero_()
            parallel.launch(K.atomic_race, n, [counter, old], DEV, cost_ns=10.0)
    deadline = time.perf_counter() + 20.0
    while time.perf_counter() < deadline:  # two threads contend for ~5 ms a try; on an idle machine the first loses
        parallel.capture_launch(cap.graph)
        total = int(counter.numpy()[0])
        assert total <= n
        lost = n - total
        if lost:
            break
    assert lost > 0


def test_direct_split_launches_are_served_by_native_workers_even_after_they_idle():
    if not parallel.native.available():
        pytest.skip("the native hand-off is x86-64 only; the lock pool runs these launches here")
    ref = _reference()
    x, y = _arrays()
    served = []
    run = parallel.native.TEAM.run

    def counted(cmd0, chunks):
        served.append(len(chunks))
        return run(cmd0, chunks)

    parallel.native.TEAM.run = counted
    try:
        with parallel.using_threads(2):
            for _ in range(3):
                parallel.launch(K.probe_scale, N, [x, y], DEV, cost_ns=100.0)
                time.sleep(3 * parallel.native.IDLE_MS / 1e3)  # the worker leaves its loop and blocks
                y.assign(y)
                parallel.launch(K.probe_neighbour, N, [y, x], DEV, cost_ns=100.0)
    finally:
        parallel.native.TEAM.run = run
    assert served == [2] * 6
    assert np.array_equal(x.numpy(), ref)


def test_a_process_that_used_native_workers_exits_cleanly():
    """The workers are brought out of their native loop before Warp unloads the code at exit."""
    import subprocess
    import sys

    code = (
        "import numpy as np, warp as wp\n"
        "from warpanim import parallel\n"
        "from tests import parallel_kernels as K\n"
        "x = wp.array(np.ones((60000, 3), np.float32), dtype=wp.vec3, device='cpu')\n"
        "y = wp.zeros_like(x)\n"
        "with parallel.using_threads(2):\n"
        "    parallel.launch(K.probe_scale, 60000, [x, y], 'cpu', cost_ns=100.0)\n"
        "print('done', float(y.numpy().sum()))\n"
    )
    root = Path(__file__).resolve().parents[1]  # `tests` importable from the checkout root
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=root)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("done")


def test_the_native_hand_off_passes_its_start_up_check_here():
    if not parallel.native.available():
        pytest.skip("the native hand-off is x86-64 with a tested Warp only")
    assert parallel.native.Team().self_check() is True


def test_a_native_hand_off_that_fails_its_start_up_check_warns_once_and_launches_go_through_the_lock_pool(monkeypatch):
    if not parallel.native.available():
        pytest.skip("the native hand-off is x86-64 with a tested Warp only")
    pack = parallel.native._pack

    def stale_first(cmd):  # as if Warp's argument layout moved: every chunk keeps chunk 0's range
        a, _ = pack(cmd)
        return a, "_not_a_field"

    broken = parallel.native.Team()
    monkeypatch.setattr(parallel.native, "_pack", stale_first)
    with pytest.warns(RuntimeWarning, match="failed its start-up check .* lock pool") as rec:
        assert broken.can_serve(2) is False
        assert broken.can_serve(2) is False  # checked once
    assert len(rec) == 1 and "\n" not in str(rec[0].message)
    monkeypatch.setattr(parallel.native, "TEAM", broken)
    monkeypatch.setattr(parallel.native.Team, "run", lambda *a, **k: pytest.fail("the broken hand-off was used"))
    ref = _reference()
    x, y = _arrays()
    with parallel.using_threads(2):
        _frame(x, y)
    assert np.array_equal(x.numpy(), ref)


def test_an_untested_warp_release_keeps_to_the_lock_pool(monkeypatch):
    monkeypatch.setattr(wp.config, "version", "9.0.0")
    assert parallel.native.available() is False
    monkeypatch.setattr(wp.config, "version", "1.20.1")
    assert parallel.native._warp_tested() is True
