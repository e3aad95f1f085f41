"""Atomic output: write to a hidden temporary sibling, rename when complete."""

from __future__ import annotations

import os
from pathlib import Path


def temp_sibling(path: Path) -> Path:
    """A hidden path in the same folder with the same suffix (formats key off it)."""
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def partial_path(path: Path) -> Path:
    """Where a failed run leaves what it wrote: ``name.partial.ext``."""
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def commit(tmp: Path, path: Path) -> None:
    """Move ``tmp`` over ``path`` in one rename (atomic on POSIX, same folder)."""
    os.replace(tmp, path)
