"""UsdSkel export and import of a warpanim rig (usd-core's UsdSkel API).

Layout written (Y up, metres)::

    /World                       Xform (default prim)
    /World/<Name>                SkelRoot, skel:skeleton + skel:animationSource
    /World/<Name>/Skeleton       Skeleton: joints (unique paths), jointNames,
                                 bindTransforms (world), restTransforms (local, at the pose)
    /World/<Name>/Anim           SkelAnimation: translations/rotations/scales and
                                 blend-shape weights per time code
    /World/<Name>/Mesh           Mesh + SkelBindingAPI: jointIndices/jointWeights
                                 (vertex, elementSize K), geomBindTransform, normals, st
    /World/<Name>/Mesh/<target>  BlendShape: offsets, normalOffsets, pointIndices

USD matrices are row-vector; warpanim's are column-vector, so every matrix
is transposed here and nowhere else. The original joint names, DOFs,
limits, offsets and boxes are kept in the Skeleton's ``customData`` under
``warpanim:`` so that :func:`read_usd_skel` rebuilds the same rig.

Blender's importer is minded: joint names are unique across the whole
skeleton (it names bones by the last path component), a negative-determinant
bind matrix is warned about (Blender skips the animation), and no
blend-shape inbetweens are written (Blender ignores them).
"""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt

from ..errors import ValidationError
from .atomic import commit, temp_sibling


def _m4(m) -> Gf.Matrix4d:
    return Gf.Matrix4d(np.asarray(m, dtype=np.float64).T.tolist())


def _m4_array(ms) -> Vt.Matrix4dArray:
    return Vt.Matrix4dArray([_m4(m) for m in ms])


