"""UsdSkel export and import of a warpanim rig: :func:`write_usd_skel`, :func:`read_usd_skel`.

The file layout and the per-frame writers are in
:mod:`warpanim.io.usd_skel_tracks` (:class:`SkelTrack`, :class:`CrowdTrack`);
matrix and quaternion conversions at the USD boundary in
:mod:`warpanim.io.usd_math`. USD matrices are row-vector and warpanim's
column-vector: every matrix is transposed there and nowhere else.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from ..errors import ValidationError
from ..rig.morph import Morph
from ..rig.skeleton import DOF, Joint, Skeleton, ball_dofs
from ..rig.skin import Skin
from .usd_anim import sample_clip
from .usd_cache import UsdCache
from .usd_math import from_usd_matrices, joint_paths, parent_of_path, quaternions
from .usd_skel_tracks import CrowdTrack, SkelTrack

__all__ = ["CrowdTrack", "SkelTrack", "joint_paths", "local_matrices", "quaternions", "read_usd_skel", "write_usd_skel"]


def local_matrices(skeleton, dofs) -> np.ndarray:
    """Joint-local matrices ``[N, J, 4, 4]`` (float64, column vectors; ``W = W_parent L``)
    of ``dofs [N, D]``, from the FK pass itself (no matrix inverses)."""
    return skeleton.fk_local(np.atleast_2d(dofs)).astype(np.float64)


# -- export --------------------------------------------------------------------------
def write_usd_skel(
    path,
    skeleton: Skeleton,
    skin: Skin | None = None,
    *,
    animation=None,
    morph_animation=None,
    fps: float = 24.0,
    name: str = "Character",
    baked: bool = False,
    start: int = 0,
) -> Path:
    """Write ``skeleton`` (and ``skin`` with its blend shapes) as UsdSkel, atomically.

    Args:
        path: the ``.usdc``/``.usda``/``.usd`` file to write (a skin's texture is
            copied beside it).
        skeleton: the joints and DOFs; written as a UsdSkel Skeleton with the
            DOF structure in ``customData`` (so :func:`read_usd_skel` rebuilds it).
        skin: the bound mesh and its blend shapes, or None for a bare skeleton.
        animation: DOF values ``[T, D]`` for time codes ``start .. start + T - 1``,
            or a clip (anything with ``evaluate(times)`` and ``range``, sampled at
            ``fps`` over its range, both ends included); default: one sample of
            the skeleton's pose.
        morph_animation: blend-shape weights ``[T, M]`` (default zeros).
        fps: time codes per second of the stage.
        name: the character's prim, ``/World/<name>``.
        baked: also write ``/World/<name>Baked``, a plain Mesh with time-sampled
            skinned points and normals, for tools that don't evaluate UsdSkel.
        start: the first time code when ``animation`` is an array (a clip's own
            start time decides otherwise).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if hasattr(animation, "evaluate") and hasattr(animation, "range"):  # a Clip or BakedClip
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
    with UsdCache(path, fps=fps, start_frame=start) as cache:
        track = SkelTrack(cache.stage, skeleton, skin, name=name, baked=baked, out_path=path)
        for t in range(T):
            track.write(start + t, dofs[t], mw[t])
            cache.end_frame(start + t)
    return path


# -- import --------------------------------------------------------------------------
def _read_foreign(stage, path, device, root, mesh):
    from .usd_skel_read import _build_skeleton, read_usd_skins

    try:
        found = read_usd_skins(path, device=device)
    except ValidationError:
        found = []
    if mesh is not None:
        found = [b for b in found if b.mesh_path == str(mesh)]
        if not found:
            raise ValidationError(f"{path}: {mesh} is not a skinned Mesh under a SkelRoot")
    if root is not None:
        found = [b for b in found if b.mesh_path.startswith(root.rstrip("/") + "/")]
    if found:
        return found[0].skeleton, found[0].skin
    prim = next(
        (
            p
            for p in stage.Traverse(Usd.TraverseInstanceProxies())
            if p.IsA(UsdSkel.Skeleton) and (root is None or str(p.GetPath()).startswith(root.rstrip("/") + "/"))
        ),
        None,
    )
    if prim is None:
        raise ValidationError(f"{path}: no UsdSkel Skeleton prim")
    return _build_skeleton(stage, UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(prim)), device, str(path)), None


