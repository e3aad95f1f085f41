"""Headless rendering of warpanim USD files with pyrender (EGL, OSMesa fallback)."""

from .gl import ensure_platform
from .view import render_image, render_video

__all__ = ["ensure_platform", "render_image", "render_video"]
