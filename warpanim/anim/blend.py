"""Pose blending: batched operations on ``[N, D]`` pose arrays, and graphs built from them.

(CSE169 review, "Animation blending".) Rotations blend as DOF values, the
course's way. That breaks where an angle wraps: blending 3.1 and -3.1 rad
goes the long way through 0. :func:`lerp` therefore takes ``wrap`` (default:
the skeleton's rotation DOFs) and blends those along the shortest arc. It
cannot fix the other failure of Euler blending: two different Euler triples
can be the same orientation, and their average is not; blend quaternions
(:mod:`warpanim.anim.rotation_blend`, ``rotation="quaternion"``) when poses
are far apart.
"""

from __future__ import annotations

import re

import numpy as np
import warp as wp

from .. import parallel
from ..errors import ValidationError
from ..kernels.anim import blend as K
from .rotation_blend import slerp

POSE_NS = 1.5  # an elementwise pose op, per (character, DOF) on one core of the build machine (ns)


def _like(a: wp.array) -> wp.array:
    return wp.empty(a.shape, dtype=float, device=a.device)


def _weights(t, n: int, device) -> wp.array:
    if isinstance(t, wp.array):
        return t
    return wp.array(np.broadcast_to(np.asarray(t, dtype=np.float64), (n,)).copy(), dtype=float, device=device)


def _check(a: wp.array, b: wp.array) -> None:
    if a.shape != b.shape:
        raise ValidationError(f"poses: shapes {a.shape} and {b.shape} differ")


def rotation_mask(skeleton) -> np.ndarray:
    """1 for the skeleton's rotation DOFs (shortest-arc blending), 0 for translations."""
    from ..kernels.rig.skeleton import DOF_ROTATE

    return (skeleton.dof_kind == DOF_ROTATE).astype(np.int32)


def lerp(a: wp.array, b: wp.array, t, wrap=None, out=None) -> wp.array:
    """``a + t (b - a)``; ``t`` scalar or per instance ``[N]``; ``wrap`` per DOF ``[D]``."""
    _check(a, b)
    n, d = a.shape
    out = _like(a) if out is None else out
    w = wp.array(
        np.zeros(d, np.int32) if wrap is None else np.asarray(wrap, dtype=np.int32), dtype=wp.int32, device=a.device
    )
    parallel.launch(K.lerp_poses, (n, d), [a, b, _weights(t, n, a.device), w, out], device=a.device, cost_ns=POSE_NS)
    return out


def _axpby(a, b, alpha, beta, out):
    _check(a, b)
    out = _like(a) if out is None else out
    parallel.launch(K.axpby_poses, a.shape, [a, b, float(alpha), float(beta), out], device=a.device, cost_ns=POSE_NS)
    return out


def add(a, b, out=None):
    return _axpby(a, b, 1.0, 1.0, out)


def subtract(a, b, out=None):
    return _axpby(a, b, 1.0, -1.0, out)


def scale(a, s: float, out=None):
    return _axpby(a, a, float(s), 0.0, out)


def clamp(a: wp.array, skeleton, out=None) -> wp.array:
    """Clamp every DOF to the skeleton's limits."""
    out = _like(a) if out is None else out
    lo = wp.array(np.maximum(skeleton.dof_min, -3e38), dtype=float, device=a.device)
    hi = wp.array(np.minimum(skeleton.dof_max, 3e38), dtype=float, device=a.device)
    parallel.launch(K.clamp_poses, a.shape, [a, lo, hi, out], device=a.device, cost_ns=POSE_NS)
    return out


def combine(a, b, mask, out=None):
    """Per-DOF mask: 1 takes ``a``, 0 takes ``b`` (fractions blend), e.g. upper body from ``a``."""
    _check(a, b)
    m = np.asarray(mask, dtype=np.float64)
    if m.shape != (a.shape[1],):
        raise ValidationError(f"mask: expected shape ({a.shape[1]},), got {m.shape}")
    out = _like(a) if out is None else out
    parallel.launch(
        K.combine_poses,
        a.shape,
        [a, b, wp.array(m, dtype=float, device=a.device), out],
        device=a.device,
        cost_ns=POSE_NS,
    )
    return out


def additive(base, layer, ref, weight, out=None):
    """``base + w (layer - ref)``: the course's body turn ``walk + f (look_right - default)``."""
    _check(base, layer)
    _check(base, ref)
    out = _like(base) if out is None else out
    parallel.launch(
        K.additive_pose,
        base.shape,
        [base, layer, ref, _weights(weight, base.shape[0], base.device), out],
        device=base.device,
        cost_ns=POSE_NS,
    )
    return out


