"""Choose PyOpenGL's headless platform before pyrender is imported.

EGL first (Mesa's software EGL works without a GPU or display), then
OSMesa. An explicit ``PYOPENGL_PLATFORM`` is respected.
"""

from __future__ import annotations

import ctypes.util
import os


def ensure_platform() -> str:
    """Set ``PYOPENGL_PLATFORM`` to ``egl`` or ``osmesa`` if unset; return it."""
    plat = os.environ.get("PYOPENGL_PLATFORM")
    if plat:
        return plat
    plat = "egl" if ctypes.util.find_library("EGL") else "osmesa"
    os.environ["PYOPENGL_PLATFORM"] = plat
    return plat
