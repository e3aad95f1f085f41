"""Reading any UsdSkel character by UsdSkel's own rules: :func:`read_usd_skins`.

UsdSkel's queries decide what binds to what (``UsdSkel.Cache`` populated
from every SkelRoot, ``ComputeSkelBindings``: ``skel:skeleton`` and inherited
bindings, instance proxies included), which joints a mesh names
(``skel:joints`` through the skinning query's joint order), its
``geomBindTransform``, and its influences of any ``elementSize`` (constant,
rigid influences expanded to every point by
``ComputeVaryingJointInfluences``). Evaluation is warpanim's FK and skinning
kernels.

Frames and units. UsdSkel skins in the skeleton's space; the stage places the
skeleton by its prim's local-to-world transform. Here every joint matrix is in
warpanim's *stage frame*: Y-up metres, ``X_stage = A * metersPerUnit * W_skel``
where ``A`` turns a Z-up stage Y-up (``(x, y, z) -> (x, z, -y)``). The
skeleton prim's rigid part and the up axis go into the root joints' rest
transforms; the uniform scale ``s = metersPerUnit * scale(W_skel)`` scales
every translation (joint rests, bind transforms, points), which is exact
because ``S L S^-1`` of a rigid ``L`` only scales its translation. So
``skin.deform(skeleton.fk(dofs))`` gives stage-frame points (m);
:attr:`UsdSkinBinding.stage_to_skeleton` maps them back into the skeleton's
own space and units (what ``SkinningQuery.ComputeSkinnedPoints`` returns).

Rest transforms. A joint's local transform is ``L = T(t_rest + t) R_rest
Rz Ry Rx``: the DOFs are ``rest`` (a rotation locked at the rest rotation's
angle about its axis, so ``pose_dofs()`` is the rest pose; warpanim's FK
kernel is unchanged), then ``rx ry rz`` about the rest frame's axes, then
``tx ty tz`` along the parent's axes (metres, from rest). Joint scales (rest
or animated) are not DOFs: they get one warning naming the prim, and
:meth:`~warpanim.io.usd_skel_anim.UsdSkelClip.world_matrices` keeps them
(``skin.deform(clip.world_matrices(t))`` is then exact).

Skinning. ``skel:skinningMethod`` picks the skin's kernel (``classicLinear``
or ``dualQuaternion``, :mod:`warpanim.kernels.rig.skin_dq`). Blend shapes become
one morph per sub-shape (inbetweens and the target, normal offsets kept);
:meth:`UsdSkinBinding.morph_weights` turns a clip's blend-shape weights into
the morph weights as UsdSkel does (:func:`sub_shape_weights`).

Topology. Polygons are fan-triangulated (``UsdSkinBinding.face_index`` maps
each triangle to its face; left-handed meshes are rewound). Vertices are split
where a faceVarying or uniform normal or ``st`` differs between corners;
``UsdSkinBinding.point_index`` maps each skin vertex to the mesh point.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ..errors import ValidationError
from ..rig.morph import Morph
from ..rig.skeleton import DOF, Joint, Skeleton
from ..rig.skin import Skin
from .usd_math import from_usd_matrices, from_usd_matrix

__all__ = ["UsdSkelInfo", "UsdSkinBinding", "read_usd_skins", "stage_frame", "sub_shape_weights"]


@dataclass
class UsdSkelInfo:
    """How a warpanim skeleton maps to its UsdSkel Skeleton (kept as ``skeleton.usd``)."""

    path: str  # the Skeleton prim
    joint_paths: list  # skel:joints tokens, skeleton order
    prefix: np.ndarray  # [J, 4, 4] stage matrix before each joint's local (identity but for roots)
    scale: float  # s: skeleton units -> metres (uniform)
    rest_rotation: np.ndarray  # [J, 3, 3] of the stage-frame rest locals
    rest_translation: np.ndarray  # [J, 3] m
    stage_to_skeleton: np.ndarray  # [4, 4]
    fps: float
    world_rigid: np.ndarray  # [4, 4] G: the rigid part of stage_frame * skeleton-to-world
    bind: np.ndarray  # [J, 4, 4] skel-space bind transforms (file units)
    animated_placement: bool = False  # the skeleton's (or an ancestor's) transform is time-sampled
    rest_linear: np.ndarray | None = None  # [J, 3, 3] stage-frame rest locals' linear parts (scale kept)

    def placement(self, stage, time_codes) -> np.ndarray:
        """The rigid stage placement ``G`` ``[T, 4, 4]`` of the skeleton at ``time_codes`` (warns
        if its uniform scale differs from the one read at the first time)."""
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(self.path))
        frame = stage_frame(stage)
        out = np.repeat(np.eye(4)[None], len(time_codes), axis=0)
        varied = False
        for k, tc in enumerate(time_codes):
            w = frame @ from_usd_matrix(xf.ComputeLocalToWorldTransform(Usd.TimeCode(float(tc))))
            r, t, sv = _rigid(w)
            varied |= bool(np.abs(sv - self.scale).max() > 1e-6 * self.scale)
            out[k, :3, :3], out[k, :3, 3] = r, t
        if varied:
            _warn(self.path, "an animated scale of the skeleton's placement is not supported (held at its first value)")
        return out


@dataclass
class UsdSkinBinding:
    """One skinned mesh: its prim, the skeleton it binds and the warpanim skin."""

    mesh_path: str
    skeleton_path: str
    skeleton: Skeleton
    skin: Skin
    point_index: np.ndarray  # [V_skin] -> mesh point
    face_index: np.ndarray  # [T] -> mesh face
    skinning_method: str
    stage_to_skeleton: np.ndarray  # [4, 4]: stage-frame metres -> skeleton space (file units)
    blend_shapes: list  # skel:blendShapes names, the channels of blend-shape weights
    knots: list  # per blend shape [(weight, morph index)]: inbetweens and target (sub_shape_weights)

    def morph_weights(self, clip, times) -> np.ndarray:
        """The skin's morph weights ``[T, M]`` at ``times`` (s) from ``clip``'s blend-shape weights
        (matched by name; blend shapes the animation does not name stay at 0)."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        ch = np.zeros((len(t), len(self.blend_shapes)))
        names = list(getattr(clip, "blend_shapes", []))
        if names:
            w = clip.blend_shape_weights(t)
            for c, n in enumerate(self.blend_shapes):
                if n in names:
                    ch[:, c] = w[:, names.index(n)]
        return sub_shape_weights(self.knots, ch)

    def to_skeleton_space(self, points) -> np.ndarray:
        """Stage-frame points ``[..., 3]`` (m, Y-up) in the skeleton's own space and units."""
        m = self.stage_to_skeleton
        return np.asarray(points, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]

    def mesh_points(self, points) -> np.ndarray:
        """Skinned points ``[N, V_skin, 3]`` regrouped per original mesh point ``[N, P, 3]``."""
        p = np.asarray(points)
        out = np.zeros(p.shape[:-2] + (int(self.point_index.max()) + 1, 3), dtype=p.dtype)
        out[..., self.point_index, :] = p
        return out


