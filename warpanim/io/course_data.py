"""Where the CSE169 course files are: the caller's folder, else ``WARPANIM_CSE169_DATA``.

The package never looks outside itself for them: scripts and tests that know
where the files live (``../shared/data/cse169`` beside the team's checkout)
pass the folder in or set the variable.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigError

ENV = "WARPANIM_CSE169_DATA"


def course_data_dir(explicit: str | None = None) -> Path:
    """The folder holding ``wasp.skel`` etc.: ``explicit`` when it has them, else ``$WARPANIM_CSE169_DATA``;
    a :class:`ConfigError` names what was tried and says how to point at it."""
    tried = []
    for label, folder in (("data_dir", explicit), (ENV, os.environ.get(ENV))):
        if not folder:
            continue
        if (Path(folder) / "wasp.skel").is_file():
            return Path(folder)
        tried.append(f"{label}={folder} has no wasp.skel")
    where = f" ({'; '.join(tried)})" if tried else ""
    raise ConfigError(
        f"the CSE169 course files (wasp.skel, head.skel, ...) were not found{where}; "
        f"pass --set data_dir=FOLDER or set {ENV}"
    )
