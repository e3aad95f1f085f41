"""Read renderable geometry (points and meshes) from a USD stage at a time code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from ..errors import ValidationError


@dataclass
class PointsGeom:
    path: str
    points: np.ndarray  # [K, 3] m
    widths: np.ndarray  # [K] m (diameters)
    velocities: np.ndarray | None


@dataclass
class MeshGeom:
    path: str
    points: np.ndarray  # [V, 3]
    triangles: np.ndarray  # [T, 3]
    color: tuple


def triangulate(counts: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """Fan-triangulate USD faces (``faceVertexCounts``/``faceVertexIndices``)."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris = []
    for k in range(3, int(counts.max(initial=3)) + 1):
        sel = starts[counts == k]
        for j in range(1, k - 1):
            tris.append(np.stack([indices[sel], indices[sel + j], indices[sel + j + 1]], axis=1))
    return np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)


def open_stage(path) -> Usd.Stage:
    from pathlib import Path

    if not Path(path).is_file():
        raise ValidationError(f"{path}: no such file")
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    return stage


def frame_geometry(stage: Usd.Stage, time: float):
    """All Points and Mesh prims at ``time``, in world space."""
    t = Usd.TimeCode(time)
    xf = UsdGeom.XformCache(t)
    out = []
    for prim in stage.Traverse():
        if not prim.IsActive() or UsdGeom.Imageable(prim).ComputeVisibility(t) == UsdGeom.Tokens.invisible:
            continue
        if prim.IsA(UsdGeom.Points):
            g = UsdGeom.Points(prim)
            p = np.asarray(g.GetPointsAttr().Get(t) or [], dtype=np.float64).reshape(-1, 3)
            w = g.GetWidthsAttr().Get(t)
            w = np.full(len(p), 0.02) if w is None or len(w) != len(p) else np.asarray(w, dtype=np.float64)
            v = g.GetVelocitiesAttr().Get(t)
            v = np.asarray(v, dtype=np.float64).reshape(-1, 3) if v is not None and len(v) == len(p) else None
            p, v = _to_world(xf, prim, p, v)
            out.append(PointsGeom(str(prim.GetPath()), p, w, v))
        elif prim.IsA(UsdGeom.Mesh):
            g = UsdGeom.Mesh(prim)
            p = np.asarray(g.GetPointsAttr().Get(t) or [], dtype=np.float64).reshape(-1, 3)
            tris = triangulate(g.GetFaceVertexCountsAttr().Get(t) or [], g.GetFaceVertexIndicesAttr().Get(t) or [])
            col = g.GetDisplayColorAttr().Get(t)
            color = tuple(col[0]) if col else (0.7, 0.7, 0.72)
            p, _ = _to_world(xf, prim, p, None)
            out.append(MeshGeom(str(prim.GetPath()), p, tris, color))
    return out


def _to_world(xf, prim, p, v):
    m = np.array(xf.GetLocalToWorldTransform(prim), dtype=np.float64)  # USD row-vector convention
    if np.allclose(m, np.eye(4)):
        return p, v
    p = p @ m[:3, :3] + m[3, :3]
    if v is not None:
        v = v @ m[:3, :3]
    return p, v


def time_range(stage: Usd.Stage) -> tuple[float, float]:
    return stage.GetStartTimeCode(), stage.GetEndTimeCode()


def bounds(stage: Usd.Stage, samples: int = 12, points_only: bool = True):
    """Axis-aligned bounds of the animated points over sampled times (m)."""
    t0, t1 = time_range(stage)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for t in np.linspace(t0, t1, max(1, samples)):
        for g in frame_geometry(stage, float(t)):
            if points_only and not isinstance(g, PointsGeom):
                continue
            if len(g.points):
                lo = np.minimum(lo, g.points.min(0))
                hi = np.maximum(hi, g.points.max(0))
    if not np.all(np.isfinite(lo)):
        if points_only:
            return bounds(stage, samples, points_only=False)
        lo, hi = -np.ones(3), np.ones(3)
    return lo, hi
