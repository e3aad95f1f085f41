"""Where a sweep's jobs run: a local process pool (no extra dependency) or Ray (the ``ray`` extra).

Both call ``on_result(job, result)`` as each job finishes, in the caller's
process, with ``result`` either the worker's timings or ``{"error": ...}``.
"""

from __future__ import annotations

import multiprocessing
import os

from ..errors import ConfigError
from .worker import local_job, one_line


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _context():
    """A fork server that has imported warpanim (and warp, usd-core) once, so each worker starts in
    milliseconds; ``spawn`` where there is no fork server (not POSIX)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["warpanim", "warpanim.batch.worker", "pxr.Usd"])
    return ctx


def run_local(scene_ref, jobs, overrides, on_result, workers=None, keys=None) -> None:
    """Run ``jobs`` in a bounded pool of ``workers`` processes (default one per core).

    Started by a fork server, not forked from this process: a forked child of
    a process that has touched CUDA cannot use it (the server never does).
    A worker that dies (killed, out of memory, a crash in C) breaks the pool
    and every job in flight with it: those jobs then run again one at a time,
    each in a fresh process, so only the one that kills its process is
    recorded as failed. On Ctrl-C the queued jobs are cancelled and the pool shut down.
    """
    if not jobs:
        return
    keys = keys or {}
    broken = _pool_round(scene_ref, jobs, overrides, on_result, min(workers or default_workers(), len(jobs)), keys)
    for job in broken:  # alone, so that a crash is its own
        if _pool_round(scene_ref, [job], overrides, on_result, 1, keys, retry=True):
            on_result(job, {"error": "the worker process died (killed, out of memory or a crash)", "attempts": 2})


def _pool_round(scene_ref, jobs, overrides, on_result, n, keys, retry=False) -> list:
    """One pool over ``jobs``; returns the jobs lost to a broken pool (not reported)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(max_workers=n, mp_context=_context())
    lost = []
    try:
        futures = {pool.submit(local_job, scene_ref, j.sets, overrides, j.output, keys.get(j.id)): j for j in jobs}
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except BrokenProcessPool:
                lost.append(futures[fut])
                continue
            if retry:
                result["attempts"] = 2
            on_result(futures[fut], result)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return sorted(lost, key=jobs.index)


def _ray_job(scene_ref, sets, overrides, output, key=None):
    from .worker import execute

    return execute(scene_ref, sets, overrides, output, key)


def run_ray(scene_ref, jobs, overrides, on_result, address=None, gpus_per_job=0.0, retries=1, keys=None) -> None:
    """One Ray task per job (``num_gpus=gpus_per_job``, one CPU), each retried ``retries`` times on an error.

    Connects to the cluster at ``address`` (``auto``, ``ray://host:10001``,
    ``host:6379``), else uses the Ray this process already started, else
    starts a local one (shut down at the end). A scene given as a file path
    must exist at the same path on every node.
    """
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install 'warpanim[ray]'") from None
    if not jobs:
        return
    started = False
    if address:
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    elif not ray.is_initialized():
        ray.init(include_dashboard=False, log_to_driver=False)
        started = True
    try:
        have = float(ray.cluster_resources().get("GPU", 0.0))
        if gpus_per_job and have < float(gpus_per_job):
            raise ConfigError(
                f"--gpus-per-job {gpus_per_job:g}: the Ray cluster has {have:g} GPUs, so no job could start"
            )
        task = ray.remote(_ray_job).options(
            num_cpus=1, num_gpus=float(gpus_per_job), max_retries=int(retries), retry_exceptions=True
        )
        keys = keys or {}
        pending = {task.remote(scene_ref, j.sets, overrides, j.output, keys.get(j.id)): j for j in jobs}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    job = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                        result["attempts"] = None  # Ray does not say which try succeeded
                    except ray.exceptions.RayTaskError as exc:
                        cause = getattr(exc, "cause", None)
                        result = {"error": one_line(cause) if cause is not None else one_line(exc)}
                        result["attempts"] = 1 + int(retries)
                    except ray.exceptions.RayError as exc:  # a worker or node died
                        result = {"error": f"{type(exc).__name__}: {' '.join(str(exc).split())[:500]}"}
                        result["attempts"] = 1 + int(retries)
                    on_result(job, result)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
