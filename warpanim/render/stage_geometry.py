"""Read renderable geometry (points and meshes) from a USD stage at a time code."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ..errors import ValidationError
from ..io.usd_math import from_usd_matrix, transform_points, transform_vectors
from ..io.usd_mesh import triangulate

__all__ = [
    "CurvesGeom",
    "MeshGeom",
    "PointsGeom",
    "bounds",
    "frame_geometry",
    "open_stage",
    "skinned_points",
    "time_range",
    "triangulate",
]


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
    animated: bool = False  # skinned or time-sampled (frames the camera; a ground plane does not)


@dataclass
class CurvesGeom:
    path: str
    points: np.ndarray  # [K, 3]
    counts: np.ndarray  # vertices per curve
    color: tuple


def open_stage(path) -> Usd.Stage:
    from pathlib import Path

    if not Path(path).is_file():
        raise ValidationError(f"{path}: no such file")
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    return stage


def skinned_points(stage: Usd.Stage, prim: Usd.Prim, time: Usd.TimeCode, cache: UsdSkel.Cache, skel_out=None):
    """Points of a UsdSkel-bound mesh as USD evaluates them (blend shapes, then LBS), or None.

    They are in the skeleton's space: ``skel_out`` (a list) receives the Skeleton prim, whose
    local-to-world transform places them.
    """
    root = UsdSkel.Root.Find(prim)
    if not root:
        return None
    cache.Populate(root, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
    skin_q = cache.GetSkinningQuery(prim)
    skel = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    if not skin_q or not skel or not skin_q.HasJointInfluences():
        return None
    if skel_out is not None:
        skel_out.append(skel.GetPrim())
    skel_q = cache.GetSkelQuery(skel)
    pts = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
    b = UsdSkel.BindingAPI(prim)
    anim_q = skel_q.GetAnimQuery()
    if b.GetBlendShapeTargetsRel().GetTargets() and anim_q:
        bq = UsdSkel.BlendShapeQuery(b)
        weights = anim_q.ComputeBlendShapeWeights(time)
        mapper = skin_q.GetBlendShapeMapper()
        if mapper:
            weights = mapper.Remap(weights)
        sub_w, shape_i, sub_i = bq.ComputeSubShapeWeights(weights)
        bq.ComputeDeformedPoints(
            sub_w, shape_i, sub_i, bq.ComputeBlendShapePointIndices(), bq.ComputeSubShapePointOffsets(), pts
        )
    if not skin_q.ComputeSkinnedPoints(skel_q.ComputeSkinningTransforms(time), pts, time):
        return None
    return np.asarray(pts, dtype=np.float64)


def frame_geometry(stage: Usd.Stage, time: float):
    """All Points and Mesh prims at ``time``, in world space.

    UsdSkel-bound meshes are skinned with UsdSkel itself, unless the file also
    holds a baked copy (a mesh tagged ``warpanim:bakedFrom``), which is drawn
    instead.
    """
    t = Usd.TimeCode(time)
    xf = UsdGeom.XformCache(t)
    up = _up_rotation(stage)
    out = []
    prims = list(stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
    baked = {
        str(p.GetCustomDataByKey("warpanim:bakedFrom")) for p in prims if p.GetCustomDataByKey("warpanim:bakedFrom")
    }
    skel_cache = UsdSkel.Cache()
    for prim in prims:
        if not prim.IsActive() or UsdGeom.Imageable(prim).ComputeVisibility(t) == UsdGeom.Tokens.invisible:
            continue
        if prim.IsA(UsdGeom.Points):
            g = UsdGeom.Points(prim)
            p = np.asarray(g.GetPointsAttr().Get(t) or [], dtype=np.float64).reshape(-1, 3)
            w = g.GetWidthsAttr().Get(t)
            w = np.full(len(p), 0.02) if w is None or len(w) != len(p) else np.asarray(w, dtype=np.float64)
            v = g.GetVelocitiesAttr().Get(t)
            v = np.asarray(v, dtype=np.float64).reshape(-1, 3) if v is not None and len(v) == len(p) else None
            p, v = _to_world(xf, prim, p, v, up)
            out.append(PointsGeom(str(prim.GetPath()), p, w, v))
        elif prim.IsA(UsdGeom.BasisCurves):
            g = UsdGeom.BasisCurves(prim)
            p = np.asarray(g.GetPointsAttr().Get(t) or [], dtype=np.float64).reshape(-1, 3)
            p, _ = _to_world(xf, prim, p, None, up)
            col = g.GetDisplayColorAttr().Get(t)
            out.append(
                CurvesGeom(
                    str(prim.GetPath()),
                    p,
                    np.asarray(g.GetCurveVertexCountsAttr().Get(t) or [], dtype=np.int64),
                    tuple(col[0]) if col else (0.35, 0.22, 0.12),
                )
            )
        elif prim.IsA(UsdGeom.Mesh):
            if str(prim.GetPath()) in baked:
                continue
            g = UsdGeom.Mesh(prim)
            p = None
            if prim.HasAPI(UsdSkel.BindingAPI):
                where = []
                try:
                    p = skinned_points(stage, prim, t, skel_cache, where)
                except Exception as e:  # pxr.Tf.ErrorException from a rig UsdSkel cannot evaluate
                    warnings.warn(f"{prim.GetPath()}: UsdSkel could not skin it ({e}); drawn unskinned", stacklevel=2)
                    p = None
                if p is not None:  # skel-space points, placed by the skeleton's transform
                    p, _ = _to_world(xf, where[0] if where else prim, p, None, up)
                    tris = triangulate(
                        g.GetFaceVertexCountsAttr().Get(t) or [], g.GetFaceVertexIndicesAttr().Get(t) or []
                    )
                    out.append(MeshGeom(str(prim.GetPath()), p, tris, _color(g, t), animated=True))
                    continue
            p = np.asarray(g.GetPointsAttr().Get(t) or [], dtype=np.float64).reshape(-1, 3)
            tris = triangulate(g.GetFaceVertexCountsAttr().Get(t) or [], g.GetFaceVertexIndicesAttr().Get(t) or [])
            p, _ = _to_world(xf, prim, p, None, up)
            out.append(
                MeshGeom(str(prim.GetPath()), p, tris, _color(g, t), animated=g.GetPointsAttr().GetNumTimeSamples() > 1)
            )
    return out


def _color(mesh, t):
    col = mesh.GetDisplayColorAttr().Get(t)
    return tuple(col[0]) if col else (0.78, 0.62, 0.45)


def _up_rotation(stage) -> np.ndarray:
    """``[4, 4]`` turning a Z-up stage Y-up (``(x, y, z) -> (x, z, -y)``); identity for Y-up."""
    m = np.eye(4)
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        m[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    return m


def _to_world(xf, prim, p, v, up=None):
    m = from_usd_matrix(xf.GetLocalToWorldTransform(prim))
    if up is not None:
        m = up @ m
    if np.allclose(m, np.eye(4)):
        return p, v
    return transform_points(m, p), None if v is None else transform_vectors(m, v)


def time_range(stage: Usd.Stage) -> tuple[float, float]:
    return stage.GetStartTimeCode(), stage.GetEndTimeCode()


def bounds(stage: Usd.Stage, samples: int = 12, points_only: bool = True):
    """Axis-aligned bounds of the animated geometry (points, skinned or
    time-sampled meshes) over sampled times (m); all geometry if none moves."""
    t0, t1 = time_range(stage)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for t in np.linspace(t0, t1, max(1, samples)):
        for g in frame_geometry(stage, float(t)):
            if points_only and isinstance(g, MeshGeom) and not g.animated:
                continue
            if len(g.points):
                lo = np.minimum(lo, g.points.min(0))
                hi = np.maximum(hi, g.points.max(0))
    if not np.all(np.isfinite(lo)):
        if points_only:
            return bounds(stage, samples, points_only=False)
        lo, hi = -np.ones(3), np.ones(3)
    return lo, hi
