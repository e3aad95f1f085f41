"""Read a USD ``Mesh`` as a triangle mesh in world space (for cloth, colliders, rendering)."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import ValidationError
from .usd_math import from_usd_matrix, transform_points


def triangulate(counts, indices) -> np.ndarray:
    """Fan-triangulate USD faces (``faceVertexCounts``/``faceVertexIndices``) to ``[T, 3]``."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris = []
    for k in range(3, int(counts.max(initial=3)) + 1):
        sel = starts[counts == k]
        for j in range(1, k - 1):
            tris.append(np.stack([indices[sel], indices[sel + j], indices[sel + j + 1]], axis=1))
    return np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)


def world_matrix(prim: Usd.Prim, time=None, cache: UsdGeom.XformCache | None = None) -> np.ndarray:
    """The prim's local-to-world matrix at ``time`` (column vectors, float64)."""
    t = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    xf = cache if cache is not None else UsdGeom.XformCache(t)
    return from_usd_matrix(xf.GetLocalToWorldTransform(prim))


def read_usd_mesh(path, prim_path: str, time=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(points [V, 3], triangles [T, 3], texcoords [V, 2] or None)`` of the Mesh at ``prim_path``.

    Points are in world space (m) at ``time`` (a time code; default: the
    default time), faces fan-triangulated; texcoords are the vertex-varying
    ``primvars:st`` if it has one value per point.
    """
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(prim_path) if stage else None
    if not prim or not prim.IsA(UsdGeom.Mesh):
        raise ValidationError(f"{path}: no Mesh at {prim_path}")
    t = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    g = UsdGeom.Mesh(prim)
    p = transform_points(world_matrix(prim, time), np.asarray(g.GetPointsAttr().Get(t), dtype=np.float64))
    tris = triangulate(g.GetFaceVertexCountsAttr().Get(t), g.GetFaceVertexIndicesAttr().Get(t))
    st = UsdGeom.PrimvarsAPI(g).GetPrimvar("st")
    tc = np.asarray(st.Get(), dtype=np.float64) if st and st.HasValue() and len(st.Get()) == len(p) else None
    return p, tris, tc