def read_usd_skel(
    path, *, device=None, root: str | None = None, mesh: str | None = None
) -> tuple[Skeleton, Skin | None]:
    """Rebuild ``(skeleton, skin_or_None)`` from a UsdSkel file.

    Args:
        path: a USD file holding a UsdSkel Skeleton (and optionally a bound Mesh).
        device: the Warp device of the rebuilt skeleton and skin (default: CUDA
            if present, else the CPU).
        root: a SkelRoot path, to pick one character of several (instance
            proxies included); default: the first Skeleton in the file.
        mesh: a skinned Mesh's path, to pick that mesh (and the skeleton it binds).

    A file warpanim wrote (``warpanim:joints`` custom data) gets its DOF
    structure back. Any other file is read by UsdSkel's rules with
    :func:`warpanim.io.usd_skel_read.read_usd_skins` (the first skinned mesh,
    or ``mesh``, or the first under ``root``); its skeleton's joints are
    ``rest, rx, ry, rz, tx, ty, tz`` from the rest transform and ``skin.deform``
    gives Y-up metres in the stage frame. A skeleton bound by no mesh comes
    back as ``(skeleton, None)``. Blend shapes come back as morphs, in binding order.
    """
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    is_ours = any(
        p.IsA(UsdSkel.Skeleton) and p.GetCustomDataByKey("warpanim:joints")
        for p in stage.Traverse(Usd.TraverseInstanceProxies())
    )
    if not is_ours or mesh is not None:
        return _read_foreign(stage, path, device, root, mesh)
    scope = [
        p
        for p in stage.Traverse(Usd.TraverseInstanceProxies())
        if root is None or str(p.GetPath()).startswith(root.rstrip("/") + "/")
    ]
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
                [
                    DOF(d["name"], d["value"], float(d["min"]), float(d["max"]), tuple(d["axis"]), d["kind"])
                    for d in j["dofs"]
                ],
                box=tuple(map(tuple, j["box"])),
            )
            for j in json.loads(meta)
        ]
    else:
        tokens = list(skel.GetJointsAttr().Get())
        rest = from_usd_matrices(skel.GetRestTransformsAttr().Get())
        index = {t: i for i, t in enumerate(tokens)}
        joints = [
            Joint(t.rsplit("/", 1)[-1], parent_of_path(t, index), tuple(rest[i, :3, 3]), ball_dofs())
            for i, t in enumerate(tokens)
        ]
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
        raise ValidationError(
            f"{path}: {mesh_prim.GetPath()} has non-triangle faces; warpanim skins are triangle meshes"
        )
    tris = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    ji = b.GetJointIndicesPrimvar()
    K = ji.GetElementSize()
    idx = np.asarray(ji.Get(), dtype=np.int64).reshape(-1, K)
    wts = np.asarray(b.GetJointWeightsPrimvar().Get(), dtype=np.float64).reshape(-1, K)
    bind = from_usd_matrices(skel.GetBindTransformsAttr().Get())
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    tex = np.asarray(st.Get(), dtype=np.float64) if st and st.HasValue() else None
    skin = Skin(
        skeleton,
        pts,
        (idx, wts),
        tris,
        bind,
        normals=None if nrm is None else np.asarray(nrm, dtype=np.float64),
        texcoords=tex,
        source=str(path),
    )
    for target in b.GetBlendShapeTargetsRel().GetTargets():
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        off = np.asarray(shape.GetOffsetsAttr().Get(), dtype=np.float64)
        noff = shape.GetNormalOffsetsAttr().Get()
        pi = shape.GetPointIndicesAttr().Get()
        pi = np.arange(len(pts)) if pi is None or len(pi) == 0 else np.asarray(pi)
        skin.add_morph(
            Morph(
                shape.GetPrim().GetName(),
                len(pts),
                pi,
                off,
                None if noff is None else np.asarray(noff, dtype=np.float64),
            )
        )
    return skeleton, skin
