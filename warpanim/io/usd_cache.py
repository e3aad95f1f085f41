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
left at the output path. The partial file holds complete frames only (the
samples of a frame that was being written are dropped); a run that failed
before its first frame was complete leaves nothing. Inside ``with cache:``
SIGTERM is handled like SIGINT, and the final save (or the partial save) is
shielded from a second signal. Temporary files of runs that were killed
outright (SIGKILL) are removed by the next cache opened at the same path,
with a :class:`StaleFileWarning` naming each.
"""

from __future__ import annotations

import contextlib
import functools
import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, Vt

from ..errors import Interrupted, ValidationError
from .atomic import (
    check_output,
    commit,
    deferred_signals,
    partial_path,
    remove_stale,
    temp_sibling,
    terminate_as_interrupt,
)
from .usd_math import extent_value
from .usd_skel_tracks import CrowdTrack, SkelTrack
from .usd_tracks import AttributeTrack, CurvesTrack, DynamicMeshTrack, MeshTrack, PointsTrack
from .usd_volume import VolumeTrack

if TYPE_CHECKING:
    from .usd_bodies import BodiesTrack, BodyInstancerTrack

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


class StaleFileWarning(UserWarning):
    """A temporary file of a killed run was found beside the output and removed."""


def _tf_message(exc: Exception) -> str:
    """The quoted reason of a ``Tf.ErrorException`` (its text is several lines of C++ locations)."""
    import re

    found = re.findall(r" : '(.*?)'\s*$", str(exc), flags=re.M)
    return found[-1] if found else " ".join(str(exc).split())[:300]


def _old_form(convert, old_keys=()):
    """Let a writer also take its 0.1.0 argument order (the thing first, the path after)
    for one release: a first argument that is not a path (or an ``old_keys`` keyword) is
    the old form, which ``convert`` maps to the new one, with a DeprecationWarning naming it."""

    def wrap(new):
        @functools.wraps(new)
        def writer(self, *args, **kwargs):
            if args:  # the new form's first argument is the path (bodies: None for /World)
                old = args[0] is not None and not isinstance(args[0], (str, Sdf.Path))
            else:
                old = any(k in kwargs for k in old_keys)
            if old:
                args, kwargs, hint = convert(*args, **kwargs)
                warnings.warn(
                    f"UsdCache.{new.__name__}() with the {hint[0]} first is deprecated and goes in the next "
                    f"release; write {hint[1]} (the prim path first)",
                    DeprecationWarning,
                    stacklevel=2,
                )
            return new(self, *args, **kwargs)

        return writer

    return wrap


def _skel_old(skeleton, skin=None, name: str = "Character", baked: bool = False, xform=None):
    path = f"/World/{name}"
    return (
        (path, skeleton, skin),
        dict(baked=baked, xform=xform),
        ("skeleton", f"cache.skel({path!r}, skeleton, skin, ...)"),
    )


def _crowd_old(
    skeleton,
    skin=None,
    count: int = 1,
    path: str = "/World/Crowd",
    name: str = "character",
    prototype: str = "/_prototypes/Character",
    instanced: bool = False,
):
    kw = dict(name=name, prototype=prototype, instanced=instanced)
    return (path, skeleton, skin, count), kw, ("skeleton", f"cache.crowd({path!r}, skeleton, skin, count, ...)")


def _bodies_old(model, path="/World/Bodies", bodies=None, colors=None, purpose=None):
    kw = dict(bodies=bodies, colors=colors, purpose=purpose)
    return (path, model), kw, ("model", f"cache.bodies({path!r}, system)")


def _body_instancer_old(model, path: str = "/World/Bodies", colors=None):
    return (path, model), dict(colors=colors), ("model", f"cache.body_instancer({path!r}, system)")


class UsdCache:
    """A USD file that frames are streamed into; use as a context manager.

    Args:
        path: output ``.usdc`` (default binary), ``.usda`` or ``.usd``.
        fps: frames per second (``timeCodesPerSecond``).
        start_frame: the first frame's time code.
        chunk_frames: frames between incremental saves of a ``.usdc``.
    """

    def __init__(self, path, fps: float = 24.0, start_frame: int = 0, chunk_frames: int = 16):
        from ..validate import check_scalar

        self.path = check_output(path, FORMATS, what="UsdCache")
        self.fps = check_scalar("fps", fps, positive=True)
        self.start_frame = int(check_scalar("start_frame", start_frame))
        self.chunk_frames = max(1, int(chunk_frames))
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValidationError(f"UsdCache {self.path}: cannot make the folder ({exc.strerror or exc})") from None
        for stale in remove_stale(self.path):
            warnings.warn(
                f"removed {stale}, the temporary file of an earlier run that was killed", StaleFileWarning, stacklevel=2
            )
        self._tmp = temp_sibling(self.path)
        if self._tmp.exists():
            self._tmp.unlink()
        try:
            self.stage = Usd.Stage.CreateNew(str(self._tmp))
        except Tf.ErrorException as exc:
            with contextlib.suppress(OSError):
                self._tmp.unlink()
            raise ValidationError(f"UsdCache {self.path}: USD cannot create it ({_tf_message(exc)})") from None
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
        self.partial = None
        self._signals = None

    # -- prims -----------------------------------------------------------------
    # Every writer takes the prim path first and the thing to write second; the
    # options that USD shows (``color``: one RGB in 0..1 as a constant
    # ``displayColor``; ``double_sided`` for thin sheets) are keywords of the
    # writer, so scenes never reach for the prim.
    def points(self, path: str, *, color=None) -> PointsTrack:
        """Define a ``UsdGeomPoints`` prim at ``path`` and return its writer."""
        return PointsTrack(self.stage, path, color=color)

    def mesh(
        self, path: str, face_counts, face_indices=None, texcoords=None, color=None, double_sided: bool = False
    ) -> MeshTrack:
        """Define a deforming ``UsdGeomMesh`` at ``path`` and return its writer.

        ``face_counts, face_indices`` give the topology; a triangle mesh of the
        package (a cloth's :class:`~warpanim.sim.cloth.cloth.ClothMesh`, anything with
        ``triangles [F, 3]`` and ``texcoords``) may be passed instead, alone.
        """
        if face_indices is None and hasattr(face_counts, "triangles"):
            tri = np.asarray(face_counts.triangles).reshape(-1, 3)
            if texcoords is None:
                texcoords = getattr(face_counts, "texcoords", None)
            face_counts, face_indices = [3] * len(tri), tri.reshape(-1)
        if face_indices is None:
            raise ValidationError(f"{path}: mesh needs face_counts and face_indices (or a mesh with triangles)")
        return MeshTrack(self.stage, path, face_counts, face_indices, texcoords, color=color, double_sided=double_sided)

    def dynamic_mesh(self, path: str, *, color=None, double_sided: bool = False) -> DynamicMeshTrack:
        """Define a ``UsdGeomMesh`` whose topology is time-sampled (changes every frame)."""
        return DynamicMeshTrack(self.stage, path, color=color, double_sided=double_sided)

    def curves(self, path: str, counts, *, color=None) -> CurvesTrack:
        """Define a ``UsdGeomBasisCurves`` (hair) with ``counts`` vertices per curve."""
        return CurvesTrack(self.stage, path, counts, color=color)

    def volume(self, path: str, shape, spacing: float, origin=(0.0, 0.0, 0.0), fields=("density",)) -> VolumeTrack:
        """Define a ``UsdVol.Volume`` of dense grids ``shape`` cells of ``spacing`` m from
        ``origin`` (see :class:`~warpanim.io.usd_volume.VolumeTrack`)."""
        return VolumeTrack(self.stage, path, shape, spacing, origin, fields=fields)

    @_old_form(_skel_old, old_keys=("name",))
    def skel(self, path: str, skeleton, skin=None, *, baked: bool = False, xform=None, color=None) -> SkelTrack:
        """Define a UsdSkel character rooted at ``path`` (``/World/Wasp``; see
        :class:`~warpanim.io.usd_skel_tracks.SkelTrack`).

        ``skeleton`` is a :class:`~warpanim.rig.skeleton.Skeleton` (with ``skin``) or a
        :class:`~warpanim.rig.rig.Rig`; ``baked`` adds ``<path>Baked``, a plain mesh of
        the skinned points; ``xform`` (4x4, column vectors) places the character;
        ``color`` is the displayColor of the skinned (and baked) mesh.
        """
        if skin is None and hasattr(skeleton, "skeleton"):  # a Rig
            skeleton, skin = skeleton.skeleton, skeleton.skin
        return SkelTrack(
            self.stage, skeleton, skin, baked=baked, out_path=self.path, xform=xform, root_path=path, color=color
        )

    @_old_form(_crowd_old)
    def crowd(
        self,
        path: str,
        skeleton,
        skin=None,
        count: int = 1,
        *,
        name: str = "character",
        prototype: str = "/_prototypes/Character",
        instanced: bool = False,
    ) -> CrowdTrack:
        """Define ``count`` UsdSkel characters ``<path>/<name>_NNNN`` sharing one prototype
        (see :class:`~warpanim.io.usd_skel_tracks.CrowdTrack`)."""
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

    @_old_form(_bodies_old, old_keys=("model",))
    def bodies(self, path: str | None, system, *, bodies=None, colors=None, purpose=None) -> BodiesTrack:
        """One ``Xform`` per rigid body under ``path`` (``None``: straight under ``/World``);
        ``system`` is a :class:`~warpanim.sim.rigid.bodies.RigidBodySystem` or its model
        (see :class:`~warpanim.io.usd_bodies.BodiesTrack`)."""
        from .usd_bodies import BodiesTrack

        return BodiesTrack(self.stage, system, path, bodies=bodies, colors=colors, purpose=purpose)

    @_old_form(_body_instancer_old, old_keys=("model",))
    def body_instancer(self, path: str, system, *, colors=None) -> BodyInstancerTrack:
        """Rigid bodies (a ``RigidBodySystem`` or its model) as one ``PointInstancer`` at ``path``
        (see :class:`~warpanim.io.usd_bodies.BodyInstancerTrack`)."""
        from .usd_bodies import BodyInstancerTrack

        return BodyInstancerTrack(self.stage, system, path, colors=colors)

    def attribute(self, prim_path: str, name: str, type_name: str = "string") -> AttributeTrack:
        """A time-sampled custom attribute on the prim at ``prim_path`` (defined if absent)."""
        prim = self.stage.GetPrimAtPath(prim_path) or self.stage.DefinePrim(prim_path)
        return AttributeTrack(prim, name, type_name)

    def static_mesh(self, path: str, points, face_counts, face_indices, color=None) -> UsdGeom.Mesh:
        """Define an unanimated ``UsdGeomMesh`` (ground planes, colliders)."""
        from ..validate import as_float_array

        p = as_float_array(f"{path}: points", np.asarray(points).reshape(-1, 3), (None, 3)).astype(np.float32)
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
        """Finish the file and move it to ``path``; returns the path.

        An older ``NAME.partial.EXT`` beside it is removed (it is from a run
        this one replaces). A SIGINT/SIGTERM during the save waits for it and
        is raised after the rename.
        """
        if self.closed:
            return self.path
        with deferred_signals() as got:
            try:
                self.stage.GetRootLayer().Save()
                del self.stage
                commit(self._tmp, self.path)
            except BaseException:
                with contextlib.suppress(OSError):
                    self._tmp.unlink()
                self.closed = True
                raise
            self.closed = True
            with contextlib.suppress(OSError):
                partial_path(self.path).unlink()
        if got:
            raise Interrupted(got[0])
        return self.path

    def _drop_incomplete_frame(self) -> None:
        """Clear samples after the last completed frame (a frame cut off mid-write)."""
        last = -math.inf if self.last_frame is None else self.last_frame
        for prim in Usd.PrimRange.AllPrims(self.stage.GetPseudoRoot()):
            for attr in prim.GetAttributes():
                times = attr.GetTimeSamples()
                if times and times[-1] > last:
                    for t in times:
                        if t > last:
                            attr.ClearAtTime(t)

    def abort(self, reason: str) -> Path | None:
        """Keep the complete frames written as ``NAME.partial.EXT``, marked partial; returns its path.

        Nothing is kept (None is returned) when no frame was complete. Signals
        that arrive meanwhile are held and dropped: the run is ending anyway.
        """
        if self.closed:
            return None
        with deferred_signals():
            try:
                if self.last_frame is None:
                    del self.stage
                    with contextlib.suppress(OSError):
                        self._tmp.unlink()
                    return None
                self._drop_incomplete_frame()
                layer = self.stage.GetRootLayer()
                data = dict(layer.customLayerData)
                data["warpanim:partial"] = True
                data["warpanim:error"] = reason[:2000]
                data["warpanim:frames"] = int(self.last_frame - self.start_frame + 1)
                layer.customLayerData = data
                layer.Save()
                del self.stage
                dest = partial_path(self.path)
                commit(self._tmp, dest)
                return dest
            except Exception:
                with contextlib.suppress(OSError):
                    self._tmp.unlink()
                raise
            finally:
                self.closed = True

    def __enter__(self) -> "UsdCache":
        self._signals = terminate_as_interrupt()
        self._signals.__enter__()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self.close()
            else:
                why = f"{exc_type.__name__}: {exc}" if str(exc) else exc_type.__name__
                self.partial = self.abort(why)
        finally:
            if self._signals is not None:
                self._signals.__exit__(None, None, None)
                self._signals = None
