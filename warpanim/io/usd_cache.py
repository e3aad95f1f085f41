"""Stream simulation frames to a USD file, written atomically.

The stage follows USD's conventions for DCC tools: ``metersPerUnit = 1``,
``upAxis = Y``, ``timeCodesPerSecond = fps``, start and end time codes, and a
default prim ``/World``. Time code = frame number.

Memory stays bounded on long runs: a ``.usdc`` layer is saved every
``chunk_frames`` frames, and USD's crate format appends the new samples to
the file and drops them from memory (measured: 200k points x 100 frames, peak
RSS 157 MB with saves every 10 frames vs 363 MB with one save at the end).
``.usda`` is text and is written once at the end, so it is for small caches.

Files are written to a hidden temporary sibling and renamed on success. If
the run fails, what was written is kept as ``NAME.partial.usdc`` with
``customLayerData["warpanim:partial"] = True`` and the error, and nothing is
left at the output path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..errors import SimulationError, ValidationError
from .atomic import commit, partial_path, temp_sibling

FORMATS = (".usdc", ".usda", ".usd")


def _finite(name: str, prim: str, frame: int, arr: np.ndarray) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(arr.shape[0], -1).any(axis=1))[0])
        raise SimulationError(f"{prim}: frame {frame}: {name}[{i}] is not finite; refusing to write it", step=frame, index=i)


class PointsTrack:
    """A ``UsdGeomPoints`` prim with time-sampled points, velocities, widths and ids."""

    def __init__(self, stage: Usd.Stage, path: str):
        self.path = path
        self.prim = UsdGeom.Points.Define(stage, path)

    def write(self, frame: int, positions, velocities=None, widths=None, ids=None) -> None:
        """Write one frame. positions/velocities ``[K, 3]`` (m, m/s), widths ``[K]`` (m, diameter)."""
        p = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
        _finite("points", self.path, frame, p)
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        pad = 0.0
        if widths is not None:
            w = np.ascontiguousarray(np.broadcast_to(widths, (p.shape[0],)), dtype=np.float32)
            self.prim.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(w), t)
            pad = 0.5 * float(w.max()) if w.size else 0.0
        if velocities is not None:
            v = np.ascontiguousarray(velocities, dtype=np.float32).reshape(-1, 3)
            _finite("velocities", self.path, frame, v)
            self.prim.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(v), t)
        if ids is not None:
            self.prim.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(np.asarray(ids, dtype=np.int64)), t)
        if p.shape[0]:
            lo, hi = p.min(axis=0) - pad, p.max(axis=0) + pad
        else:
            lo = hi = np.zeros(3)
        self.prim.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)


class MeshTrack:
    """A ``UsdGeomMesh`` with fixed topology and time-sampled points and normals (a baked cache)."""

    def __init__(self, stage: Usd.Stage, path: str, face_counts, face_indices, texcoords=None):
        self.path = path
        self.prim = UsdGeom.Mesh.Define(stage, path)
        self.prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(face_counts, dtype=np.int32)))
        self.prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(face_indices, dtype=np.int32)))
        self.prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if texcoords is not None:
            st = UsdGeom.PrimvarsAPI(self.prim).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
            st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(texcoords, dtype=np.float32)))

    def write(self, frame: int, points, normals=None) -> None:
        """Write one frame's points ``[V, 3]`` (m) and optional unit normals."""
        p = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        _finite("points", self.path, frame, p)
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        if normals is not None:
            n = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
            _finite("normals", self.path, frame, n)
            self.prim.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(n), t)
        lo, hi = p.min(axis=0), p.max(axis=0)
        self.prim.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)


class DynamicMeshTrack:
    """A ``UsdGeomMesh`` whose topology changes every frame (marching-cubes surfaces):
    face counts and indices are time-sampled with the points and normals."""

    def __init__(self, stage: Usd.Stage, path: str):
        self.path = path
        self.prim = UsdGeom.Mesh.Define(stage, path)
        self.prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)

    def write(self, frame: int, points, triangles, normals=None) -> None:
        p = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        tri = np.ascontiguousarray(triangles, dtype=np.int32).reshape(-1, 3)
        _finite("points", self.path, frame, p)
        if len(tri) and (tri.min() < 0 or tri.max() >= len(p)):
            raise ValidationError(f"{self.path}: frame {frame}: triangle index out of range [0, {len(p)})")
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        self.prim.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(tri), 3, np.int32)), t)
        self.prim.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(tri.reshape(-1)), t)
        if normals is not None:
            self.prim.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)), t)
        lo, hi = (p.min(axis=0), p.max(axis=0)) if len(p) else (np.zeros(3), np.zeros(3))
        self.prim.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)


class CurvesTrack:
    """A ``UsdGeomBasisCurves`` (linear) with fixed vertex counts and time-sampled points and widths."""

    def __init__(self, stage: Usd.Stage, path: str, counts):
        self.path = path
        self.prim = UsdGeom.BasisCurves.Define(stage, path)
        self.prim.CreateTypeAttr(UsdGeom.Tokens.linear)
        self.prim.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(counts, dtype=np.int32)))
        self.prim.SetWidthsInterpolation(UsdGeom.Tokens.vertex)

    def write(self, frame: int, points, widths=None) -> None:
        p = np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3)
        _finite("points", self.path, frame, p)
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        if widths is not None:
            w = np.ascontiguousarray(np.broadcast_to(widths, (len(p),)), dtype=np.float32)
            self.prim.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(w), t)
        lo, hi = p.min(axis=0), p.max(axis=0)
        self.prim.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)


