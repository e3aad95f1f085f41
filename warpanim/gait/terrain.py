"""Heightfield terrain: heights on a regular grid in X-Z, bilinear between samples.

``heights[iz, ix]`` is the ground height (m, +Y) at ``(x0 + ix cell, z0 + iz cell)``.
Outside the grid the edge value holds. The device copy is sampled by
:func:`warpanim.kernels.gait.walker.terrain_height`; :meth:`Heightfield.height` is the same
bilinear rule in float64 numpy.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..device import resolve_device
from ..errors import ValidationError


class Heightfield:
    """A terrain: ``heights [nz, nx]`` (m), grid corner ``origin (x0, z0)`` and spacing ``cell`` (m)."""

    def __init__(self, heights, origin=(0.0, 0.0), cell: float = 0.1, device=None):
        h = np.asarray(heights, dtype=np.float64)
        if h.ndim != 2 or min(h.shape) < 2:
            raise ValidationError(f"heightfield: heights must be [nz, nx] with both >= 2, got {h.shape}")
        if not np.all(np.isfinite(h)):
            iz, ix = np.argwhere(~np.isfinite(h))[0]
            raise ValidationError(f"heightfield: heights[{iz}, {ix}] is not finite")
        if not (math.isfinite(cell) and cell > 0):
            raise ValidationError(f"heightfield: cell {cell} must be > 0")
        self.heights = h
        self.origin = np.asarray(origin, dtype=np.float64).reshape(2)
        self.cell = float(cell)
        self.device = resolve_device(device)
        self.device_heights = wp.array(h, dtype=float, device=self.device)

    @classmethod
    def flat(cls, size: float = 20.0, height: float = 0.0, device=None) -> "Heightfield":
        return cls(np.full((2, 2), height), (-size / 2, -size / 2), size, device=device)

    @classmethod
    def hills(
        cls,
        size: float = 20.0,
        cell: float = 0.1,
        amplitude: float = 0.15,
        wavelength: float = 3.0,
        seed=0,
        device=None,
    ):
        """Smooth rolling ground: a sum of 6 random plane waves, wavelengths ``wavelength`` /1 .. /2.5,
        scaled so that the largest height is ``amplitude`` (m); flat near the origin is not implied."""
        rng = np.random.default_rng(seed)
        n = int(round(size / cell)) + 1
        x = -size / 2 + cell * np.arange(n)
        X, Z = np.meshgrid(x, x)
        h = np.zeros_like(X)
        for k in range(6):
            lam = wavelength / (1 + 1.5 * k / 5)
            ang = rng.uniform(0, 2 * np.pi)
            h += np.cos(2 * np.pi / lam * (np.cos(ang) * X + np.sin(ang) * Z) + rng.uniform(0, 2 * np.pi)) / (1 + k)
        h *= amplitude / np.abs(h).max()
        return cls(h, (-size / 2, -size / 2), cell, device=device)

    @property
    def size(self) -> tuple[float, float]:
        nz, nx = self.heights.shape
        return (nx - 1) * self.cell, (nz - 1) * self.cell

    def height(self, x, z) -> np.ndarray:
        """Bilinear ground height (m) at world ``x, z`` (any matching shapes)."""
        nz, nx = self.heights.shape
        fx = np.clip((np.asarray(x, float) - self.origin[0]) / self.cell, 0, nx - 1 - 1e-4)
        fz = np.clip((np.asarray(z, float) - self.origin[1]) / self.cell, 0, nz - 1 - 1e-4)
        ix, iz = fx.astype(int), fz.astype(int)
        tx, tz = fx - ix, fz - iz
        h = self.heights
        h0 = h[iz, ix] * (1 - tx) + h[iz, ix + 1] * tx
        h1 = h[iz + 1, ix] * (1 - tx) + h[iz + 1, ix + 1] * tx
        return h0 * (1 - tz) + h1 * tz

    def mesh(self, stride: int = 1, tile: float = 1.0):
        """``(points [V, 3], triangles [T, 3], texcoords [V, 2])`` of the ground (every ``stride``-th
        sample); texcoords are world ``x, z`` over ``tile`` (m), for a checker of that size."""
        h = self.heights[::stride, ::stride]
        nz, nx = h.shape
        xs = self.origin[0] + self.cell * stride * np.arange(nx)
        zs = self.origin[1] + self.cell * stride * np.arange(nz)
        X, Z = np.meshgrid(xs, zs)
        pts = np.stack([X, h, Z], -1).reshape(-1, 3)
        idx = np.arange(nz * nx).reshape(nz, nx)
        a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
        tris = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
        uv = np.stack([X.reshape(-1), Z.reshape(-1)], -1) / tile
        return pts, tris, uv
