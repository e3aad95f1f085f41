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
from pxr import Gf, Usd, UsdGeom, Vt

from ..errors import ValidationError
from .atomic import commit, partial_path, temp_sibling
from .usd_math import extent_value
from .usd_skel_tracks import CrowdTrack, SkelTrack
from .usd_tracks import AttributeTrack, CurvesTrack, DynamicMeshTrack, MeshTrack, PointsTrack

__all__ = [
    "AttributeTrack",
    "CrowdTrack",
    "CurvesTrack",
    "DynamicMeshTrack",
    "MeshTrack",
    "PointsTrack",
    "SkelTrack",
    "UsdCache",
]

FORMATS = (".usdc", ".usda", ".usd")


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

    def mesh(
        self, path: str, face_counts, face_indices, texcoords=None, color=None, double_sided: bool = False
    ) -> MeshTrack:
        """Define a deforming ``UsdGeomMesh`` at ``path`` and return its writer."""
        return MeshTrack(self.stage, path, face_counts, face_indices, texcoords, color=color, double_sided=double_sided)

    def dynamic_mesh(self, path: str) -> DynamicMeshTrack:
        """Define a ``UsdGeomMesh`` whose topology is time-sampled (changes every frame)."""
        return DynamicMeshTrack(self.stage, path)

    def curves(self, path: str, counts) -> CurvesTrack:
        """Define a ``UsdGeomBasisCurves`` (hair) with ``counts`` vertices per curve."""
        return CurvesTrack(self.stage, path, counts)

    def skel(self, skeleton, skin=None, name: str = "Character", baked: bool = False, xform=None) -> SkelTrack:
        """Define a UsdSkel character ``/World/<name>`` (see :class:`~warpanim.io.usd_skel_tracks.SkelTrack`)."""
        return SkelTrack(self.stage, skeleton, skin, name=name, baked=baked, out_path=self.path, xform=xform)

    def crowd(
        self,
        skeleton,
        skin=None,
        count: int = 1,
        path: str = "/World/Crowd",
        name: str = "character",
        prototype: str = "/_prototypes/Character",
        instanced: bool = False,
    ) -> CrowdTrack:
        """Define ``count`` UsdSkel characters sharing one prototype (see :class:`~warpanim.io.usd_skel_tracks.CrowdTrack`)."""
        return CrowdTrack(
            self.stage,
            skeleton,
            skin,
            count,
            path=path,
            name=name,
            prototype=prototype,
            instanced=instanced,
            out_path=self.path,
        )

    def bodies(self, model, path: str | None = "/World/Bodies", bodies=None, colors=None, purpose=None):
        """One ``Xform`` per rigid body (see :class:`~warpanim.io.usd_bodies.BodiesTrack`)."""
        from .usd_bodies import BodiesTrack

        return BodiesTrack(self.stage, model, path, bodies=bodies, colors=colors, purpose=purpose)

    def body_instancer(self, model, path: str = "/World/Bodies", colors=None):
        """Rigid bodies as one ``PointInstancer`` (see :class:`~warpanim.io.usd_bodies.BodyInstancerTrack`)."""
        from .usd_bodies import BodyInstancerTrack

        return BodyInstancerTrack(self.stage, model, path, colors=colors)

    def attribute(self, prim_path: str, name: str, type_name: str = "string") -> AttributeTrack:
        """A time-sampled custom attribute on the prim at ``prim_path`` (defined if absent)."""
        prim = self.stage.GetPrimAtPath(prim_path) or self.stage.DefinePrim(prim_path)
        return AttributeTrack(prim, name, type_name)

    def static_mesh(self, path: str, points, face_counts, face_indices, color=None) -> UsdGeom.Mesh:
        """Define an unanimated ``UsdGeomMesh`` (ground planes, colliders)."""
        p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        mesh = UsdGeom.Mesh.Define(self.stage, path)
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p))
        mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.asarray(face_counts, dtype=np.int32)))
        mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.asarray(face_indices, dtype=np.int32)))
        mesh.GetExtentAttr().Set(extent_value(p.min(0), p.max(0)))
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
