"""UsdSkel characters on an open stage: :class:`SkelTrack` (one) and :class:`CrowdTrack` (many).

Layout written (Y up, metres)::

    /World/<Name>                SkelRoot, skel:skeleton + skel:animationSource
    /World/<Name>/Skeleton       Skeleton: joints (unique paths), jointNames,
                                 bindTransforms (world), restTransforms (local, at the pose)
    /World/<Name>/Anim           SkelAnimation: translations/rotations and blend-shape
                                 weights per time code; scales (all 1) once
    /World/<Name>/Mesh           Mesh + SkelBindingAPI: jointIndices/jointWeights
                                 (vertex, elementSize K), geomBindTransform, normals, st
    /World/<Name>/Mesh/<target>  BlendShape: offsets, normalOffsets, pointIndices

The original joint names, DOFs, limits, offsets and boxes are kept in the
Skeleton's ``customData`` under ``warpanim:`` so that
:func:`warpanim.io.usd_skel.read_usd_skel` rebuilds the same rig. Blender's
importer is minded: joint names are unique across the whole skeleton (it
names bones by the last path component), a negative-determinant bind matrix
is warned about (Blender skips the animation), and no blend-shape
inbetweens are written (Blender ignores them).

The pose reaches USD from the device: the writers take what
:meth:`~warpanim.rig.rig.Rig.evaluate_device` (or
:meth:`~warpanim.rig.skeleton.Skeleton.fk_device`) left there -- joint-local
matrices, blend-shape weights, skinned points and normals -- convert the
matrices to UsdSkel's translations and quaternions in a kernel, and bring
everything a frame needs to the host in **one** device-to-host copy
(:class:`~warpanim.io.staging.HostBlock`), with no loop over joints.
"""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import warp as wp
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt

from ..errors import ValidationError
from ..rig.rig import Rig
from ..rig.skeleton import unique_names
from .staging import FloatRows, HostBlock, JointSamples, Vec3Rows
from .usd_math import extent_value, joint_paths, to_usd_matrices, to_usd_matrix
from .usd_tracks import AttributeTrack, MeshTrack, check_finite, set_look


def dof_meta(skeleton) -> str:
    """The skeleton's joints, DOFs, limits, offsets and boxes as JSON (``warpanim:joints``)."""
    joints = []
    for jt in skeleton.joints:
        joints.append(
            dict(
                name=jt.name,
                parent=int(jt.parent),
                offset=[float(c) for c in jt.offset],
                box=np.asarray(jt.box, dtype=float).tolist(),
                dofs=[
                    dict(name=d.name, value=d.value, min=_num(d.min), max=_num(d.max), axis=list(d.axis), kind=d.kind)
                    for d in jt.dofs
                ],
            )
        )
    return json.dumps(joints)


def _num(x):
    return x if np.isfinite(x) else ("inf" if x > 0 else "-inf")


def _check_samples(prim: str, frame: int, tr: np.ndarray, rot: np.ndarray) -> None:
    """Joint samples ``[..., J, 3]`` / ``[..., J, 4]`` must be finite (a NaN pose names its character and joint)."""
    if np.isfinite(tr.sum()) and np.isfinite(rot.sum()):
        return
    check_finite("translations", prim, frame, tr.reshape(-1, 3))
    check_finite("rotations", prim, frame, rot.reshape(-1, 4))


