"""Sweep benchmark cases (loaded by scripts/bench.py): 20 short flag jobs, the local pool against Ray.

    .venv/bin/python scripts/bench.py sweep_flag_20

Each backend runs the same 20 jobs (``flag --param wind=1:20:20 --frames 24``,
the default 36 x 24 cloth) into a fresh folder, twice each, alternating, with one worker per core (a
local Ray started with ``num_cpus`` = cores). Reported: the sweep's wall time
per job, jobs per minute, and the overhead per job: (workers x sweep wall -
the sum of the jobs' own wall times) / jobs, the worker-seconds each job
costs outside its simulation (process start and imports, scheduling,
transfers). Kernel loading shows in each worker's first job (``first_frame_s``
of ``worker_job`` 0 against the later jobs'): once per worker, not per job.
"""

from __future__ import annotations

import statistics
import tempfile
import time

import bench

JOBS, FRAMES, REPEAT = 20, 24, 2


def _run(backend, out, workers):
    import warpanim as wa

    t = time.perf_counter()
    m = wa.sweep(
        "flag",
        [f"wind=1:{JOBS}:{JOBS}"],
        out,
        frames=FRAMES,
        device="cpu",
        backend=backend,
        workers=workers if backend == "local" else None,
    )
    wall = time.perf_counter() - t
    assert m.ok and m.count("done") == JOBS, [j.error for j in m.failed]
    return m, wall


def _stats(m, wall, workers, runs):
    """``m``/``wall``: the best run; first/later jobs' times over all ``runs`` (Ray keeps its workers between
    sweeps, so only its first sweep has workers' first jobs)."""
    job_sum = sum(j.wall_s for j in m.jobs)
    first = [j.first_frame_s for r, _ in runs for j in r.jobs if j.worker_job == 0]
    later = [j.first_frame_s for r, _ in runs for j in r.jobs if j.worker_job]
    return {
        "per_job": wall / JOBS,
        "jobs_per_min": 60 * JOBS / wall,
        "overhead": (workers * wall - job_sum) / JOBS,
        "job": statistics.median(j.wall_s for j in m.jobs),
        "first": statistics.median(first) if first else float("nan"),
        "later": statistics.median(later) if later else float("nan"),
        "workers": len({j.worker for j in m.jobs}),
    }


def _note(s):
    return (
        f"{s['jobs_per_min']:.0f} jobs/min, overhead {s['overhead']:.2f} worker-s/job, median job {s['job']:.2f} s; "
        f"build + first frame {s['first']:.2f} s in a worker's first job vs {s['later']:.2f} s in later jobs"
    )


@bench.case
def sweep_flag_20(device):
    """20 short flag jobs (24 frames, 36 x 24 cloth): local process pool vs Ray, per job."""
    import ray  # the peer: a missing ray extra skips the case (ImportError)

    from warpanim.batch.backends import default_workers

    workers = default_workers()
    local, remote = [], []
    with tempfile.TemporaryDirectory() as tmp:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        try:
            t = time.perf_counter()
            ray.get([ray.remote(lambda: 0).remote() for _ in range(workers)])  # Ray's own start, not the sweep's
            ray_start = time.perf_counter() - t
            for k in range(REPEAT):  # alternating, so that a busy spell on a shared machine hits both
                local.append(_run("local", f"{tmp}/local{k}", workers))
                remote.append(_run("ray", f"{tmp}/ray{k}", workers))
        finally:
            ray.shutdown()
    s_local, s_ray = (_stats(*min(runs, key=lambda r: r[1]), workers, runs) for runs in (local, remote))
    t_local = [w / JOBS for _, w in local]
    t_ray = [w / JOBS for _, w in remote]
    return [
        bench.Row(
            "sweep_flag_20",
            f"{JOBS} flag jobs ({FRAMES} frames) on {workers} workers: sweep wall time per job "
            f"(ratio > 1: the local pool is faster than Ray)",
            (min(t_local), statistics.median(t_local)),
            (min(t_ray), statistics.median(t_ray)),
            "Ray (local, num_cpus = cores)",
            note=f"best of {REPEAT}: local: {_note(s_local)}. Ray: {_note(s_ray)}; Ray's worker start before the sweep {ray_start:.2f} s",
        )
    ]