def stage_frame(stage) -> np.ndarray:
    """``A * metersPerUnit``: the stage's coordinates to warpanim's Y-up metres, ``[4, 4]``."""
    m = np.eye(4)
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        m[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    mpu = UsdGeom.GetStageMetersPerUnit(stage) if stage.HasAuthoredMetadata("metersPerUnit") else 0.01
    m[:3, :3] *= mpu
    return m


def _warn(prim, feature: str) -> None:
    warnings.warn(f"{prim}: {feature}", stacklevel=3)


def _rigid(m: np.ndarray):
    """Rotation, translation and scale ``(R, t, sv)`` of column-vector affine matrices ``[..., 4, 4]`` (polar)."""
    if m.ndim == 2:
        r, t, sv = _rigid(m[None])
        return r[0], t[0], sv[0]
    u, sv, vt = np.linalg.svd(m[..., :3, :3])
    flip = np.linalg.det(u @ vt) < 0
    u[flip, :, -1] *= -1
    sv[flip, -1] *= -1
    return u @ vt, m[..., :3, 3].copy(), sv


def _scale_conj(m: np.ndarray, s: float) -> np.ndarray:
    """``S m S^-1`` for a uniform scale ``s`` (translation times s)."""
    out = np.array(m, dtype=np.float64, copy=True)
    out[..., :3, 3] *= s
    return out


def _axis_angle(R: np.ndarray):
    """Axes ``[J, 3]`` and angles ``[J]`` of rotation matrices ``[J, 3, 3]`` (axis x for the identity)."""
    from .usd_math import quaternions

    q = quaternions(R)
    q = np.where(q[:, 3:] < 0, -q, q)
    sn = np.linalg.norm(q[:, :3], axis=1)
    ang = 2.0 * np.arctan2(sn, q[:, 3])
    axis = np.where(sn[:, None] > 1e-12, q[:, :3] / np.where(sn > 1e-12, sn, 1.0)[:, None], [1.0, 0.0, 0.0])
    return axis, ang


def _build_skeleton(stage, skel_query, device, source, skel_prim=None) -> Skeleton:
    """The warpanim skeleton of ``skel_prim`` (the instance proxy; the query may be the prototype's)."""
    skel_prim = skel_query.GetPrim() if skel_prim is None else skel_prim
    tokens = [str(t) for t in skel_query.GetJointOrder()]
    if not tokens:
        raise ValidationError(f"{source}: {skel_prim.GetPath()} has no joints (a blend-shape-only skeleton)")
    parents = np.asarray(skel_query.GetTopology().GetParentIndices(), dtype=np.int64)
    xf = UsdGeom.Xformable(skel_prim)
    animated, p = False, skel_prim
    while p and not p.IsPseudoRoot():
        animated |= bool(p.IsA(UsdGeom.Xformable) and UsdGeom.Xformable(p).TransformMightBeTimeVarying())
        p = p.GetParent()
    world = stage_frame(stage) @ from_usd_matrix(xf.ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime()))
    rw, tw, sw = _rigid(world)
    if np.ptp(sw) > 1e-6 * np.abs(sw).max():
        _warn(skel_prim.GetPath(), f"non-uniform scale {tuple(sw)} of the skeleton's transform is not supported")
    s = float(np.mean(sw))
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = rw, tw
    rest = skel_query.ComputeJointLocalTransforms(Usd.TimeCode.EarliestTime(), True)
    if rest is None or len(rest) != len(tokens):
        raise ValidationError(f"{source}: {skel_prim.GetPath()} has no usable restTransforms or bindTransforms")
    locals_ = _scale_conj(from_usd_matrices(rest), s)
    prefix = np.repeat(np.eye(4)[None], len(tokens), axis=0)
    prefix[parents < 0] = g
    locals_ = prefix @ locals_
    rot, trans, sv = _rigid(locals_)
    scaled = bool(np.any(np.abs(sv - 1.0) > 1e-5))
    axes, angles = _axis_angle(rot)
    joints = []
    for j, tok in enumerate(tokens):  # once per joint at import (the DOF objects), never per frame
        ang = float(angles[j])
        dofs = [DOF("rest", ang, ang, ang, axis=tuple(axes[j]), kind="rotate")]
        dofs += [DOF(n, 0.0, axis=tuple(rot[j][:, k]), kind="rotate") for k, n in enumerate(("rx", "ry", "rz"))]
        dofs += [DOF(n, 0.0) for n in ("tx", "ty", "tz")]
        joints.append(Joint(tok.rsplit("/", 1)[-1], int(parents[j]), tuple(trans[j]), dofs))
    if scaled:
        _warn(skel_prim.GetPath(), "joint rest scales are not supported (skinned as scale 1)")
    skeleton = Skeleton(joints, device=device, source=source)
    inv = np.linalg.inv(world)
    skeleton.usd = UsdSkelInfo(
        str(skel_prim.GetPath()),
        tokens,
        prefix,
        s,
        np.array(rot),
        np.array(trans),
        inv,
        stage.GetTimeCodesPerSecond() or 24.0,
        g,
        from_usd_matrices(skel_query.GetJointWorldBindTransforms()),
        animated,
        locals_[:, :3, :3].copy(),
    )
    return skeleton