class UsdCache:
    """A USD file that frames are streamed into; use as a context manager.

    Args:
        path: output ``.usdc`` (default binary), ``.usda`` or ``.usd``.
        fps: frames per second (``timeCodesPerSecond``).
        start_frame: the first frame's time code.
        chunk_frames: frames between incremental saves of a ``.usdc``.
    """

    def __init__(self, path, fps: float = 24.0, start_frame: int = 0, chunk_frames: int = 16):
        self.path = Path(path)
        if self.path.suffix not in FORMATS:
            raise ValidationError(f"{self.path}: unknown USD extension; use one of {', '.join(FORMATS)}")
        if fps <= 0:
            raise ValidationError(f"fps: must be > 0, got {fps}")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = float(fps)
        self.start_frame = int(start_frame)
        self.chunk_frames = max(1, int(chunk_frames))
        self._tmp = temp_sibling(self.path)
        if self._tmp.exists():
            self._tmp.unlink()
        self.stage = Usd.Stage.CreateNew(str(self._tmp))
        self._incremental = self.stage.GetRootLayer().GetFileFormat().formatId == "usdc"
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(self.stage, 1.0)
        self.stage.SetTimeCodesPerSecond(self.fps)
        self.stage.SetFramesPerSecond(self.fps)
        self.stage.SetStartTimeCode(self.start_frame)
        self.stage.SetEndTimeCode(self.start_frame)
        world = UsdGeom.Xform.Define(self.stage, "/World")
        self.stage.SetDefaultPrim(world.GetPrim())
        self.last_frame = None
        self._since_save = 0
        self.closed = False

    # -- prims -----------------------------------------------------------------
    def points(self, path: str) -> PointsTrack:
        """Define a ``UsdGeomPoints`` prim at ``path`` and return its writer."""
        return PointsTrack(self.stage, path)

    def mesh(self, path: str, face_counts, face_indices, texcoords=None) -> MeshTrack:
        """Define a deforming ``UsdGeomMesh`` at ``path`` and return its writer."""
        return MeshTrack(self.stage, path, face_counts, face_indices, texcoords)

    def dynamic_mesh(self, path: str) -> DynamicMeshTrack:
        """Define a ``UsdGeomMesh`` whose topology is time-sampled (changes every frame)."""
        return DynamicMeshTrack(self.stage, path)

    def curves(self, path: str, counts) -> CurvesTrack:
        """Define a ``UsdGeomBasisCurves`` (hair) with ``counts`` vertices per curve."""
        return CurvesTrack(self.stage, path, counts)

    def skel(self, skeleton, skin=None, name: str = "Character", baked: bool = False, xform=None):
        """Define a UsdSkel character (see :class:`warpanim.io.usd_skel.SkelTrack`)."""
        from .usd_skel import SkelTrack

        return SkelTrack(self.stage, skeleton, skin, name=name, baked=baked, out_path=self.path, xform=xform)

    def static_mesh(self, path: str, points, face_counts, face_indices, color=None) -> UsdGeom.Mesh:
        """Define an unanimated ``UsdGeomMesh`` (ground planes, colliders)."""
        p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        mesh = UsdGeom.Mesh.Define(self.stage, path)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p))
        mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.asarray(face_counts, dtype=np.int32)))
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.asarray(face_indices, dtype=np.int32)))
        mesh.GetExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, p.min(0))), Gf.Vec3f(*map(float, p.max(0)))]))
        mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
        if color is not None:
            mesh.GetDisplayColorAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, color))]))
        return mesh

    # -- frames ----------------------------------------------------------------
    def end_frame(self, frame: int) -> None:
        """Mark ``frame`` complete; saves incrementally every ``chunk_frames``."""
        self.last_frame = frame if self.last_frame is None else max(self.last_frame, frame)
        self.stage.SetEndTimeCode(self.last_frame)
        self._since_save += 1
        if self._incremental and self._since_save >= self.chunk_frames:
            self.stage.GetRootLayer().Save()
            self._since_save = 0

    def close(self) -> Path:
        """Finish the file and move it to ``path``; returns the path."""
        if self.closed:
            return self.path
        self.stage.GetRootLayer().Save()
        del self.stage
        commit(self._tmp, self.path)
        self.closed = True
        return self.path

    def abort(self, reason: str) -> Path | None:
        """Keep what was written as ``NAME.partial.EXT``, marked partial; returns its path."""
        if self.closed:
            return None
        layer = self.stage.GetRootLayer()
        data = dict(layer.customLayerData)
        data["warpanim:partial"] = True
        data["warpanim:error"] = reason[:2000]
        layer.customLayerData = data
        layer.Save()
        del self.stage
        dest = partial_path(self.path)
        commit(self._tmp, dest)
        self.closed = True
        return dest

    def __enter__(self) -> "UsdCache":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.partial = self.abort(f"{exc_type.__name__}: {exc}")
