"""Clips to and from ``UsdSkelAnimation``.

Export samples a clip at the stage rate (:func:`sample_clip`; the writer is
:func:`warpanim.io.usd_skel.write_usd_skel`: translations, quaternion
rotations and blend-shape weights as time samples). Import reads a
SkelAnimation's local transforms back into DOF values for a warpanim
skeleton, as a :class:`~warpanim.anim.clip.BakedClip`: ball joints by Euler
decomposition ``R = Rz Ry Rx`` (or the joint's own order of three coordinate
axes, as BVH joints have: :func:`warpanim.rotations.euler_from_matrix`),
hinges by their angle, translations by
projection onto the DOF axes; angles are unwrapped over time.
"""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdSkel

from ..errors import ValidationError
from ..rotations import euler_from_matrix
from ..rotations import euler_xyz as _euler_xyz
from .usd_math import from_usd_matrices, joint_paths, sample_clip  # noqa: F401  (sample_clip: public here too)

_UNITS = {(1.0, 0.0, 0.0): 0, (0.0, 1.0, 0.0): 1, (0.0, 0.0, 1.0): 2}


def dofs_from_locals(skeleton, locals_: np.ndarray) -> np.ndarray:
    """DOF values ``[T, D]`` reproducing local matrices ``[T, J, 4, 4]`` (column vectors)."""
    T = locals_.shape[0]
    out = np.zeros((T, skeleton.num_dofs))
    for j in range(skeleton.num_joints):
        a, b = skeleton.dof_start[j], skeleton.dof_start[j + 1]
        R = locals_[:, j, :3, :3]
        t = locals_[:, j, :3, 3] - skeleton.offsets[j]
        rot = [k for k in range(a, b) if skeleton.dofs[k].kind == "rotate"]
        names = [skeleton.dofs[k].name for k in rot]
        if names == ["rx", "ry", "rz"]:
            out[:, rot] = _euler_xyz(R)
        elif names == ["rest", "rx", "ry", "rz"]:  # a joint read from UsdSkel: R = R_rest Rz Ry Rx
            d0 = skeleton.dofs[rot[0]]
            ax = np.asarray(d0.axis)
            K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
            R0 = np.eye(3) + np.sin(d0.value) * K + (1 - np.cos(d0.value)) * K @ K
            out[:, rot[0]] = d0.value
            out[:, rot[1:]] = _euler_xyz(R0.T[None] @ R)
        elif len(rot) == 1:
            ax = np.asarray(skeleton.dofs[rot[0]].axis)
            # R = exp(theta [ax]x): sin from the skew part, cos from the trace
            skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1) / 2
            out[:, rot[0]] = np.arctan2(skew @ ax, (np.trace(R, axis1=1, axis2=2) - 1) / 2)
        elif len(rot) == 3 and len({_UNITS.get(skeleton.dofs[k].axis) for k in rot} - {None}) == 3:
            out[:, rot] = euler_from_matrix(R, [_UNITS[skeleton.dofs[k].axis] for k in rot])
        elif rot:
            raise ValidationError(f"joint {skeleton.joint_names[j]}: cannot recover DOFs {names} from matrices")
        for k in range(a, b):
            if skeleton.dofs[k].kind == "translate":
                out[:, k] = t @ np.asarray(skeleton.dofs[k].axis)
    rotating = np.array([d.kind == "rotate" and d.min < d.max for d in skeleton.dofs])
    out[:, rotating] = np.unwrap(out[:, rotating], axis=0)
    return out


def read_usd_anim(path, skeleton, root: str | None = None):
    """The ``UsdSkelAnimation`` of ``skeleton`` in ``path`` as a clip of its DOFs.

    A skeleton from :func:`warpanim.io.usd_skel_read.read_usd_skins` (it carries
    ``skeleton.usd``) gets a :class:`~warpanim.io.usd_skel_anim.UsdSkelClip`: the
    animation its Skeleton binds (else the first one), any joint subset, sparse
    samples interpolated as UsdSkel does. Otherwise (a skeleton warpanim wrote):
    the first ``UsdSkelAnimation`` (with ``root``, a SkelRoot path, instanced or
    not: the animation that root binds, ``skel:animationSource``, else the first
    one under it) as a baked clip.
    """
    from ..anim.clip import BakedClip  # on use: warpanim.anim is not needed to write clips

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    if getattr(skeleton, "usd", None) is not None:
        from .usd_skel_anim import read_skel_clip

        return read_skel_clip(stage, skeleton, str(path))
    prim = None
    if root is not None:
        rp = stage.GetPrimAtPath(root)
        targets = (
            UsdSkel.BindingAPI(rp).GetAnimationSourceRel().GetTargets() if rp and rp.HasAPI(UsdSkel.BindingAPI) else []
        )
        if targets and stage.GetPrimAtPath(targets[0]).IsA(UsdSkel.Animation):
            prim = stage.GetPrimAtPath(targets[0])
    if prim is None:
        prims = stage.Traverse(Usd.TraverseInstanceProxies())
        prim = next(
            (
                p
                for p in prims
                if p.IsA(UsdSkel.Animation) and (root is None or str(p.GetPath()).startswith(root.rstrip("/") + "/"))
            ),
            None,
        )
    if prim is None:
        raise ValidationError(f"{path}: no UsdSkelAnimation prim")
    anim = UsdSkel.Animation(prim)
    joints = list(anim.GetJointsAttr().Get())
    want = joint_paths(skeleton)
    if joints != want:
        raise ValidationError(
            f"{path}: the animation's joints do not match the skeleton ({len(joints)} vs {len(want)})"
        )
    times = sorted(set(anim.GetTranslationsAttr().GetTimeSamples()) | set(anim.GetRotationsAttr().GetTimeSamples()))
    if not times:
        raise ValidationError(f"{path}: {prim.GetPath()} has no time samples")
    aq = UsdSkel.Cache().GetAnimQuery(prim)
    locals_ = np.array([from_usd_matrices(aq.ComputeJointLocalTransforms(Usd.TimeCode(t))) for t in times])
    if len(times) > 1 and not np.allclose(np.diff(times), 1.0):
        raise ValidationError(f"{path}: time samples are not one per time code; resample before importing")
    fps = stage.GetTimeCodesPerSecond() or 24.0
    dofs = dofs_from_locals(skeleton, locals_)
    t0 = float(times[0]) / fps
    return BakedClip(dofs, fps, t0, name=prim.GetName())