def _triangulate(counts: np.ndarray, left_handed: bool):
    """Fan triangles as corner indices ``[T, 3]`` and their faces ``[T]``."""
    if np.any(counts < 3):
        raise ValidationError(f"face {int(np.flatnonzero(counts < 3)[0])} has {counts[counts < 3][0]} vertices")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face = np.repeat(np.arange(len(counts)), counts - 2)
    k = np.arange(len(face)) - np.repeat(np.cumsum(counts - 2) - (counts - 2), counts - 2) + 1
    c = np.stack([start[face], start[face] + k, start[face] + k + 1], axis=1)
    return (c[:, ::-1] if left_handed else c), face


def _per_corner(values, interp: str, fvi: np.ndarray, counts: np.ndarray, name: str, prim) -> np.ndarray | None:
    """A primvar's values expanded to every face corner ``[C, k]`` (None if absent or unusable)."""
    if values is None:
        return None
    v = np.asarray(values, dtype=np.float64)
    v = v.reshape(len(v), -1)
    n_expected = {
        UsdGeom.Tokens.vertex: int(fvi.max()) + 1,
        UsdGeom.Tokens.varying: int(fvi.max()) + 1,
        UsdGeom.Tokens.faceVarying: len(fvi),
        UsdGeom.Tokens.uniform: len(counts),
        UsdGeom.Tokens.constant: 1,
    }.get(interp)
    if n_expected is None or len(v) < n_expected:
        _warn(prim, f"{name} with interpolation {interp!r} and {len(v)} values is ignored")
        return None
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        return v[fvi]
    if interp == UsdGeom.Tokens.faceVarying:
        return v[: len(fvi)]
    if interp == UsdGeom.Tokens.uniform:
        return v[np.repeat(np.arange(len(counts)), counts)]
    return np.repeat(v[:1], len(fvi), axis=0)


