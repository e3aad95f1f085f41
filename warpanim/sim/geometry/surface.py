"""Surfaces from fields: marching cubes (warpanim's own Warp kernels) and particle splatting.

:func:`marching_cubes` turns a node-centred scalar field into an indexed,
welded triangle mesh with vertex normals from the field gradient; closed
isosurfaces come out watertight (every edge shared by two triangles). It
works on any field: an SDF, a splatted particle density, smoke density.
"""

from __future__ import annotations

import warnings

import numpy as np
import warp as wp

from ... import parallel
from ...device import resolve_device
from ...errors import ValidationError
from ...kernels.sim.geometry import mc_tables as T
from ...kernels.sim.geometry import surface as K
from ...validate import check_scalar, check_vec3

# Measured single-core cost per launched (i, j) row (ns) at 128^3 on the 2-core build
# machine (noisy-sphere field); they only decide whether a launch is split.
COST_CLASSIFY_NS_PER_NODE = 0.6  # mc_classify, per node of the column
COST_COUNT_NS = 35.0  # mc_count, per row
COST_VERTEX_NS = 85.0  # mc_vertices, per row (about 25 ns per vertex)
COST_TRIANGLE_NS = 105.0  # mc_triangles, per row

_TABLES: dict = {}


def _tables(device):
    key = str(device)
    if key not in _TABLES:
        rng = np.array(T.CASE_TRI_RANGE, dtype=np.int32)
        _TABLES[key] = (
            wp.array(rng, dtype=wp.int32, device=device),
            wp.array(np.diff(rng) // 3, dtype=wp.int32, device=device),
        )
    return _TABLES[key]


def _tri_slots(shape) -> np.ndarray:
    """Per table entry t: edge ``TRI_EDGES[t]``'s slot in the per-node edge array, relative to
    the cell's node: ``3 ((dx ny + dy) nz + dz) + axis`` of the node that owns it."""
    _, ny, nz = shape
    own = np.array(K.EDGE_OWNER, dtype=np.int64)
    slot = 3 * ((own[:, 0] * ny + own[:, 1]) * nz + own[:, 2]) + own[:, 3]
    return slot[np.array(T.TRI_EDGES, dtype=np.int64)].astype(np.int32)


def _int_triple(v) -> bool:
    try:
        return len(v) == 3 and all(isinstance(c, (int, np.integer)) for c in v)
    except TypeError:
        return False


class MarchingCubes:
    """Reusable extraction on a fixed grid of ``shape`` nodes (buffers kept between calls).

    Args (in the order every grid of the package takes: ``origin, spacing, shape``):
        origin: position of node (0, 0, 0) (m).
        spacing: node spacing (m), scalar or per axis.
        shape: nodes per axis ``(nx, ny, nz)``, each >= 2.

    The old order ``MarchingCubes(shape, spacing, origin)`` (and ``MarchingCubes(shape)``)
    still works for one release, with a DeprecationWarning: it is recognised when ``shape``
    is missing, or when the first argument is a triple of integers and the third is not.

    One extraction: four kernel passes (classify the nodes into bits, then over the
    grid's rows: count, vertices with normals, welded triangles), each split over CPU
    threads, one exclusive scan (Warp's, native) and one host read of the two totals
    to size the outputs.
    """

    def __init__(self, origin=(0.0, 0.0, 0.0), spacing=1.0, shape=None, device=None):
        if shape is None or (_int_triple(origin) and not _int_triple(shape)):
            warnings.warn(
                "MarchingCubes(shape, spacing, origin) is now MarchingCubes(origin, spacing, shape); "
                "the old order goes in the next release",
                DeprecationWarning,
                stacklevel=2,
            )
            origin, shape = (0.0, 0.0, 0.0) if shape is None else shape, origin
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
        self._nw = (shape[2] + 63) // 64  # 64-bit words per column
        self._bits = wp.zeros(rows * self._nw, dtype=wp.uint64, device=dev)
        # per-row vertex counts, then per-row triangle counts, then a 0: one scan gives both offsets
        self._counts = wp.zeros(2 * rows + 1, dtype=wp.int32, device=dev)
        self._off = wp.zeros(2 * rows + 1, dtype=wp.int32, device=dev)
        self._edge = wp.zeros(3 * n, dtype=wp.int32, device=dev)
        self._slots = wp.array(_tri_slots(shape), dtype=wp.int32, device=dev)

    def _totals(self) -> tuple[int, int]:
        rows = self.shape[0] * self.shape[1]
        if self.device.is_cpu:
            off = self._off.numpy()  # a view of host memory, no copy
            nv, nvt = int(off[rows]), int(off[2 * rows])
        else:
            nv, nvt = int(self._off[rows : rows + 1].numpy()[0]), int(self._off[2 * rows :].numpy()[0])
        return nv, nvt - nv

    def extract_device(self, field: wp.array, level: float = 0.0):
        """``(points, normals, triangles)`` device arrays for ``field`` (``wp.array3d`` of shape ``shape``)."""
        if tuple(field.shape) != self.shape:
            raise ValidationError(f"field: expected shape {self.shape}, got {tuple(field.shape)}")
        level = check_scalar("level", level)
        rng, ntri = _tables(self.device)
        dev = self.device
        nx, ny, nz = self.shape
        nw, bits = self._nw, self._bits
        flat = (field if field.is_contiguous else wp.clone(field)).flatten()
        parallel.launch(
            K.mc_classify, nx * ny, [flat, nz, level, nw, bits], dev, cost_ns=COST_CLASSIFY_NS_PER_NODE * nz
        )
        parallel.launch(K.mc_count, (nx, ny), [bits, nx, ny, nz, nw, ntri, self._counts], dev, cost_ns=COST_COUNT_NS)
        wp.utils.array_scan(self._counts, self._off, inclusive=False)
        nv, nt = self._totals()
        points = wp.empty(max(nv, 1), dtype=wp.vec3, device=dev)
        normals = wp.empty(max(nv, 1), dtype=wp.vec3, device=dev)
        tris = wp.empty(max(nt, 1), dtype=wp.vec3i, device=dev)
        h = wp.vec3(*self.spacing)
        parallel.launch(
            K.mc_vertices,
            (nx, ny),
            [field, level, wp.vec3(*self.origin), h, bits, nw, self._off, points, normals, self._edge],
            dev,
            cost_ns=COST_VERTEX_NS,
        )
        parallel.launch(
            K.mc_triangles,
            (nx - 1, ny - 1),
            [bits, nx, ny, nz, nw, rng, self._slots, self._off, self._edge, tris],
            dev,
            cost_ns=COST_TRIANGLE_NS,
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
    return MarchingCubes(origin, spacing, shape, device=device).extract(field, level)
