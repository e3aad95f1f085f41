"""Surfaces from fields: marching cubes (warpanim's own Warp kernels) and particle splatting.

:func:`marching_cubes` turns a node-centred scalar field into an indexed,
welded triangle mesh with vertex normals from the field gradient; closed
isosurfaces come out watertight (every edge shared by two triangles). It
works on any field: an SDF, a splatted particle density, smoke density.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device import resolve_device
from ..errors import ValidationError
from ..kernels import mc_tables as T
from ..kernels import surface as K
from ..validate import check_scalar, check_vec3

_TABLES: dict = {}


def _tables(device):
    key = str(device)
    if key not in _TABLES:
        _TABLES[key] = (
            wp.array(np.array(T.CASE_TRI_RANGE, dtype=np.int32), dtype=wp.int32, device=device),
            wp.array(np.array(T.TRI_EDGES, dtype=np.int32), dtype=wp.int32, device=device),
            wp.array(np.array(K.EDGE_OWNER, dtype=np.int32), dtype=wp.vec4i, device=device),
        )
    return _TABLES[key]


class MarchingCubes:
    """Reusable extraction on a fixed grid of ``shape`` nodes (buffers kept between calls).

    Args:
        shape: nodes per axis ``(nx, ny, nz)``, each >= 2.
        spacing: node spacing (m), scalar or per axis. origin: position of node (0, 0, 0).
    """

    def __init__(self, shape, spacing=1.0, origin=(0.0, 0.0, 0.0), device=None):
        shape = tuple(int(s) for s in shape)
        if len(shape) != 3 or min(shape) < 2:
            raise ValidationError(f"marching cubes: the grid needs at least 2 nodes per axis, got {shape}")
        sp = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (3,))
        if np.any(~np.isfinite(sp)) or np.any(sp <= 0):
            raise ValidationError(f"spacing: must be > 0, got {sp.tolist()}")
        self.shape, self.spacing, self.origin = shape, sp, np.asarray(check_vec3("origin", origin))
        self.device = resolve_device(device)
        n = shape[0] * shape[1] * shape[2]
        rows = shape[0] * shape[1]
        dev = self.device
        self._cases = wp.zeros(n, dtype=wp.uint8, device=dev)
        self._mask = wp.zeros(n, dtype=wp.uint8, device=dev)
        self._vcount = wp.zeros(rows, dtype=wp.int32, device=dev)
        self._tcount = wp.zeros(rows, dtype=wp.int32, device=dev)
        self._voff = wp.zeros(rows, dtype=wp.int32, device=dev)
        self._toff = wp.zeros(rows, dtype=wp.int32, device=dev)
        self._edge = wp.zeros(3 * n, dtype=wp.int32, device=dev)

    def extract_device(self, field: wp.array, level: float = 0.0):
        """``(points, normals, triangles)`` device arrays for ``field`` (``wp.array3d`` of shape ``shape``)."""
        if tuple(field.shape) != self.shape:
            raise ValidationError(f"field: expected shape {self.shape}, got {tuple(field.shape)}")
        level = check_scalar("level", level)
        rng, tri, owner = _tables(self.device)
        dev = self.device
        nx, ny, nz = self.shape
        wp.launch(
            K.mc_count,
            (nx, ny),
            inputs=[field, level, rng],
            outputs=[self._cases, self._mask, self._vcount, self._tcount],
            device=dev,
        )
        wp.utils.array_scan(self._vcount, self._voff, inclusive=False)
        wp.utils.array_scan(self._tcount, self._toff, inclusive=False)
        last = np.array(
            [
                self._voff[-1:].numpy()[0],
                self._vcount[-1:].numpy()[0],
                self._toff[-1:].numpy()[0],
                self._tcount[-1:].numpy()[0],
            ]
        )
        nv, nt = int(last[0] + last[1]), int(last[2] + last[3])
        points = wp.empty(max(nv, 1), dtype=wp.vec3, device=dev)
        normals = wp.empty(max(nv, 1), dtype=wp.vec3, device=dev)
        tris = wp.empty(max(nt, 1), dtype=wp.vec3i, device=dev)
        h = wp.vec3(*self.spacing)
        wp.launch(
            K.mc_vertices,
            (nx, ny),
            inputs=[field, level, wp.vec3(*self.origin), h, self._mask, self._voff],
            outputs=[points, normals, self._edge],
            device=dev,
        )
        wp.launch(
            K.mc_triangles,
            (nx - 1, ny - 1),
            inputs=[self._cases, ny, nz, rng, tri, owner, self._toff, self._edge],
            outputs=[tris],
            device=dev,
        )
        return points[:nv], normals[:nv], tris[:nt]

    def extract(self, field, level: float = 0.0):
        """``(points [V, 3], normals [V, 3], triangles [T, 3])`` numpy for a numpy or Warp field."""
        if not isinstance(field, wp.array):
            a = np.asarray(field, dtype=np.float32)
            if a.shape != self.shape:
                raise ValidationError(f"field: expected shape {self.shape}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValidationError(f"field[{tuple(int(c) for c in np.argwhere(~np.isfinite(a))[0])}]: not finite")
            field = wp.array(a, dtype=float, device=self.device)
        p, n, t = self.extract_device(field, level)
        return p.numpy(), n.numpy(), t.numpy()


def marching_cubes(field, level: float = 0.0, spacing=1.0, origin=(0.0, 0.0, 0.0), device=None):
    """One-shot :class:`MarchingCubes` on a ``[nx, ny, nz]`` field; returns numpy arrays."""
    shape = field.shape if isinstance(field, wp.array) else np.shape(field)
    return MarchingCubes(shape, spacing, origin, device=device).extract(field, level)
