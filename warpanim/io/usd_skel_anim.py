"""A UsdSkelAnimation played as UsdSkel plays it, on a skeleton from :func:`read_usd_skins`.

:class:`UsdSkelClip` keeps the animation's own time samples (any joint
subset; joints it does not name stay at rest; samples need not be one per time
code) and interpolates them as USD does between samples: translations and
scales linearly, rotations by ``GfSlerp`` (shortest arc), values held before
the first and after the last sample. ``evaluate(times)`` then turns the local
transforms into the skeleton's DOFs (``rest`` locked, ``rx ry rz`` relative to
the rest rotation by a gimbal-safe ``Rz Ry Rx`` decomposition, ``tx ty tz`` from
the rest translation, metres in the stage frame), so ``skeleton.fk`` of the
result reproduces UsdSkel's joint transforms at any time, not only on samples.
"""

from __future__ import annotations

import warnings

import numpy as np
from pxr import Usd, UsdSkel

from ..errors import ValidationError
from ..rotations import euler_xyz as _euler_xyz
from ..rotations import quat_to_matrix

__all__ = ["UsdSkelClip", "read_skel_clip"]

_DOFS_PER_JOINT = 7  # rest, rx, ry, rz, tx, ty, tz (see usd_skel_read)


def _samples(attr, width: int):
    """``(times [S], values [S, n, width])`` of an array attribute; its default as one sample."""
    times = list(attr.GetTimeSamples())
    if times:
        vals = [np.asarray(attr.Get(t), dtype=np.float64).reshape(-1, width) for t in times]
        return np.asarray(times, dtype=np.float64), vals
    v = attr.Get()
    if v is None or len(v) == 0:
        return None, None
    return np.zeros(1), [np.asarray(v, dtype=np.float64).reshape(-1, width)]


def _bracket(times: np.ndarray, tc: np.ndarray):
    i = np.clip(np.searchsorted(times, tc, side="right") - 1, 0, len(times) - 1)
    j = np.minimum(i + 1, len(times) - 1)
    span = times[j] - times[i]
    u = np.where(span > 0, (tc - times[i]) / np.where(span > 0, span, 1.0), 0.0)
    return i, j, np.clip(u, 0.0, 1.0)


def _slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """GfSlerp of ``(i, j, k, real)`` quaternions ``[T, n, 4]`` by ``u [T]`` (shortest arc)."""
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    th = np.arccos(np.clip(d, -1.0, 1.0))
    sn = np.sin(th)
    u = u[:, None, None]
    small = (1.0 - d) <= 1e-5
    a = np.where(small, 1.0 - u, np.sin((1.0 - u) * th) / np.where(small, 1.0, sn))
    b = np.where(small, u, np.sin(u * th) / np.where(small, 1.0, sn))
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