def _from_m4(m) -> np.ndarray:
    return np.array(m, dtype=np.float64).T


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` as ``(i, j, k, real)`` (USD's memory order) of rotations ``[..., 3, 3]``.

    Shepperd's method: branch on the largest of the trace and the diagonal.
    """
    R = np.asarray(R, dtype=np.float64)
    shp = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    q = np.zeros((len(R), 4))
    tr = np.trace(R, axis1=1, axis2=2)
    d = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], 1)
    case = np.argmax(np.concatenate([tr[:, None], d], 1), 1)
    m = case == 0
    s = np.sqrt(1.0 + tr[m]) * 2
    q[m] = np.stack([(R[m, 2, 1] - R[m, 1, 2]) / s, (R[m, 0, 2] - R[m, 2, 0]) / s, (R[m, 1, 0] - R[m, 0, 1]) / s, 0.25 * s], 1)
    for axis in range(3):
        m = case == axis + 1
        i, j, k = axis, (axis + 1) % 3, (axis + 2) % 3
        s = np.sqrt(1.0 + R[m, i, i] - R[m, j, j] - R[m, k, k]) * 2
        v = np.zeros((m.sum(), 4))
        v[:, i] = 0.25 * s
        v[:, j] = (R[m, j, i] + R[m, i, j]) / s
        v[:, k] = (R[m, k, i] + R[m, i, k]) / s
        v[:, 3] = (R[m, k, j] - R[m, j, k]) / s
        q[m] = v
    return q.reshape(*shp, 4)


def write_joint_samples(anim, locals_: np.ndarray, time) -> None:
    """Write local matrices ``[J, 4, 4]`` (rigid) as translations, rotations and unit scales at ``time``."""
    t = Usd.TimeCode(time)
    anim.GetTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(locals_[:, :3, 3], dtype=np.float32)), t)
    anim.GetRotationsAttr().Set(Vt.QuatfArray.FromNumpy(quaternions(locals_[:, :3, :3]).astype(np.float32)), t)
    anim.GetScalesAttr().Set(Vt.Vec3hArray.FromNumpy(np.ones((len(locals_), 3), np.float16)), t)


def joint_paths(skeleton) -> list[str]:
    """USD joint paths (``root/abdomen/tail_01``) from the unique names."""
    paths = []
    for j, p in enumerate(skeleton.parents):
        name = skeleton.joint_names[j]
        paths.append(name if p < 0 else f"{paths[p]}/{name}")
    return paths


def local_matrices(skeleton, dofs) -> np.ndarray:
    """Local matrices ``[N, J, 4, 4]`` from FK: ``L_j = W_parent^-1 W_j`` (float64)."""
    w = skeleton.fk(np.atleast_2d(dofs)).astype(np.float64)
    out = w.copy()
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            out[:, j] = np.linalg.inv(w[:, p]) @ w[:, j]
    return out


def _dof_meta(skeleton) -> str:
    joints = []
    for j, jt in enumerate(skeleton.joints):
        joints.append(
            dict(
                name=jt.name,
                parent=int(jt.parent),
                offset=[float(c) for c in jt.offset],
                box=np.asarray(jt.box, dtype=float).tolist(),
                dofs=[dict(name=d.name, value=d.value, min=_num(d.min), max=_num(d.max), axis=list(d.axis), kind=d.kind) for d in jt.dofs],
            )
        )
    return json.dumps(joints)


def _num(x):
    return x if np.isfinite(x) else ("inf" if x > 0 else "-inf")


def _unnum(x):
    return float(x)  # "inf" / "-inf" strings parse too


class SkelTrack:
    """A UsdSkel character on an open stage; :meth:`write` adds one frame's pose.

    Defines ``/World/<name>`` (SkelRoot, Skeleton, Anim and, with a skin, the
    bound Mesh and its BlendShapes), placed by the 4x4 ``xform`` if given. With ``baked`` it also keeps
    ``/World/<name>Baked``, a plain Mesh with time-sampled skinned points and
    normals (tagged ``customData["warpanim:bakedFrom"]``).
    """

    def __init__(self, stage, skeleton, skin=None, name: str = "Character", baked: bool = False, out_path=None, xform=None, root_path=None):
        self.stage, self.skeleton, self.skin = stage, skeleton, skin
        root_path = root_path or f"/World/{name}"
        self.root_path = root_path
        self.root = UsdSkel.Root.Define(stage, root_path)
        if xform is not None:  # places the whole character (and its baked copy) in the world
            UsdGeom.Xformable(self.root).AddTransformOp().Set(_m4(xform))
        skel = UsdSkel.Skeleton.Define(stage, f"{root_path}/Skeleton")
        paths = joint_paths(skeleton)
        skel.CreateJointsAttr(Vt.TokenArray(paths))
        skel.CreateJointNamesAttr(Vt.TokenArray(skeleton.joint_names))
        rest_local = local_matrices(skeleton, skeleton.pose_dofs())[0]
        bind = skin.bind_matrices if skin is not None else skeleton.fk(skeleton.pose_dofs())[0].astype(np.float64)
        for j in np.flatnonzero(np.linalg.det(bind[:, :3, :3]) < 0):
            warnings.warn(f"joint {skeleton.joint_names[j]}: bind matrix has a negative determinant; Blender's USD importer skips such animation", stacklevel=3)
        skel.CreateBindTransformsAttr(_m4_array(bind))
        skel.CreateRestTransformsAttr(_m4_array(rest_local))
        skel.GetPrim().SetCustomDataByKey("warpanim:joints", _dof_meta(skeleton))
        skel.GetPrim().SetCustomDataByKey("warpanim:jointNames", Vt.StringArray([n or "" for n in skeleton.original_names]))
        self.anim = UsdSkel.Animation.Define(stage, f"{root_path}/Anim")
        self.anim.CreateJointsAttr(Vt.TokenArray(paths))
        for create in (self.anim.CreateTranslationsAttr, self.anim.CreateRotationsAttr, self.anim.CreateScalesAttr):
            create()
        binding = UsdSkel.BindingAPI.Apply(self.root.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        binding.CreateAnimationSourceRel().SetTargets([self.anim.GetPath()])
        self.baked = None
        if skin is not None:
            _write_mesh(stage, f"{root_path}/Mesh", skin, self.anim, out_path)
            if baked:
                from .usd_cache import MeshTrack

                self.baked = MeshTrack(stage, f"/World/{name}Baked", [3] * len(skin.triangles), skin.triangles.reshape(-1), skin.texcoords)
                self.baked.prim.GetPrim().SetCustomDataByKey("warpanim:bakedFrom", f"{root_path}/Mesh")
                if xform is not None:
                    self.baked.prim.AddTransformOp().Set(_m4(xform))

    def write(self, frame: int, dofs, morph_weights=None) -> None:
        """Write the pose ``dofs [D]`` (and blend-shape weights ``[M]``) at ``frame``."""
        dofs = np.asarray(dofs, dtype=np.float64).reshape(1, -1)
        if dofs.shape[1] != self.skeleton.num_dofs:
            raise ValidationError(f"dofs: expected {self.skeleton.num_dofs} values, got {dofs.shape[1]}")
        if not np.all(np.isfinite(dofs)):
            raise ValidationError(f"frame {frame}: dofs are not finite")
        t = Usd.TimeCode(frame)
        write_joint_samples(self.anim, local_matrices(self.skeleton, dofs)[0], frame)
        M = self.skin.num_morphs if self.skin is not None else 0
        mw = np.zeros(M) if morph_weights is None else np.asarray(morph_weights, dtype=np.float64).reshape(-1)
        if mw.shape != (M,):
            raise ValidationError(f"morph_weights: expected {M} values, got {mw.shape}")
        if M:
            self.anim.GetBlendShapeWeightsAttr().Set(Vt.FloatArray.FromNumpy(mw.astype(np.float32)), t)
        if self.baked is not None:
            pts, nrm = self.skin.deform(self.skeleton.fk(dofs), mw[None] if M else None)
            self.baked.write(frame, pts[0], nrm[0])


def write_usd_skel(path, skeleton, skin=None, animation=None, morph_animation=None, fps: float = 24.0, name: str = "Character", baked: bool = False, start: int = 0) -> Path:
    """Write ``skeleton`` (and ``skin`` with its blend shapes) as UsdSkel, atomically.

    Args:
        animation: DOF values ``[T, D]`` for time codes ``start..start+T-1``,
            or a clip (sampled at ``fps`` over its range); default: one
            sample of the skeleton's pose.
        morph_animation: blend-shape weights ``[T, M]`` (default zeros).
        baked: also write ``/World/<Name>Baked``, a plain Mesh with time-sampled
            skinned points and normals, for tools that don't evaluate UsdSkel.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if hasattr(animation, "evaluate") and hasattr(animation, "range"):  # a Clip or BakedClip
        from .usd_anim import sample_clip

        times, animation = sample_clip(animation, fps)
        start = int(round(times[0] * fps))
    dofs = np.atleast_2d(skeleton.pose_dofs() if animation is None else np.asarray(animation, dtype=np.float64))
    if dofs.shape[1] != skeleton.num_dofs:
        raise ValidationError(f"animation: expected shape (T, {skeleton.num_dofs}), got {dofs.shape}")
    T = dofs.shape[0]
    M = skin.num_morphs if skin is not None else 0
    mw = np.zeros((T, M)) if morph_animation is None else np.atleast_2d(np.asarray(morph_animation, dtype=np.float64))
    if mw.shape != (T, M):
        raise ValidationError(f"morph_animation: expected shape ({T}, {M}), got {mw.shape}")
    from .usd_cache import UsdCache

    with UsdCache(path, fps=fps, start_frame=start) as cache:
        track = SkelTrack(cache.stage, skeleton, skin, name=name, baked=baked, out_path=path)
        for t in range(T):
            track.write(start + t, dofs[t], mw[t])
            cache.end_frame(start + t)
    return path


def _write_mesh(stage, mesh_path, skin, anim, out_path):
    mesh = UsdGeom.Mesh.Define(stage, mesh_path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(skin.rest_points.astype(np.float32)))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(skin.rest_normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(skin.triangles)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(skin.triangles.reshape(-1).astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    lo, hi = skin.rest_points.min(0), skin.rest_points.max(0)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
    if skin.texcoords is not None:
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(skin.texcoords.astype(np.float32)))
    _bind_material(stage, mesh, skin, out_path)
    b = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    K = skin.influence_width
    b.CreateJointIndicesPrimvar(False, K).Set(Vt.IntArray.FromNumpy(skin.joint_indices.reshape(-1).astype(np.int32)))
    b.CreateJointWeightsPrimvar(False, K).Set(Vt.FloatArray.FromNumpy(skin.joint_weights.reshape(-1).astype(np.float32)))
    b.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    if skin.morphs:
        names = [UsdSkel.BlendShape.Define(stage, f"{mesh_path}/{_safe(m.name, k)}") for k, m in enumerate(skin.morphs)]
        for shape, m in zip(names, skin.morphs):
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(m.dpos.astype(np.float32)))
            shape.CreateNormalOffsetsAttr(Vt.Vec3fArray.FromNumpy(m.dnrm.astype(np.float32)))
            shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(m.indices.astype(np.int32)))
        tokens = Vt.TokenArray([s.GetPrim().GetName() for s in names])
        b.CreateBlendShapesAttr(tokens)
        b.CreateBlendShapeTargetsRel().SetTargets([s.GetPath() for s in names])
        anim.CreateBlendShapesAttr(tokens)
        anim.CreateBlendShapeWeightsAttr()


def _safe(name, k):
    from ..rig.skeleton import unique_names

    return unique_names([name])[0] if name else f"shape{k}"


def _bind_material(stage, mesh, skin, out_path):
    tex = next((m["texture"] for m in skin.materials if m.get("texture")), None)
    if not tex or not skin.source or skin.texcoords is None:
        return
    src = Path(skin.source).parent / tex
    if not src.is_file():
        return
    dest = Path(out_path).parent / src.name
    if not dest.exists() or dest.resolve() != src.resolve():
        shutil.copyfile(src, dest)
    mat = UsdShade.Material.Define(stage, f"{mesh.GetPath()}Material")
    shader = UsdShade.Shader.Define(stage, f"{mat.GetPath()}/Surface")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
    reader = UsdShade.Shader.Define(stage, f"{mat.GetPath()}/st")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    texture = UsdShade.Shader.Define(stage, f"{mat.GetPath()}/Texture")
    texture.CreateIdAttr("UsdUVTexture")
    texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(f"./{src.name}")
    texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)


# -- import --------------------------------------------------------------------------
def read_usd_skel(path, device=None, root: str | None = None):
    """Rebuild ``(skeleton, skin_or_None)`` from a file :func:`write_usd_skel` wrote.

    ``root`` picks a SkelRoot path when the file holds several characters.

    The DOF structure comes from the ``warpanim:joints`` custom data; a
    Skeleton without it (from another tool) imports each joint as a ball
    joint whose offset is its rest translation (rest rotations are not kept).
    """
    from ..rig.morph import Morph
    from ..rig.skeleton import DOF, Joint, Skeleton, ball_dofs
    from ..rig.skin import Skin

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    scope = [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if root is None or str(p.GetPath()).startswith(root.rstrip("/") + "/")]
    skel_prim = next((p for p in scope if p.IsA(UsdSkel.Skeleton)), None)
    if skel_prim is None:
        raise ValidationError(f"{path}: no UsdSkel Skeleton prim")
    skel = UsdSkel.Skeleton(skel_prim)
    meta = skel_prim.GetCustomDataByKey("warpanim:joints")
    if meta:
        joints = [
            Joint(
                j["name"],
                j["parent"],
                tuple(j["offset"]),
                [DOF(d["name"], d["value"], _unnum(d["min"]), _unnum(d["max"]), tuple(d["axis"]), d["kind"]) for d in j["dofs"]],
                box=tuple(map(tuple, j["box"])),
            )
            for j in json.loads(meta)
        ]
    else:
        tokens = list(skel.GetJointsAttr().Get())
        rest = [_from_m4(m) for m in skel.GetRestTransformsAttr().Get()]
        index = {t: i for i, t in enumerate(tokens)}
        joints = []
        for i, t in enumerate(tokens):
            parent = index.get(t.rsplit("/", 1)[0], -1) if "/" in t else -1
            joints.append(Joint(t.rsplit("/", 1)[-1], parent, tuple(rest[i][:3, 3]), ball_dofs()))
    skeleton = Skeleton(joints, device=device, source=str(path))
    mesh_prim = next((p for p in scope if p.IsA(UsdGeom.Mesh) and p.HasAPI(UsdSkel.BindingAPI)), None)
    if mesh_prim is None:
        return skeleton, None
    mesh = UsdGeom.Mesh(mesh_prim)
    b = UsdSkel.BindingAPI(mesh_prim)
    pts = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    nrm = mesh.GetNormalsAttr().Get()
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    if np.any(counts != 3):
        raise ValidationError(f"{path}: {mesh_prim.GetPath()} has non-triangle faces; warpanim skins are triangle meshes")
    tris = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    ji = b.GetJointIndicesPrimvar()
    K = ji.GetElementSize()
    idx = np.asarray(ji.Get(), dtype=np.int64).reshape(-1, K)
    wts = np.asarray(b.GetJointWeightsPrimvar().Get(), dtype=np.float64).reshape(-1, K)
    bind = np.array([_from_m4(m) for m in skel.GetBindTransformsAttr().Get()])
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    tex = np.asarray(st.Get(), dtype=np.float64) if st and st.HasValue() else None
    skin = Skin(skeleton, pts, (idx, wts), tris, bind, normals=None if nrm is None else np.asarray(nrm, dtype=np.float64), texcoords=tex, source=str(path))
    for target in b.GetBlendShapeTargetsRel().GetTargets():
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        off = np.asarray(shape.GetOffsetsAttr().Get(), dtype=np.float64)
        noff = shape.GetNormalOffsetsAttr().Get()
        pi = shape.GetPointIndicesAttr().Get()
        pi = np.arange(len(pts)) if pi is None or len(pi) == 0 else np.asarray(pi)
        skin.add_morph(Morph(shape.GetPrim().GetName(), len(pts), pi, off, None if noff is None else np.asarray(noff, dtype=np.float64)))
    return skeleton, skin