def _read_mesh(stage, sq, skeleton, device, source) -> UsdSkinBinding:
    prim = sq.GetPrim()
    mesh = UsdGeom.Mesh(prim)
    info = skeleton.usd
    t0 = Usd.TimeCode.EarliestTime()
    pts = np.asarray(mesh.GetPointsAttr().Get(t0), dtype=np.float64)
    if mesh.GetPointsAttr().ValueMightBeTimeVarying():
        _warn(prim.GetPath(), "time-sampled points under skinning are read at their first sample only")
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(), dtype=np.int64)
    fvi = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64)
    if len(fvi) != counts.sum() or fvi.min() < 0 or fvi.max() >= len(pts):
        raise ValidationError(f"{source}: {prim.GetPath()}: faceVertexIndices do not match the counts and points")
    left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    corners, face_index = _triangulate(counts, left)
    # normals (primvars:normals wins over normals) and st, per corner
    pv = UsdGeom.PrimvarsAPI(prim)
    npv = pv.GetPrimvar("normals")
    if npv and npv.HasValue():
        nrm_c = _per_corner(npv.ComputeFlattened(t0), npv.GetInterpolation(), fvi, counts, "normals", prim.GetPath())
    else:
        na = mesh.GetNormalsAttr()
        nrm_c = _per_corner(na.Get(t0), mesh.GetNormalsInterpolation(), fvi, counts, "normals", prim.GetPath())
    st = pv.GetPrimvar("st")
    st_c = (
        _per_corner(st.ComputeFlattened(t0), st.GetInterpolation(), fvi, counts, "st", prim.GetPath())
        if st and st.HasValue()
        else None
    )
    if st_c is not None and st_c.shape[1] != 2:
        st_c = None
    cols = [fvi[:, None].astype(np.float64)] + [a for a in (nrm_c, st_c) if a is not None]
    if len(cols) == 1:  # nothing per corner: the skin's vertices are the mesh's points
        uniq = np.arange(len(pts), dtype=np.float64)[:, None]
        inverse = fvi
    else:  # split a point where its corners carry different normals or st
        uniq, inverse = np.unique(np.concatenate(cols, axis=1), axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
    point_index = uniq[:, 0].astype(np.int64)
    triangles = inverse[corners]
    # geomBindTransform, skeleton units -> metres
    gb = from_usd_matrix(sq.GetGeomBindTransform(t0))
    gb[:3, :] *= info.scale  # S * geomBind: metres
    gb = info.world_rigid @ gb  # then the stage frame
    points = pts[point_index] @ gb[:3, :3].T + gb[:3, 3]
    normals = None
    if nrm_c is not None:
        ncol = 1
        nv = uniq[:, ncol : ncol + 3] @ np.linalg.inv(gb[:3, :3])  # inverse transpose, row vectors
        ln = np.linalg.norm(nv, axis=1, keepdims=True)
        normals = np.where(ln > 0, nv / np.where(ln > 0, ln, 1), [0.0, 1.0, 0.0])
    tex = uniq[:, -2:] if st_c is not None else None
    # influences, remapped from the mesh's skel:joints to the skeleton's order
    V = len(pts)
    res = sq.ComputeVaryingJointInfluences(V, t0)
    if res is None:
        raise ValidationError(f"{source}: {prim.GetPath()}: joint influences could not be computed")
    ji, jw = res
    k = sq.GetNumInfluencesPerComponent()
    ji = np.asarray(ji, dtype=np.int64).reshape(V, k)
    jw = np.asarray(jw, dtype=np.float64).reshape(V, k)
    order = sq.GetJointOrder()
    if order:
        lookup = {t: i for i, t in enumerate(info.joint_paths)}
        missing = [str(t) for t in order if str(t) not in lookup]
        if missing:
            _warn(prim.GetPath(), f"skel:joints {missing[:3]} are not joints of {info.path}; their weights are dropped")
        remap = np.array([lookup.get(str(t), -1) for t in order], dtype=np.int64)
        bad = (ji < 0) | (ji >= len(remap))
        ji = np.where(bad, 0, remap[np.clip(ji, 0, len(remap) - 1)])
        jw = np.where(bad | (ji < 0), 0.0, jw)
        ji = np.maximum(ji, 0)
    zero = jw.sum(1) <= 0
    if zero.any():
        _warn(prim.GetPath(), f"{int(zero.sum())} points have no joint weight; bound rigidly to joint 0")
        jw[zero, 0] = 1.0
    ji, jw = ji[point_index], jw[point_index]
    method = str(sq.GetSkinningMethod() or "classicLinear")
    if method not in ("classicLinear", "dualQuaternion"):
        _warn(prim.GetPath(), f"skinningMethod {method!r} is not supported; skinned as classicLinear")
        method = "classicLinear"
    bind = info.world_rigid @ _scale_conj(info.bind, info.scale)
    skin = Skin(
        skeleton,
        points,
        (ji, jw),
        triangles,
        bind,
        normals=normals,
        texcoords=tex,
        source=f"{source}:{prim.GetPath()}",
        skinning_method=method,
    )
    knots = _read_blend_shapes(stage, sq, skin, point_index, len(pts), gb[:3, :3]) if sq.HasBlendShapes() else []
    return UsdSkinBinding(
        str(prim.GetPath()),
        info.path,
        skeleton,
        skin,
        point_index,
        face_index,
        method,
        info.stage_to_skeleton,
        [str(t) for t in sq.GetBlendShapeOrder()] if knots else [],
        knots,
    )


def _read_blend_shapes(stage, sq, skin, point_index, num_points, lin) -> list:
    """Every sub-shape (inbetweens, then the full target) of the mesh's blend shapes as a morph.

    Offsets go from the mesh's space to the skin's through ``lin`` (geomBind's
    linear part, metres, stage frame); normal offsets through its inverse
    transpose. Returns, per blend shape of ``skel:blendShapes``, the sorted
    ``[(weight, morph index), ...]`` knots (the null shape at weight 0 has no morph).
    """
    nlin = np.linalg.inv(lin).T
    where = np.full(num_points, -1, dtype=np.int64)
    names = [str(t) for t in sq.GetBlendShapeOrder()]
    targets = UsdSkel.BindingAPI(sq.GetPrim()).GetBlendShapeTargetsRel().GetForwardedTargets()
    if len(targets) != len(names):
        _warn(
            sq.GetPrim().GetPath(), f"{len(names)} skel:blendShapes but {len(targets)} targets; blend shapes not read"
        )
        return []
    knots = []
    for name, target in zip(names, targets):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        pi = shape.GetPointIndicesAttr().Get()
        pi = np.arange(num_points) if pi is None or len(pi) == 0 else np.asarray(pi, dtype=np.int64)
        where[:] = -1
        where[pi] = np.arange(len(pi))
        sel = where[point_index]
        keep = np.flatnonzero(sel >= 0)
        subs = [
            (float(ib.GetWeight()), ib.GetOffsets(), ib.GetNormalOffsets(), ib.GetAttr().GetName())
            for ib in shape.GetInbetweens()
        ]
        subs.append((1.0, shape.GetOffsetsAttr().Get(), shape.GetNormalOffsetsAttr().Get(), name))
        entry = []
        for w, off, noff, label in sorted(subs, key=lambda x: x[0]):
            off = np.zeros((len(pi), 3)) if off is None or len(off) == 0 else np.asarray(off, dtype=np.float64)
            if len(off) != len(pi):
                raise ValidationError(f"{shape.GetPrim().GetPath()}: {len(off)} offsets for {len(pi)} points ({label})")
            d = off[sel[keep]] @ lin.T
            dn = None
            if noff is not None and len(noff) == len(pi):
                dn = np.asarray(noff, dtype=np.float64)[sel[keep]] @ nlin.T
            entry.append((w, skin.add_morph(Morph(str(label), skin.num_vertices, keep, d, dn))))
        knots.append(entry)
    return knots


def sub_shape_weights(knots, weights) -> np.ndarray:
    """Morph weights ``[T, M]`` from blend-shape weights ``[T, C]`` (``skel:blendShapes`` order).

    As ``UsdSkelBlendShapeQuery::ComputeSubShapeWeights``: a weight between two
    adjacent knots of ``(0: the null shape, inbetween weights..., 1: the
    target)`` splits linearly between them; outside, the nearest pair extrapolates.
    """
    w = np.atleast_2d(np.asarray(weights, dtype=np.float64))
    M = sum(len(k) for k in knots)
    out = np.zeros((w.shape[0], M))
    for c, entry in enumerate(knots):
        xs = np.array([0.0] + [k[0] for k in entry])
        ids = [-1] + [k[1] for k in entry]
        x = w[:, c]
        seg = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
        a, b = xs[seg], xs[seg + 1]
        u = (x - a) / (b - a)
        for s in range(len(xs) - 1):
            on = seg == s
            if ids[s] >= 0:
                out[on, ids[s]] += 1 - u[on]
            out[on, ids[s + 1]] += u[on]
    return out


def read_usd_skins(path, *, device=None) -> list[UsdSkinBinding]:
    """Every skinned mesh under every SkelRoot of ``path``, each with the skeleton it binds.

    Meshes bound to one Skeleton share one warpanim :class:`Skeleton` (so one
    FK pass drives them all); ``binding.skeleton.usd`` keeps the mapping to the
    file (joint paths, stage frame) that :func:`warpanim.io.usd_anim.read_usd_anim` uses.
    Raises :class:`ValidationError` naming the file when nothing is skinned.
    """
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as e:  # pxr.Tf.ErrorException: the parser's message names the line
        m = re.search(r"(\S+:\d+:\d+: parse error[^\n']*)", str(e))
        why = m.group(1) if m else str(e).strip().splitlines()[-1]
        raise ValidationError(f"{path}: USD could not open it: {why}") from None
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    cache = UsdSkel.Cache()
    pred = Usd.TraverseInstanceProxies()
    skeletons: dict[str, Skeleton] = {}
    out = []
    for root_prim in stage.Traverse(pred):
        if not root_prim.IsA(UsdSkel.Root):
            continue
        root = UsdSkel.Root(root_prim)
        cache.Populate(root, pred)
        for binding in cache.ComputeSkelBindings(root, pred):
            skel_prim = binding.GetSkeleton().GetPrim()
            skel_query = cache.GetSkelQuery(binding.GetSkeleton())
            key = str(skel_prim.GetPath())
            if not skel_query.GetJointOrder():
                _warn(key, "a skeleton without joints (blend shapes only) is not read")
                continue
            if key not in skeletons:
                sk = _build_skeleton(stage, skel_query, device, str(path), skel_prim)
                skeletons[key] = sk
            for sq in binding.GetSkinningTargets():
                if not sq.GetPrim().IsA(UsdGeom.Mesh):
                    _warn(sq.GetPrim().GetPath(), "skinned prims other than Mesh are not read")
                    continue
                if not sq.HasJointInfluences():
                    _warn(sq.GetPrim().GetPath(), "a mesh with blend shapes but no joint influences is not read")
                    continue
                out.append(_read_mesh(stage, sq, skeletons[key], device, str(path)))
    if not out:
        raise ValidationError(f"{path}: no skinned Mesh under a SkelRoot")
    return out
