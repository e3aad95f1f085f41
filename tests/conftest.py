"""Shared fixtures: every test runs on the CPU device, headless GL via EGL/OSMesa.

The CSE169 course files are found here, not by the package: ``WARPANIM_CSE169_DATA``
when set, else ``../shared/data/cse169`` beside the checkout (the team's layout),
exported as ``WARPANIM_CSE169_DATA`` for the session so that scenes calling
``course_data_dir()`` find them too.
"""

import os
from pathlib import Path

import pytest

from warpanim.render.gl import ensure_platform

ensure_platform()
os.environ.setdefault("WARPANIM_TEST", "1")

DEVICE = "cpu"
ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data" / "cse169"
COURSE_ENV = "WARPANIM_CSE169_DATA"


def _find_course_data() -> tuple[Path | None, str]:
    """(folder, why not): the course folder when it holds wasp.skel, else None and the reason."""
    if os.environ.get(COURSE_ENV):
        folder = Path(os.environ[COURSE_ENV])
        if (folder / "wasp.skel").is_file():
            return folder, ""
        return None, f"{COURSE_ENV}={folder} has no wasp.skel"
    if (SHARED_DATA / "wasp.skel").is_file():
        os.environ[COURSE_ENV] = str(SHARED_DATA)
        return SHARED_DATA, ""
    return (
        None,
        f"course data not found at {SHARED_DATA} (only present beside the team's checkout) and {COURSE_ENV} is not set",
    )


COURSE_DATA, COURSE_DATA_MISSING = _find_course_data()


@pytest.fixture
def device():
    return DEVICE


@pytest.fixture
def cse169():
    """Folder of the course's files; skips when absent (a user's clone has no ../shared)."""
    if COURSE_DATA is None:
        pytest.skip(COURSE_DATA_MISSING)
    return COURSE_DATA


@pytest.fixture(scope="session")
def course_format(tmp_path_factory):
    """Course-format files the tests write themselves (tests/course_fixtures.py), present in
    every clone: ``{"skel", "skin", "morph_a", "morph_b"}`` of the built-in hexapod, and
    ``"boxes"``, a small ``.skel`` with boxes, limits and an out-of-range pose, and ``"chain"``,
    a limited five-link chain."""
    from .course_fixtures import write_boxes_skel, write_chain_skel, write_hexapod_files

    folder = tmp_path_factory.mktemp("course_format")
    files = write_hexapod_files(folder)
    files["boxes"] = write_boxes_skel(folder)
    files["chain"] = write_chain_skel(folder)
    return files