class UsdSkelClip:
    """A UsdSkelAnimation's samples as a clip of a read skeleton's DOFs.

    Attributes:
        name: the animation prim's name; ``fps`` the stage's time codes per second.
        joints: skeleton joint index of each animated joint (the animation's order).
    """

    def __init__(
        self, skeleton, name, fps, joints, translations, rotations, scales, blend_shapes=(), weights=(None, None)
    ):
        self.skeleton, self.name, self.fps = skeleton, name, float(fps)
        self.blend_shapes = list(blend_shapes)
        self._w = weights
        self.joints = np.asarray(joints, dtype=np.int64)
        self._t, self._r, self._s = translations, rotations, scales
        ts = [a[0] for a in (translations, rotations, scales, weights) if a[0] is not None]
        allt = np.concatenate(ts) if ts else np.zeros(1)
        self._range = (float(allt.min()) / self.fps, float(allt.max()) / self.fps)

    @property
    def num_channels(self) -> int:
        return self.skeleton.num_dofs

    @property
    def range(self) -> tuple[float, float]:
        return self._range

    def _lerp(self, samples, tc, rest):
        times, vals = samples
        if times is None:
            return np.broadcast_to(rest, (len(tc),) + rest.shape)
        i, j, u = _bracket(times, tc)
        v = np.asarray(vals)  # [S, n, k]
        return v[i] * (1 - u)[:, None, None] + v[j] * u[:, None, None]

    def blend_shape_weights(self, times) -> np.ndarray:
        """Blend-shape weights ``[T, len(blend_shapes)]`` at ``times`` (s), linear between samples."""
        tc = np.asarray(times, dtype=np.float64).reshape(-1) * self.fps
        if self._w[0] is None:
            return np.zeros((len(tc), len(self.blend_shapes)))
        return self._lerp(self._w, tc, None)[:, :, 0]

    def local_rigid(self, times) -> tuple[np.ndarray, np.ndarray]:
        """Animated joints' ``(rotations [T, n, 3, 3], translations [T, n, 3])`` in file units."""
        tc = np.asarray(times, dtype=np.float64).reshape(-1) * self.fps
        n = len(self.joints)
        times_r, vals_r = self._r
        if times_r is None:
            R = np.broadcast_to(self._rest_r, (len(tc), n, 3, 3))
        else:
            q = np.asarray(vals_r)
            i, j, u = _bracket(times_r, tc)
            R = quat_to_matrix(_slerp(q[i], q[j], u))
        t = self._lerp(self._t, tc, self._rest_t)
        return R, t

    def _stage_locals(self, t: np.ndarray):
        """Every joint's stage-frame local ``(rotation, translation (m), linear part with scale)``."""
        sk, info = self.skeleton, self.skeleton.usd
        R = np.repeat(self._rest_r_all[None], len(t), axis=0)
        tr = np.repeat(self._rest_t_all[None], len(t), axis=0)
        if len(self.joints):
            R[:, self.joints], tr[:, self.joints] = self.local_rigid(t)
        P = np.repeat(info.prefix[None], len(t), axis=0)  # [T, J, 4, 4]
        if info.animated_placement and self._stage is not None:
            roots = np.flatnonzero(sk.parents < 0)
            P[:, roots] = info.placement(self._stage, t * self.fps)[:, None]
        lin = np.repeat(self._rest_lin_all[None], len(t), axis=0)
        if len(self.joints):
            sc = self._lerp(self._s, t * self.fps, np.ones((len(self.joints), 3)))
            lin[:, self.joints] = R[:, self.joints] * sc[:, :, None, :]
        R = P[..., :3, :3] @ R
        lin = P[..., :3, :3] @ lin
        tr = np.einsum("tjab,tjb->tja", P[..., :3, :3], tr * info.scale) + P[..., :3, 3]
        return R, tr, lin

    def evaluate(self, times) -> np.ndarray:
        """DOF values ``[T, num_dofs]`` at ``times`` (s); joints the animation does not name stay at rest.

        Joint scales are not DOFs (played as 1, with the warning given on reading);
        :meth:`world_matrices` keeps them.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(t)):
            raise ValidationError(f"{self.name}: times are not finite")
        sk, info = self.skeleton, self.skeleton.usd
        out = np.tile(sk.pose_dofs(), (len(t), 1))
        if len(self.joints) == 0 and not (info.animated_placement and self._stage is not None):
            return out
        J = sk.num_joints
        R, tr, _ = self._stage_locals(t)
        rel = np.swapaxes(info.rest_rotation, -1, -2)[None] @ R
        e = _euler_xyz(rel.reshape(-1, 3, 3)).reshape(len(t), J, 3)
        if len(t) > 1:
            e = np.unwrap(e, axis=0)
        base = sk.dof_start[:-1]
        for k in range(3):
            out[:, base + 1 + k] = e[..., k]
            out[:, base + 4 + k] = tr[..., k] - info.rest_translation[None, :, k]
        return out

    def world_matrices(self, times) -> np.ndarray:
        """Stage-frame joint matrices ``[T, J, 4, 4]`` (float64, column vectors) at ``times`` (s),
        joint scales included: ``skin.deform(clip.world_matrices(t))`` is UsdSkel's skinning
        even for scaled joints, which the DOFs cannot express. Composed level by level of the tree."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        sk = self.skeleton
        _, tr, lin = self._stage_locals(t)
        L = np.zeros((len(t), sk.num_joints, 4, 4))
        L[..., :3, :3], L[..., :3, 3], L[..., 3, 3] = lin, tr, 1.0
        depth = np.zeros(sk.num_joints, dtype=np.int64)
        for j, p in enumerate(sk.parents):  # once per call, over the joint list (not per frame)
            depth[j] = 0 if p < 0 else depth[p] + 1
        W = L.copy()
        for d in range(1, int(depth.max()) + 1):
            idx = np.flatnonzero(depth == d)
            W[:, idx] = W[:, sk.parents[idx]] @ L[:, idx]
        return W

    def bake(self, fps: float | None = None):
        """A :class:`~warpanim.anim.clip.BakedClip` sampled at ``fps`` (default the stage's) over the range."""
        from ..anim.clip import BakedClip
        from .usd_math import sample_clip

        fps = self.fps if fps is None else float(fps)
        times, vals = sample_clip(self, fps)
        return BakedClip(vals, fps, times[0], name=self.name)


