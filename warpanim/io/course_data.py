"""Where the CSE169 course files are: ``WARPANIM_CSE169_DATA``, else ``../shared/data/cse169``
beside the repository (present in the team's checkout, absent in a user's clone)."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigError


DEFAULT = Path(__file__).resolve().parents[3] / "shared" / "data" / "cse169"


def course_data_dir(explicit: str | None = None) -> Path:
    """The folder holding ``wasp.skel`` etc.; a :class:`ConfigError` says how to point at it."""
    candidates = [explicit, os.environ.get("WARPANIM_CSE169_DATA"), DEFAULT]
    for c in candidates:
        if c and (Path(c) / "wasp.skel").is_file():
            return Path(c)
    raise ConfigError("the CSE169 course files (wasp.skel, head.skel, ...) were not found; pass --set data_dir=FOLDER or set WARPANIM_CSE169_DATA")