_SIDES = [
    (r"_l$", "_r"),
    (r"_r$", "_l"),
    (r"^l_", "r_"),
    (r"^r_", "l_"),
    (r"left", "right"),
    (r"right", "left"),
    (r"Left", "Right"),
    (r"Right", "Left"),
]


def _other_side(name: str) -> str | None:
    for pat, rep in _SIDES:
        if re.search(pat, name):
            return re.sub(pat, rep, name, count=1)
    return None


class MirrorMap:
    """Left/right DOF correspondence and sign flips for mirroring across a plane.

    Built from joint names (``_l``/``_r``, ``l_``/``r_``, ``left``/``right``)
    or given explicitly as ``pairs`` of joint names. Mirroring across the
    plane normal to ``axis`` negates translations along it and rotations
    about the two other axes.
    """

    def __init__(self, skeleton, axis: str = "x", pairs=None):
        names = skeleton.joint_names
        index = {n: i for i, n in enumerate(names)}
        partner = list(range(len(names)))
        if pairs is None:
            for i, n in enumerate(names):
                o = _other_side(n)
                if o is not None and o in index:
                    partner[i] = index[o]
        else:
            for l, r in pairs:
                if l not in index or r not in index:
                    raise ValidationError(f"mirror pair ({l}, {r}): no such joint")
                partner[index[l]], partner[index[r]] = index[r], index[l]
        ax = "xyz".index(axis)
        src = np.zeros(skeleton.num_dofs, np.int32)
        sign = np.ones(skeleton.num_dofs)
        for k, dof in enumerate(skeleton.dofs):
            j = skeleton.dof_joint[k]
            pj = partner[j]
            same = [
                m
                for m in range(skeleton.dof_start[pj], skeleton.dof_start[pj + 1])
                if skeleton.dofs[m].name == dof.name
            ]
            if not same:
                raise ValidationError(f"mirror: joint {names[pj]} has no DOF {dof.name} to match {names[j]}.{dof.name}")
            src[k] = same[0]
            a = int(np.argmax(np.abs(dof.axis)))
            if dof.kind == "translate":
                sign[k] = -1.0 if a == ax else 1.0
            else:
                sign[k] = 1.0 if a == ax else -1.0
        self.source, self.sign, self.partner = src, sign, partner

    def apply(self, pose: wp.array, out=None) -> wp.array:
        out = _like(pose) if out is None else out
        dev = pose.device
        parallel.launch(
            K.mirror_poses,
            pose.shape,
            [
                pose,
                wp.array(self.source, dtype=wp.int32, device=dev),
                wp.array(self.sign, dtype=float, device=dev),
                out,
            ],
            device=dev,
            cost_ns=POSE_NS,
        )
        return out


def mirror(pose, mirror_map: MirrorMap, out=None):
    """The pose mirrored left/right (applying it twice is the identity)."""
    return mirror_map.apply(pose, out)


class CrossDissolve:
    """Blend from pose ``a`` to pose ``b`` over ``duration`` s, linear or smoothstep.

    ``weight(t)`` is 0 at ``start`` and 1 at ``start + duration``;
    :meth:`apply` blends per instance with each instance's own elapsed time.
    ``rotation="quaternion"`` (with ``skeleton``) blends each joint's rotation
    along the shortest arc (:func:`warpanim.anim.rotation_blend.slerp`)
    rather than its DOF values.
    """

    def __init__(self, duration: float, curve: str = "smoothstep", rotation: str = "dof", skeleton=None):
        if not duration > 0:
            raise ValidationError(f"duration: must be > 0, got {duration}")
        if curve not in ("linear", "smoothstep"):
            raise ValidationError(f"curve: linear or smoothstep, got {curve!r}")
        if rotation not in ("dof", "quaternion"):
            raise ValidationError(f"rotation: 'dof' or 'quaternion', got {rotation!r}")
        if rotation == "quaternion" and skeleton is None:
            raise ValidationError("rotation='quaternion' needs the skeleton (CrossDissolve(..., skeleton=...))")
        self.duration, self.curve, self.rotation, self.skeleton = float(duration), curve, rotation, skeleton

    def weight(self, elapsed) -> np.ndarray:
        u = np.clip(np.asarray(elapsed, dtype=np.float64) / self.duration, 0.0, 1.0)
        return u if self.curve == "linear" else u * u * (3.0 - 2.0 * u)

    def apply(self, a, b, elapsed, wrap=None, out=None):
        if self.rotation == "quaternion":
            n = a.shape[0]
            w = np.broadcast_to(self.weight(elapsed), (n,))
            return slerp(self.skeleton, a, b, w, out=out)
        return lerp(a, b, self.weight(elapsed), wrap=wrap, out=out)
