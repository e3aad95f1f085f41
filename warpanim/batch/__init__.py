"""Batches and sweeps: many variants of a scene, run by a local process pool or by Ray.

    from warpanim import sweep
    m = sweep("flag", {"wind": [2, 4, 8]}, "out/wind", seeds=2)    # 6 jobs
    m = sweep("flag", ["wind=2:10:5", "gust=0,3"], "out/wg", backend="ray", gpus_per_job=0.25)

Each job is one ``warpanim run SCENE --set key=value ...`` writing
``OUT/<job-id>.usdc`` atomically; a complete output already there is skipped,
so an interrupted sweep resumes where it stopped. ``OUT/manifest.json``
records each job (:mod:`warpanim.batch.manifest`). The command line is
``warpanim sweep`` (see ``warpanim sweep --help``).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import ConfigError
from .manifest import JobRecord, Manifest, now_text
from .params import Job, expand, parse_param, plan_jobs
from .worker import job_key

__all__ = ["Job", "JobRecord", "Manifest", "expand", "parse_param", "plan_jobs", "sweep"]

BACKENDS = ("local", "ray")


def is_complete(path, frames: int, key: str | None = None) -> bool:
    """True when ``path`` is a finished cache of ``frames`` frames (0..frames-1), not a partial one,
    made by the job ``key`` (:func:`~warpanim.batch.worker.job_key`; None: by any job).

    Outputs are written atomically, so a file at the path is a finished run;
    the key guards against one made with other settings (a changed ``--set``)."""
    path = Path(path)
    if not path.is_file():
        return False
    from ..io.info import layer_summary

    summary = layer_summary(path)
    if summary is None:
        return False
    data, end = summary
    if key is not None and data.get("warpanim:sweep") != key:
        return False
    return not data.get("warpanim:partial") and end == frames - 1


def _scene_ref(scene) -> tuple[object, str, str]:
    """``(module, reference a worker can load, display name)``."""
    from ..scene import load_scene_module

    ref = str(scene)
    if ref.endswith(".py"):
        ref = str(Path(ref).resolve())
    mod = load_scene_module(ref)
    name = Path(ref).stem if ref.endswith(".py") else ref
    return mod, ref, name


def sweep(
    scene,
    params,
    out,
    *,
    seeds: int | None = None,
    sets=(),
    backend: str = "local",
    address: str | None = None,
    gpus_per_job: float = 0.0,
    workers: int | None = None,
    frames: int | None = None,
    fps: float | None = None,
    substeps: int | None = None,
    device: str | None = None,
    progress: bool = False,
) -> Manifest:
    """Run every combination of ``params`` for ``scene`` into the folder ``out``; returns the :class:`Manifest`.

    ``params``: a dict ``{key: [values] or "a:b:n" or "v1,v2"}`` or a list of
    ``"key=v1,v2"`` / ``"key=a:b:n"`` specs. ``seeds=N`` adds ``seed=0..N-1``.
    ``sets``: ``key=value`` texts for every job; ``frames``/``fps``/``substeps``/
    ``device`` as ``warpanim run``'s flags. Every job's settings are checked
    before any job starts (:class:`~warpanim.errors.ConfigError`). Failed jobs
    do not stop the others; check ``manifest.failed``. ``backend="local"``: a
    pool of ``workers`` processes (default one per core); ``"ray"``: one Ray
    task per job with ``num_gpus=gpus_per_job``, on the cluster at ``address``
    or a local Ray, each retried once.
    """
    from .backends import run_local, run_ray

    if backend not in BACKENDS:
        raise ConfigError(f"--backend {backend}: expected one of {', '.join(BACKENDS)}")
    if not (isinstance(gpus_per_job, (int, float)) and 0 <= gpus_per_job):
        raise ConfigError(f"--gpus-per-job {gpus_per_job}: must be a number >= 0")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"--workers {workers!r}: must be an integer >= 1")
    if backend == "local" and (gpus_per_job or address):
        raise ConfigError("--gpus-per-job and --address: only with --backend ray (local jobs share this machine)")
    if backend == "ray" and gpus_per_job and not address:
        _check_local_gpus(gpus_per_job)
    if backend == "ray" and workers is not None:
        raise ConfigError("--workers: only with --backend local (Ray runs as many jobs as the cluster has CPUs)")
    if isinstance(params, dict):
        params = list(params.items())
    elif isinstance(params, str):
        params = [params]
    t_start = time.perf_counter()
    mod, ref, name = _scene_ref(scene)
    overrides = {"frames": frames, "fps": fps, "substeps": substeps, "device": device}
    jobs = plan_jobs(mod, params, out, seeds=seeds, sets=sets, overrides=overrides)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    previous = {}
    if (out / "manifest.json").is_file():
        try:
            previous = {j.id: j for j in Manifest.load(out).jobs}
        except Exception:  # noqa: BLE001 - an unreadable old manifest is replaced, not fatal
            previous = {}
    records = []
    todo = []
    keys = {job.id: job_key(name, job.sets, overrides) for job in jobs}
    for job in jobs:
        rec = JobRecord(job.id, job.params, list(job.sets), job.output, job.frames)
        if is_complete(job.output, job.frames, keys[job.id]):
            old = previous.get(job.id)
            rec.status = "skipped"
            if old is not None and old.status in ("done", "skipped") and old.sets == rec.sets:
                rec.wall_s, rec.first_frame_s, rec.worker, rec.worker_job = (
                    old.wall_s,
                    old.first_frame_s,
                    old.worker,
                    old.worker_job,
                )
        else:
            todo.append(job)
        records.append(rec)
    manifest = Manifest(name, str(out), backend, records, started=now_text())
    by_id = {r.id: r for r in records}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc=f"sweep {name}", unit="job")

    def on_result(job, result):
        rec = by_id[job.id]
        rec.wall_s = result.get("wall_s")
        rec.worker = result.get("worker")
        rec.attempts = result.get("attempts") or 1
        if "error" in result:
            rec.status, rec.error = "failed", result["error"]
        else:
            rec.status, rec.error = "done", None
            rec.first_frame_s, rec.worker_job = result["first_frame_s"], result["worker_job"]
            rec.startup_s = result.get("startup_s")
            rec.frames = result["frames"]
        manifest.wall_s = time.perf_counter() - t_start
        manifest.save()
        if bar is not None:
            bar.update(1)
            if rec.status == "failed":
                bar.write(f"warpanim: job {rec.id} failed: {rec.error}")

    manifest.save()
    try:
        if backend == "local":
            run_local(ref, todo, overrides, on_result, workers=workers, keys=keys)
        else:
            run_ray(ref, todo, overrides, on_result, address=address, gpus_per_job=gpus_per_job, keys=keys)
    finally:
        if bar is not None:
            bar.close()
        manifest.wall_s = time.perf_counter() - t_start
        manifest.save()
    return manifest


def _check_local_gpus(gpus_per_job: float) -> None:
    """Refuse GPUs per job on a local Ray where this machine has no CUDA GPU: Ray would leave
    every job pending for ever instead of failing."""
    import glob
    import sys

    if sys.platform.startswith("linux") and not glob.glob("/dev/nvidia[0-9]*"):
        count = 0  # no driver device node: no GPU (and no need to start Warp, which warns)
    else:
        import warp as wp

        wp.init()
        count = wp.get_cuda_device_count()
    if count == 0:
        raise ConfigError(
            f"--gpus-per-job {gpus_per_job:g}: this machine has no CUDA GPU, so a local Ray would never start a job; "
            "drop --gpus-per-job or give --address of a cluster with GPUs"
        )