class SkelTrack:
    """A UsdSkel character on an open stage; each ``write*`` adds one frame's pose.

    Defines ``root_path`` (default ``/World/<name>``: SkelRoot, Skeleton, Anim
    and, with a skin, the bound Mesh and its BlendShapes), placed by the 4x4
    ``xform`` (column vectors) if given. With ``baked`` it also keeps
    ``<root_path>Baked``, a plain Mesh with time-sampled skinned points and
    normals (tagged ``customData["warpanim:bakedFrom"]``); ``color`` is the
    ``displayColor`` of the skinned mesh and of the baked copy. ``out_path`` is
    the file being written (a skin's texture is copied beside it).

    Per frame, :meth:`write_rig` / :meth:`write_pose` take device arrays and
    make one device-to-host copy; :meth:`write` takes host DOF values,
    evaluates them on the device, and then does the same.
    """

    def __init__(
        self,
        stage,
        skeleton,
        skin=None,
        *,
        name: str = "Character",
        baked: bool = False,
        out_path=None,
        xform=None,
        root_path: str | None = None,
        color=None,
    ):
        if skin is not None and skin.skeleton is not skeleton:
            raise ValidationError("SkelTrack: the skin is bound to a different skeleton")
        self.stage, self.skeleton, self.skin = stage, skeleton, skin
        root_path = root_path or f"/World/{name}"
        self.root_path = root_path
        self.root = UsdSkel.Root.Define(stage, root_path)
        if xform is not None:  # places the whole character (and its baked copy) in the world
            UsdGeom.Xformable(self.root).AddTransformOp().Set(to_usd_matrix(xform))
        skel = UsdSkel.Skeleton.Define(stage, f"{root_path}/Skeleton")
        paths = Vt.TokenArray(joint_paths(skeleton))
        skel.CreateJointsAttr(paths)
        skel.CreateJointNamesAttr(Vt.TokenArray(skeleton.joint_names))
        rest_local = skeleton.fk_local(skeleton.pose_dofs())[0].astype(np.float64)
        bind = skin.bind_matrices if skin is not None else skeleton.fk(skeleton.pose_dofs())[0].astype(np.float64)
        for j in np.flatnonzero(np.linalg.det(bind[:, :3, :3]) < 0):
            warnings.warn(
                f"joint {skeleton.joint_names[j]}: bind matrix has a negative determinant; Blender's USD importer skips such animation",
                stacklevel=3,
            )
        skel.CreateBindTransformsAttr(to_usd_matrices(bind))
        skel.CreateRestTransformsAttr(to_usd_matrices(rest_local))
        skel.GetPrim().SetCustomDataByKey("warpanim:joints", dof_meta(skeleton))
        skel.GetPrim().SetCustomDataByKey(
            "warpanim:jointNames", Vt.StringArray([n or "" for n in skeleton.original_names])
        )
        self.anim = define_animation(stage, f"{root_path}/Anim", skeleton)
        binding = UsdSkel.BindingAPI.Apply(self.root.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        binding.CreateAnimationSourceRel().SetTargets([self.anim.GetPath()])
        self.baked = None
        if skin is not None:
            mesh = _write_mesh(stage, f"{root_path}/Mesh", skin, self.anim, out_path)
            set_look(mesh, color)
            if baked:
                tri = skin.triangles
                self.baked = MeshTrack(stage, f"{root_path}Baked", [3] * len(tri), tri.reshape(-1), skin.texcoords)
                set_look(self.baked.prim, color)
                self.baked.prim.GetPrim().SetCustomDataByKey("warpanim:bakedFrom", f"{root_path}/Mesh")
                if xform is not None:
                    self.baked.prim.AddTransformOp().Set(to_usd_matrix(xform))
        self.num_morphs = skin.num_morphs if skin is not None else 0
        self._translations = self.anim.GetTranslationsAttr()
        self._rotations = self.anim.GetRotationsAttr()
        self._weights = self.anim.GetBlendShapeWeightsAttr() if self.num_morphs else None
        self._block = HostBlock(skeleton.device)
        self._rig: Rig | None = None
        self._fk: tuple | None = None

    def attribute(self, name: str, type_name: str = "string") -> AttributeTrack:
        """A time-sampled custom attribute on the SkelRoot (``warpanim:state``, say)."""
        return AttributeTrack(self.root.GetPrim(), name, type_name)

    # -- frames ------------------------------------------------------------------------
    def write(self, frame: int, dofs, morph_weights=None) -> None:
        """Write the pose ``dofs [D]`` (and blend-shape weights ``[M]``) at ``frame``.

        Host values: one upload, FK (and with a baked copy the whole rig) on the
        device, then :meth:`write_pose`'s single copy back.
        """
        d = np.asarray(dofs, dtype=np.float64).reshape(1, -1)
        if d.shape[1] != self.skeleton.num_dofs:
            raise ValidationError(f"dofs: expected {self.skeleton.num_dofs} values, got {d.shape[1]}")
        if not np.all(np.isfinite(d)):
            raise ValidationError(f"frame {frame}: dofs are not finite")
        mw = self._host_weights(morph_weights)
        if self.baked is None:
            if self._fk is None:
                self._fk = tuple(
                    wp.empty((1, self.skeleton.num_joints), dtype=wp.mat44, device=self.skeleton.device)
                    for _ in range(2)
                )
            local, world = self._fk
            self.skeleton.fk_device(self.skeleton.as_dof_array(d), world, local)
            self.write_pose(frame, local, mw)
            return
        if self._rig is None:
            self._rig = Rig(self.skeleton, self.skin)
        x = np.concatenate([d[0], mw])[None]
        self.write_rig(frame, self._rig.evaluate_device(wp.array(x, dtype=float, device=self.skeleton.device)))

    def write_rig(self, frame: int, buffers: dict, instance: int = 0) -> None:
        """Write instance ``instance`` of what :meth:`Rig.evaluate_device` returned
        (``local``, ``morphs``, ``points``, ``normals``; device arrays)."""
        self.write_pose(
            frame, buffers["local"], buffers.get("morphs"), buffers.get("points"), buffers.get("normals"), instance
        )

    def write_pose(self, frame: int, local, morph_weights=None, points=None, normals=None, instance: int = 0) -> None:
        """Write one frame from device arrays, in one device-to-host copy.

        Args:
            local: ``[N, J]`` ``wp.mat44`` joint-local matrices (column vectors,
                ``W = W_parent L``), as :meth:`Skeleton.fk_device` writes them;
                row ``instance`` is this character.
            morph_weights: ``[N, >= M]`` float device array (the rig's ``morphs``)
                or ``[M]`` host values; None for zeros.
            points, normals: ``[N, V]`` vec3 device arrays of the skinned mesh,
                needed for the baked copy (normals optional).
        """
        M = self.num_morphs
        parts = [JointSamples(local, instance, 1, name=f"{self.root_path}: local")]
        weights_on_device = M > 0 and isinstance(morph_weights, wp.array)
        if weights_on_device:
            parts.append(FloatRows(morph_weights, M, instance, 1, name=f"{self.root_path}: morph_weights"))
        if self.baked is not None:
            if points is None:
                raise ValidationError(
                    f"{self.root_path}: the baked copy needs the skinned points (Rig.evaluate_device's 'points')"
                )
            parts.append(Vec3Rows(points, instance, 1, name=f"{self.root_path}: points"))
            if normals is not None:
                parts.append(Vec3Rows(normals, instance, 1, name=f"{self.root_path}: normals"))
        views = self._block.gather(parts)
        tr, rot = views[0][0][0], views[0][1][0]
        _check_samples(self.root_path, frame, tr, rot)
        t = Usd.TimeCode(frame)
        self._translations.Set(Vt.Vec3fArray.FromNumpy(tr), t)
        self._rotations.Set(Vt.QuatfArray.FromNumpy(rot), t)
        k = 1
        if M:
            if weights_on_device:
                w = views[k][0]
                k += 1
            else:
                w = self._host_weights(morph_weights).astype(np.float32)
            self._weights.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(w)), t)
        if self.baked is not None:
            self.baked.write_host(frame, views[k][0], views[k + 1][0] if normals is not None else None)

    def _host_weights(self, morph_weights) -> np.ndarray:
        M = self.num_morphs
        mw = np.zeros(M) if morph_weights is None else np.asarray(morph_weights, dtype=np.float64).reshape(-1)
        if mw.shape != (M,):
            raise ValidationError(f"morph_weights: expected {M} values, got {mw.shape}")
        if not np.all(np.isfinite(mw)):
            raise ValidationError("morph_weights: not finite")
        return mw