def read_skel_clip(stage, skeleton, source: str) -> UsdSkelClip:
    """The animation bound to ``skeleton.usd.path`` (``skel:animationSource``), else the first
    SkelAnimation of the stage; a rest-pose clip (with a warning) when there is none."""
    info = skeleton.usd
    if skeleton.num_dofs != _DOFS_PER_JOINT * skeleton.num_joints:
        raise ValidationError(f"{source}: {info.path}: not a skeleton read by read_usd_skins")
    skel_prim = stage.GetPrimAtPath(info.path)
    if not skel_prim:
        raise ValidationError(f"{source}: no Skeleton at {info.path}")
    prim = None  # the animation UsdSkel itself binds to this skeleton
    root = UsdSkel.Root.Find(skel_prim)
    if root:
        cache = UsdSkel.Cache()
        cache.Populate(root, Usd.TraverseInstanceProxies())
        aq = cache.GetSkelQuery(UsdSkel.Skeleton(skel_prim)).GetAnimQuery()
        prim = aq.GetPrim() if aq else None
        if prim is not None and skel_prim.IsInstanceProxy():  # the query answers with the prototype's prim
            targets = UsdSkel.BindingAPI(skel_prim).GetAnimationSourceRel().GetForwardedTargets()
            prim = stage.GetPrimAtPath(targets[0]) if targets else prim
    fps = stage.GetTimeCodesPerSecond() or 24.0
    empty = (None, None)
    if prim is None or not prim.IsValid():
        other = next((p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdSkel.Animation)), None)
        extra = f" (unbound {other.GetPath()} ignored, as UsdSkel ignores it)" if other is not None else ""
        warnings.warn(
            f"{source}: {info.path}: no bound SkelAnimation; the clip holds the rest pose{extra}", stacklevel=3
        )
        return _with_rest(UsdSkelClip(skeleton, "rest", fps, [], empty, empty, empty), stage)
    anim = UsdSkel.Animation(prim)
    if not UsdSkel.Cache().GetAnimQuery(prim).ComputeJointLocalTransforms(Usd.TimeCode.EarliestTime()):
        warnings.warn(
            f"{prim.GetPath()}: lacks translations, rotations or scales, so UsdSkel ignores it; the clip holds the rest pose",
            stacklevel=3,
        )
        return _with_rest(UsdSkelClip(skeleton, "rest", fps, [], empty, empty, empty), stage)
    tokens = [str(x) for x in (anim.GetJointsAttr().Get() or [])]
    lookup = {p: i for i, p in enumerate(info.joint_paths)}
    missing = [x for x in tokens if x not in lookup]
    if missing:
        warnings.warn(f"{prim.GetPath()}: joints {missing[:3]} are not in {info.path}; ignored", stacklevel=3)
    keep = [k for k, x in enumerate(tokens) if x in lookup]
    joints = [lookup[tokens[k]] for k in keep]

    def pick(samples, width):
        times, vals = samples
        if times is None:
            return empty
        bad = [v.shape[0] for v in vals if v.shape[0] != len(tokens)]
        if bad:
            raise ValidationError(f"{source}: {prim.GetPath()}: {bad[0]} values for {len(tokens)} joints")
        return times, [v[keep] for v in vals]

    tr = pick(_samples(anim.GetTranslationsAttr(), 3), 3)
    ro = pick(_samples(anim.GetRotationsAttr(), 4), 4)
    sc = pick(_samples(anim.GetScalesAttr(), 3), 3)
    if sc[0] is not None and any(np.abs(v - 1.0).max(initial=0) > 1e-6 for v in sc[1]):
        warnings.warn(
            f"{prim.GetPath()}: joint scales are not supported by DOFs (evaluate plays them as scale 1; "
            "world_matrices keeps them)",
            stacklevel=3,
        )
    bs = [str(x) for x in (anim.GetBlendShapesAttr().Get() or [])]
    bw = _samples(anim.GetBlendShapeWeightsAttr(), 1) if bs else (None, None)
    if bw[0] is not None and any(v.shape[0] != len(bs) for v in bw[1]):
        raise ValidationError(f"{source}: {prim.GetPath()}: blendShapeWeights do not match its {len(bs)} blendShapes")
    clip = UsdSkelClip(skeleton, prim.GetName(), fps, joints, tr, ro, sc, bs, bw)
    return _with_rest(clip, stage)


def _with_rest(clip: UsdSkelClip, stage) -> UsdSkelClip:
    """File-unit rest locals of every joint (for joints and components the animation leaves out)."""
    info = clip.skeleton.usd
    inv = np.linalg.inv(info.prefix)
    clip._rest_r_all = inv[:, :3, :3] @ info.rest_rotation
    clip._rest_t_all = (np.einsum("nab,nb->na", inv[:, :3, :3], info.rest_translation) + inv[:, :3, 3]) / info.scale
    clip._rest_lin_all = inv[:, :3, :3] @ info.rest_linear
    clip._rest_r = clip._rest_r_all[clip.joints]
    clip._rest_t = clip._rest_t_all[clip.joints]
    clip._stage = stage
    return clip
