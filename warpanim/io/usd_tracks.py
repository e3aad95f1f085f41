"""Per-frame writers of geometry prims ("tracks") on an open USD stage.

Each track defines its prim once and :meth:`write` adds one frame's time
samples, with the extent, after checking the values are finite (a
non-finite value is a :class:`~warpanim.errors.SimulationError` naming the
prim, frame and element, never a NaN in the file). Points are ``[K, 3]`` in
metres; Warp arrays on a device are accepted where noted and cost one
device-to-host copy per frame (:class:`~warpanim.io.staging.HostBlock`).
"""

from __future__ import annotations

import numpy as np
import warp as wp
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..errors import SimulationError, ValidationError
from .staging import HostBlock, Vec3Rows
from .usd_math import extent, extent_value


def check_finite(name: str, prim: str, frame: int, arr: np.ndarray) -> None:
    """Raise a :class:`SimulationError` naming the first non-finite row of ``arr``."""
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(arr.shape[0], -1).any(axis=1))[0])
        raise SimulationError(
            f"{prim}: frame {frame}: {name}[{i}] is not finite; refusing to write it", step=frame, index=i
        )


def finite_extent(name: str, prim: str, frame: int, p: np.ndarray):
    """``(lo, hi)`` of points ``[K, 3]``, checking on the way that every point is finite."""
    lo, hi = extent(p)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        check_finite(name, prim, frame, p)
    return lo, hi


def set_look(gprim, color=None, double_sided: bool = False) -> None:
    """A constant ``displayColor`` (one RGB, 0..1) and, for thin sheets, ``doubleSided`` on ``gprim``."""
    if color is not None:
        rgb = np.asarray(color, dtype=np.float64).reshape(-1)
        if rgb.shape != (3,) or not np.all(np.isfinite(rgb)):
            raise ValidationError(f"{gprim.GetPath()}: color must be three finite numbers (RGB), got {color!r}")
        gprim.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, rgb))]))
    if double_sided:
        gprim.CreateDoubleSidedAttr(True)


def _vec3(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32).reshape(-1, 3)


class PointsTrack:
    """A ``UsdGeomPoints`` prim with time-sampled points, velocities, widths and ids
    (``color``: a constant ``displayColor``)."""

    def __init__(self, stage: Usd.Stage, path: str, color=None):
        self.path = path
        self.prim = UsdGeom.Points.Define(stage, path)
        set_look(self.prim, color)

    def write(self, frame: int, positions, velocities=None, widths=None, ids=None) -> None:
        """Write one frame. positions/velocities ``[K, 3]`` (m, m/s), widths ``[K]`` (m, diameter)."""
        p = _vec3(positions)
        lo, hi = finite_extent("points", self.path, frame, p)
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        pad = 0.0
        if widths is not None:
            w = np.ascontiguousarray(np.broadcast_to(widths, (p.shape[0],)), dtype=np.float32)
            check_finite("widths", self.path, frame, w)
            self.prim.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(w), t)
            pad = 0.5 * float(w.max()) if w.size and len(p) else 0.0
        if velocities is not None:
            v = _vec3(velocities)
            check_finite("velocities", self.path, frame, v)
            self.prim.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(v), t)
        if ids is not None:
            self.prim.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(np.asarray(ids, dtype=np.int64)), t)
        self.prim.GetExtentAttr().Set(extent_value(lo, hi, pad), t)


class MeshTrack:
    """A ``UsdGeomMesh`` with fixed topology and time-sampled points and normals (a baked cache).

    ``color`` sets a constant ``displayColor``; ``double_sided`` marks thin
    sheets (cloth) to be drawn from both sides.
    """

    def __init__(
        self,
        stage: Usd.Stage,
        path: str,
        face_counts,
        face_indices,
        texcoords=None,
        color=None,
        double_sided: bool = False,
    ):
        self.path = path
        self.prim = UsdGeom.Mesh.Define(stage, path)
        self.prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(face_counts, dtype=np.int32)))
        self.prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(face_indices, dtype=np.int32)))
        self.prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if texcoords is not None:
            st = UsdGeom.PrimvarsAPI(self.prim).CreatePrimvar(
                "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
            )
            st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(texcoords, dtype=np.float32)))
        set_look(self.prim, color, double_sided)
        self._block: HostBlock | None = None

    def write(self, frame: int, points, normals=None) -> None:
        """Write one frame's points ``[V, 3]`` (m) and optional unit normals.

        ``points``/``normals`` may be Warp arrays (``[V]`` or ``[N, V]`` vec3, e.g.
        :meth:`Rig.evaluate_device`'s, all rows as one mesh): both then come to
        the host in one copy.
        """
        if isinstance(points, wp.array):
            if self._block is None:
                self._block = HostBlock(points.device)
            parts = [Vec3Rows(points, name=f"{self.path}: points")]
            if normals is not None:
                parts.append(Vec3Rows(normals, name=f"{self.path}: normals"))
            views = self._block.gather(parts)
            points, normals = views[0], (views[1] if normals is not None else None)
        self.write_host(frame, _vec3(points), None if normals is None else _vec3(normals))

    def write_host(self, frame: int, p: np.ndarray, n: np.ndarray | None = None) -> None:
        """:meth:`write` for float32 ``[V, 3]`` numpy points (and normals)."""
        lo, hi = finite_extent("points", self.path, frame, p)
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        if n is not None:
            if not np.isfinite(n.sum()):
                check_finite("normals", self.path, frame, n)
            self.prim.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(n), t)
        self.prim.GetExtentAttr().Set(extent_value(lo, hi), t)