def define_animation(stage, path: str, skeleton) -> UsdSkel.Animation:
    """A SkelAnimation for ``skeleton``'s joints, with unit scales (warpanim's joints do not scale)."""
    anim = UsdSkel.Animation.Define(stage, path)
    anim.CreateJointsAttr(Vt.TokenArray(joint_paths(skeleton)))
    anim.CreateTranslationsAttr()
    anim.CreateRotationsAttr()
    anim.CreateScalesAttr(Vt.Vec3hArray.FromNumpy(np.ones((skeleton.num_joints, 3), np.float16)))
    return anim


class CrowdTrack:
    """``count`` characters of one rig: a prototype and per character a SkelRoot with its own joint samples.

    The prototype (Skeleton + skinned Mesh + Anim, :class:`SkelTrack`) sits
    under a class prim at ``prototype``; each character is a SkelRoot
    ``<path>/<name>_<i:04d>`` under the Xform ``path`` that references it
    and overrides the Anim's samples. With ``instanced`` the roots are
    instanceable and each binds its own SkelAnimation under ``<path>Anims``
    (Hydra tools share the prototype's data; Blender 5.0.1 poses every
    instance alike, so it is not the default).

    :meth:`write` takes every character's local matrices on the device and
    makes one device-to-host copy per frame.
    """

    def __init__(
        self,
        stage,
        skeleton,
        skin=None,
        count: int = 1,
        *,
        path: str = "/World/Crowd",
        name: str = "character",
        prototype: str = "/_prototypes/Character",
        instanced: bool = False,
        out_path=None,
    ):
        count = int(count)
        if count < 1:
            raise ValidationError(f"CrowdTrack: count must be >= 1, got {count}")
        proto = Sdf.Path(prototype)
        if proto.pathElementCount != 2 or not proto.IsAbsolutePath():
            raise ValidationError(f"CrowdTrack: prototype must be a path /CLASS/NAME, got {prototype!r}")
        self.skeleton, self.count, self.instanced = skeleton, count, instanced
        UsdGeom.Xform.Define(stage, path)  # typed, so DCCs parent the characters under it
        stage.CreateClassPrim(proto.GetParentPath())
        self.prototype = SkelTrack(stage, skeleton, skin, root_path=prototype, out_path=out_path)
        self.paths = [f"{path}/{name}_{i:04d}" for i in range(count)]
        self.anims = []
        for i, root_path in enumerate(self.paths):
            root = stage.DefinePrim(root_path, "SkelRoot")
            root.GetReferences().AddInternalReference(proto)
            if instanced:
                root.SetInstanceable(True)
                anim = define_animation(stage, f"{path}Anims/{name}_{i:04d}", skeleton)
                UsdSkel.BindingAPI.Apply(root).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
            else:  # the prototype's own Anim prim, overridden per character
                anim = UsdSkel.Animation(stage.GetPrimAtPath(f"{root_path}/Anim"))
            self.anims.append(anim)
        self._translations = [a.GetTranslationsAttr() for a in self.anims]
        self._rotations = [a.GetRotationsAttr() for a in self.anims]
        self._block = HostBlock(skeleton.device)

    def write(self, frame: int, local) -> None:
        """Write every character's pose from local matrices ``[count, J]`` (``wp.mat44``, device)."""
        ((tr, rot),) = self._block.gather([JointSamples(local, 0, self.count, name="crowd: local")])
        if not (np.isfinite(tr.sum()) and np.isfinite(rot.sum())):
            bad = int(np.flatnonzero(~(np.isfinite(tr).all((1, 2)) & np.isfinite(rot).all((1, 2))))[0])
            _check_samples(self.paths[bad], frame, tr[bad], rot[bad])
        t = Usd.TimeCode(frame)
        for i in range(self.count):  # USD has one attribute per character
            self._translations[i].Set(Vt.Vec3fArray.FromNumpy(tr[i]), t)
            self._rotations[i].Set(Vt.QuatfArray.FromNumpy(rot[i]), t)


def _write_mesh(stage, mesh_path, skin, anim, out_path):
    mesh = UsdGeom.Mesh.Define(stage, mesh_path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(skin.rest_points.astype(np.float32)))
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(skin.rest_normals.astype(np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(skin.triangles)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(skin.triangles.reshape(-1).astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    lo, hi = skin.rest_points.min(0), skin.rest_points.max(0)
    mesh.CreateExtentAttr(extent_value(lo, hi))
    if skin.texcoords is not None:
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        st.Set(Vt.Vec2fArray.FromNumpy(skin.texcoords.astype(np.float32)))
    _bind_material(stage, mesh, skin, out_path)
    b = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    K = skin.influence_width
    b.CreateJointIndicesPrimvar(False, K).Set(Vt.IntArray.FromNumpy(skin.joint_indices.reshape(-1).astype(np.int32)))
    b.CreateJointWeightsPrimvar(False, K).Set(
        Vt.FloatArray.FromNumpy(skin.joint_weights.reshape(-1).astype(np.float32))
    )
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
    return mesh


def _safe(name, k):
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
