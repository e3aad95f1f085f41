"""Headless rendering of warpanim USD files with pyrender (EGL, OSMesa fallback)."""

from . import showcase as _showcase  # noqa: F401  (registers the showcase style)
from .gl import ensure_platform
from .view import render_image, render_video

__all__ = ["ensure_platform", "render_image", "render_video"]