class DynamicMeshTrack:
    """A ``UsdGeomMesh`` whose topology changes every frame (marching-cubes surfaces):
    face counts and indices are time-sampled with the points and normals (``color``,
    ``double_sided`` as for :class:`MeshTrack`)."""

    def __init__(self, stage: Usd.Stage, path: str, color=None, double_sided: bool = False):
        self.path = path
        self.prim = UsdGeom.Mesh.Define(stage, path)
        self.prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        set_look(self.prim, color, double_sided)

    def write(self, frame: int, points, triangles, normals=None) -> None:
        p = _vec3(points)
        tri = np.ascontiguousarray(triangles, dtype=np.int32).reshape(-1, 3)
        lo, hi = finite_extent("points", self.path, frame, p)
        if len(tri) and (tri.min() < 0 or tri.max() >= len(p)):
            raise ValidationError(f"{self.path}: frame {frame}: triangle index out of range [0, {len(p)})")
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        self.prim.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(tri), 3, np.int32)), t)
        self.prim.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(tri.reshape(-1)), t)
        if normals is not None:
            n = _vec3(normals)
            check_finite("normals", self.path, frame, n)
            self.prim.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(n), t)
        self.prim.GetExtentAttr().Set(extent_value(lo, hi), t)


class CurvesTrack:
    """A ``UsdGeomBasisCurves`` (linear) with fixed vertex counts and time-sampled points and widths
    (``color``: a constant ``displayColor``)."""

    def __init__(self, stage: Usd.Stage, path: str, counts, color=None):
        self.path = path
        self.prim = UsdGeom.BasisCurves.Define(stage, path)
        self.prim.CreateTypeAttr(UsdGeom.Tokens.linear)
        self.prim.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(counts, dtype=np.int32)))
        self.prim.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        set_look(self.prim, color)

    def write(self, frame: int, points, widths=None) -> None:
        p = _vec3(points)
        lo, hi = finite_extent("points", self.path, frame, p)
        t = Usd.TimeCode(frame)
        self.prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        if widths is not None:
            w = np.ascontiguousarray(np.broadcast_to(widths, (len(p),)), dtype=np.float32)
            check_finite("widths", self.path, frame, w)
            self.prim.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(w), t)
        self.prim.GetExtentAttr().Set(extent_value(lo, hi), t)


_TYPES = {
    "string": Sdf.ValueTypeNames.String,
    "token": Sdf.ValueTypeNames.Token,
    "float": Sdf.ValueTypeNames.Float,
    "double": Sdf.ValueTypeNames.Double,
    "int": Sdf.ValueTypeNames.Int,
    "bool": Sdf.ValueTypeNames.Bool,
}


class AttributeTrack:
    """A time-sampled custom attribute (``warpanim:state`` on a character, say) of one of
    the types ``string``, ``token``, ``float``, ``double``, ``int``, ``bool``."""

    def __init__(self, prim: Usd.Prim, name: str, type_name: str = "string"):
        if type_name not in _TYPES:
            raise ValidationError(f"attribute {name}: type {type_name!r} is not one of {', '.join(_TYPES)}")
        self.path = f"{prim.GetPath()}.{name}"
        self.attr = prim.CreateAttribute(name, _TYPES[type_name])

    def write(self, frame: int, value) -> None:
        if isinstance(value, float) and not np.isfinite(value):
            raise SimulationError(
                f"{self.path}: frame {frame}: value {value} is not finite; refusing to write it", step=frame, index=0
            )
        self.attr.Set(value, Usd.TimeCode(frame))
