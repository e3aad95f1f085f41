"""Rigid bodies in USD: one ``Xform`` per body with time-sampled ``xformOp:translate``
and ``xformOp:orient`` over its shape (:class:`BodiesTrack`), or many bodies as one
``UsdGeomPointInstancer`` with time-sampled ``positions`` and ``orientations``
(:class:`BodyInstancerTrack`).

A body's transform is its centre-of-mass frame (``body_x``, ``body_q``: principal
axes); its shape is a static ``UsdGeomMesh`` in that frame, so what DCC tools show is
exactly the simulated pose. Quaternions cross the boundary in memory order
``(i, j, k, real)``, Warp's ``wp.quat`` layout. A non-finite pose is refused
(:class:`~warpanim.errors.SimulationError` naming the body and frame).
"""

from __future__ import annotations

import re

import numpy as np
import trimesh
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from ..errors import ValidationError
from ..kernels.sim.rigid import shapes as S
from .usd_math import extent_value
from .usd_tracks import check_finite

__all__ = ["BodiesTrack", "BodyInstancerTrack", "rigid_model", "shape_geometry"]


def shape_geometry(model, body: int, segments: int = 24) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body-frame render geometry of body ``body``: ``(points [K,3], face_counts,
    face_indices)``. Boxes are six quads; spheres, capsules and cylinders tessellated
    (``segments`` around, axis +y); meshes their own triangles."""
    kind = int(model.shape_type_host[body])
    size = model.shape_size_host[body]
    if kind == S.BOX:
        h = size
        p = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * h
        quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
        return p, np.full(6, 4), quads.reshape(-1)
    if kind == S.MESH:
        v, f = model.meshes[body]
        return np.asarray(v, float), np.full(len(f), 3), np.asarray(f).reshape(-1)
    if kind == S.SPHERE:
        m = trimesh.creation.uv_sphere(radius=size[0], count=[segments, segments])
    elif kind == S.CAPSULE:
        m = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[segments, segments])
    elif kind == S.CYLINDER:
        m = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=segments)
    else:
        raise ValidationError(f"body {body}: unknown shape type {kind}")
    if kind != S.SPHERE:  # trimesh's axis is z; ours is +y
        m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    return np.asarray(m.vertices, float), np.full(len(m.faces), 3), np.asarray(m.faces).reshape(-1)


def rigid_model(bodies):
    """The :class:`~warpanim.sim.rigid.bodies.RigidBodyModel` of ``bodies``: a
    ``RigidBodySystem`` (its ``model``) or the model itself."""
    model = getattr(bodies, "model", bodies)
    if not hasattr(model, "body_count"):
        raise ValidationError(f"bodies: expected a RigidBodySystem or a RigidBodyModel, got {type(bodies).__name__}")
    return model


def _define_shape(stage, path: str, model, body: int, color) -> UsdGeom.Mesh:
    p, counts, idx = shape_geometry(model, body)
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(p, dtype=np.float32)))
    mesh.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.asarray(counts, dtype=np.int32)))
    mesh.GetFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.asarray(idx, dtype=np.int32)))
    mesh.GetExtentAttr().Set(extent_value(p.min(0), p.max(0)))
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
    if color is not None:
        mesh.GetDisplayColorAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, color))]))
    return mesh


def _prim_name(name: str, used: set) -> str:
    base = re.sub(r"[^A-Za-z0-9_]", "_", name) or "body"
    if base[0].isdigit():
        base = "_" + base
    out, k = base, 1
    while out in used:
        out, k = f"{base}_{k}", k + 1
    used.add(out)
    return out


def _poses(x, q, n: int, where: str, frame: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.ascontiguousarray(np.asarray(x, dtype=np.float64).reshape(-1, 3))
    q = np.ascontiguousarray(np.asarray(q, dtype=np.float32).reshape(-1, 4))
    if x.shape[0] != n or q.shape[0] != n:
        raise ValidationError(f"{where}: expected {n} poses, got {x.shape[0]} positions and {q.shape[0]} orientations")
    check_finite("body_x", where, frame, x)
    check_finite("body_q", where, frame, q)
    return x, q


class BodiesTrack:
    """One ``Xform`` per body under ``path`` (named after the model's body names), each
    with ``xformOp:translate`` (double3) and ``xformOp:orient`` (quatf) sampled every
    :meth:`write`, and its shape as a child ``Mesh`` named ``Shape``.

    ``bodies`` selects which bodies (default all); ``colors`` one RGB per selected body.
    ``path=None`` puts the body Xforms straight under ``/World``. ``purpose`` (e.g.
    ``"guide"`` for physics proxies of a skinned character) is set on the ``path`` Xform.
    ``model`` is a ``RigidBodySystem`` or its ``RigidBodyModel``.
    """

    def __init__(
        self, stage: Usd.Stage, model, path: str | None = "/World/Bodies", bodies=None, colors=None, purpose=None
    ):
        self.stage = stage
        model = rigid_model(model)
        ids = np.arange(model.body_count) if bodies is None else np.asarray(bodies, dtype=int).reshape(-1)
        if ids.size and (ids.min() < 0 or ids.max() >= model.body_count):
            raise ValidationError(f"bodies: index out of range [0, {model.body_count})")
        self.ids = ids
        parent = "/World" if path is None else path
        if path is not None:
            group = UsdGeom.Xform.Define(stage, path)
            if purpose is not None:
                group.CreatePurposeAttr(purpose)
        used: set = set()
        self.paths, self._t, self._o = [], [], []
        for k, b in enumerate(ids):
            p = f"{parent}/{_prim_name(model.names[b], used)}"
            xf = UsdGeom.Xform.Define(stage, p)
            self._t.append(xf.AddTranslateOp())
            self._o.append(xf.AddOrientOp())
            _define_shape(stage, p + "/Shape", model, int(b), None if colors is None else colors[k])
            self.paths.append(p)

    def write(self, frame: int, x, q) -> None:
        """One frame of every selected body's pose: ``x [N,3]`` (m), ``q [N,4]`` (xyzw),
        given for ALL bodies of the model (or just the selected ones, in order)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
        if x.shape[0] != len(self.ids):
            x, q = x[self.ids], q[self.ids]
        x, q = _poses(x, q, len(self.ids), "bodies", frame)
        t = Usd.TimeCode(frame)
        # one prim per body: a loop over prims is USD's cost model here (batched in one
        # change block); many bodies belong in a BodyInstancerTrack, written as two arrays
        with Sdf.ChangeBlock():
            for k in range(len(self.ids)):
                self._t[k].Set(Gf.Vec3d(*x[k]), t)
                qi = q[k]
                self._o[k].Set(Gf.Quatf(float(qi[3]), float(qi[0]), float(qi[1]), float(qi[2])), t)


class BodyInstancerTrack:
    """Many bodies as one ``UsdGeomPointInstancer`` at ``path``: one prototype ``Mesh``
    per distinct shape (type and size), ``protoIndices`` fixed, ``positions`` (the
    centres of mass) and ``orientations`` (quath) time-sampled. ``model`` is a
    ``RigidBodySystem`` or its ``RigidBodyModel``."""

    def __init__(self, stage: Usd.Stage, model, path: str = "/World/Bodies", colors=None):
        model = rigid_model(model)
        self.path = path
        self.n = model.body_count
        inst = self.prim = UsdGeom.PointInstancer.Define(stage, path)
        protos = UsdGeom.Scope.Define(stage, path + "/Prototypes")
        keys, index = {}, np.zeros(self.n, dtype=np.int32)
        targets = []
        for b in range(self.n):
            kind = int(model.shape_type_host[b])
            key = ("mesh", b) if kind == S.MESH else (kind, tuple(np.round(model.shape_size_host[b], 6)))
            if key not in keys:
                keys[key] = len(keys)
                pp = f"{protos.GetPath()}/{S.NAMES[kind]}{keys[key]}"
                _define_shape(stage, pp, model, b, None if colors is None else colors[keys[key] % len(colors)])
                targets.append(Sdf.Path(pp))
            index[b] = keys[key]
        inst.CreatePrototypesRel().SetTargets(targets)
        inst.CreateProtoIndicesAttr().Set(Vt.IntArray.FromNumpy(index))
        self.proto_indices = index
        self._radius = float(model.shape_radius.numpy().max())

    def write(self, frame: int, x, q) -> None:
        """One frame: ``x [N,3]`` (m), ``q [N,4]`` (xyzw) for every body."""
        x, q = _poses(x, q, self.n, self.path, frame)
        t = Usd.TimeCode(frame)
        p = x.astype(np.float32)
        self.prim.GetPositionsAttr().Set(Vt.Vec3fArray.FromNumpy(p), t)
        self.prim.GetOrientationsAttr().Set(Vt.QuathArray.FromNumpy(q.astype(np.float16)), t)
        self.prim.GetExtentAttr().Set(extent_value(p.min(0), p.max(0), self._radius), t)
