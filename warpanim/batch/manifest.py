"""A sweep's record, ``DIR/manifest.json``: per job its parameters, status, times, frames, output and error.

Statuses: ``done`` (simulated in this sweep), ``skipped`` (a complete output
was already there: a resumed sweep), ``failed`` (``error`` says why; after
``attempts`` tries), ``pending`` (not run: the sweep was interrupted).
The file is rewritten atomically after every finished job, so a sweep killed
midway leaves a manifest that is true of the files beside it.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

from ..errors import ValidationError
from ..io.atomic import commit, remove_stale, temp_sibling

STATUSES = ("done", "skipped", "failed", "pending")


@dataclasses.dataclass
class JobRecord:
    """One job's line in the manifest. Times in seconds (wall clock, in the worker)."""

    id: str
    params: dict
    sets: list
    output: str
    frames: int
    status: str = "pending"
    wall_s: float | None = None  # build + simulate + write, in the worker
    first_frame_s: float | None = None  # build + frame 0 + first simulated frame (kernel loading shows here)
    error: str | None = None
    attempts: int = 0
    worker: str | None = None  # host:pid of the process that ran it
    worker_job: int | None = None  # 0: this worker's first job (the one that loads the Warp kernels)
    startup_s: float | None = None  # worker_job 0: the worker process's start before it (imports); else 0


@dataclasses.dataclass
class Manifest:
    """The result of :func:`warpanim.sweep`: ``jobs`` in sweep order (first parameter slowest)."""

    scene: str
    out: str
    backend: str
    jobs: list[JobRecord]
    wall_s: float = 0.0  # the whole sweep, in the caller
    started: str = ""

    def count(self, status: str) -> int:
        return sum(j.status == status for j in self.jobs)

    @property
    def failed(self) -> list[JobRecord]:
        return [j for j in self.jobs if j.status == "failed"]

    @property
    def ok(self) -> bool:
        """True when every job has its complete output (done or skipped)."""
        return all(j.status in ("done", "skipped") for j in self.jobs)

    def __getitem__(self, job_id: str) -> JobRecord:
        for j in self.jobs:
            if j.id == job_id:
                return j
        raise KeyError(job_id)

    @property
    def path(self) -> Path:
        return Path(self.out) / "manifest.json"

    def to_dict(self) -> dict:
        return {
            "scene": self.scene,
            "out": self.out,
            "backend": self.backend,
            "started": self.started,
            "wall_s": self.wall_s,
            "summary": {s: self.count(s) for s in STATUSES},
            "jobs": [dataclasses.asdict(j) for j in self.jobs],
        }

    def save(self) -> Path:
        """Write ``OUT/manifest.json`` atomically."""
        path = self.path
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale(path)  # a killed sweep's half-written temporary
        tmp = temp_sibling(path)
        tmp.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        commit(tmp, path)
        return path

    @classmethod
    def load(cls, path) -> Manifest:
        path = Path(path)
        if path.is_dir():
            path = path / "manifest.json"
        try:
            data = json.loads(path.read_text())
            jobs = [JobRecord(**j) for j in data["jobs"]]
            return cls(
                data["scene"], data["out"], data["backend"], jobs, data.get("wall_s", 0.0), data.get("started", "")
            )
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValidationError(f"{path}: not a warpanim sweep manifest ({exc})") from None


def now_text() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def worker_name() -> str:
    return f"{os.uname().nodename}:{os.getpid()}"
