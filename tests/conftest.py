"""Shared fixtures: every test runs on the CPU device, headless GL via EGL/OSMesa."""

import os
from pathlib import Path

import pytest

from warpanim.render.gl import ensure_platform

ensure_platform()
os.environ.setdefault("WARPANIM_TEST", "1")

DEVICE = "cpu"
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cse169"


@pytest.fixture
def device():
    return DEVICE


@pytest.fixture
def cse169():
    """Folder of the course's files; skips when absent (a user's clone has no ../shared)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"course data not found at {SHARED_DATA} (only present beside the team's checkout)")
    return SHARED_DATA
