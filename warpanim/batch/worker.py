"""What a worker process does for one job: the same steps as ``warpanim run SCENE --set ...``.

Imported by the local pool's processes and by Ray workers. Warp loads (and,
the first time on a machine, compiles) a scene's kernel modules once per
process; the kernel cache on disk is shared by every process, so only a
worker's first job pays for loading (its ``first_frame_s``).
"""

from __future__ import annotations

import time

_JOBS_HERE = [0]  # jobs this process has run


def process_age() -> float | None:
    """Seconds since this process started (Linux ``/proc``; None elsewhere)."""
    import os

    try:
        with open("/proc/self/stat") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


def job_key(scene: str, sets, overrides: dict) -> str:
    """What makes a job's output: the scene, its ``--set`` texts and the ``frames``/``fps``/``substeps``
    flags (not the device). Stored in each output's ``customLayerData["warpanim:sweep"]``, so a rerun
    skips a file only when it was made by the same job."""
    import json

    flags = {k: v for k, v in (overrides or {}).items() if v is not None and k != "device"}
    return json.dumps({"scene": scene, "sets": list(sets), "flags": flags}, sort_keys=True)


def _tag_output(scene, key: str) -> None:
    """Have ``scene.define`` also record ``key`` in the file's layer metadata."""
    define = scene.define

    def tagged(cache):
        define(cache)
        layer = cache.stage.GetRootLayer()
        data = dict(layer.customLayerData)
        data["warpanim:sweep"] = key
        layer.customLayerData = data

    scene.define = tagged


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line, with where a failed run's complete frames went (``NAME.partial.usdc``)."""
    text = " ".join(str(exc).split())
    part = getattr(exc, "partial", None)
    if part:
        text += f"; {getattr(exc, 'frames_kept', 0)} complete frames kept in {part}"
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def execute(scene_ref: str, sets, overrides: dict, output: str, key: str | None = None) -> dict:
    """Run one job into ``output`` (atomically, via the USD cache); returns its timings. Raises on failure."""
    from ..scene import apply_overrides, check_config, check_substep_budget, load_scene_module, run_scene
    from .manifest import worker_name

    index = _JOBS_HERE[0]
    _JOBS_HERE[0] += 1
    startup = process_age() if index == 0 else 0.0  # a worker's start: Python, warp, usd-core imports
    t0 = time.perf_counter()
    first = {}
    mod = load_scene_module(scene_ref)
    cfg = apply_overrides(mod.Config(), list(sets))
    for name, val in (overrides or {}).items():
        if val is not None:
            setattr(cfg, name, val)
    check_config(cfg)
    scene = mod.build(cfg)
    check_substep_budget(scene)
    if key is not None:
        _tag_output(scene, key)
    run_scene(scene, output, on_first_step=lambda: first.setdefault("t", time.perf_counter() - t0))
    return {
        "wall_s": time.perf_counter() - t0,
        "first_frame_s": first.get("t"),
        "frames": int(cfg.frames),
        "worker": worker_name(),
        "worker_job": index,
        "startup_s": startup,
    }


def local_job(scene_ref: str, sets, overrides: dict, output: str, key: str | None = None) -> dict:
    """:func:`execute` for the local pool: a failure comes back as ``{"error": ...}`` (the pool keeps going)."""
    from .manifest import worker_name

    t0 = time.perf_counter()
    try:
        return execute(scene_ref, sets, overrides, output, key)
    except Exception as exc:  # noqa: BLE001 - any job failure is recorded, never fatal to the sweep
        return {"error": one_line(exc), "wall_s": time.perf_counter() - t0, "worker": worker_name()}
