"""Pose blending in rotation space: slerp, weighted layers with joint masks, additive layers.

The DOF blends of :mod:`warpanim.anim.blend` average Euler angles, which goes
wrong when poses are far apart: two different Euler triples can be one
orientation (``(0, 0, 0)`` and ``(pi, pi, pi)`` for ``R = Rz Ry Rx``) and their
average is not. Here each joint's local rotation is a unit quaternion built
from its rotation DOFs as FK builds it, blended on the sphere and written
back as that joint's DOFs (:mod:`warpanim.kernels.anim.quat_blend`, one
launch over characters x joints): the result is what UsdSkel, ozz-animation
and Mecanim blend, expressed in the skeleton's own DOF layout (any Euler
order, hinge joints, limits respected). Translations blend linearly.

:func:`blend_poses` follows ozz-animation's ``BlendingJob``
(``ozz/animation/runtime/blending_job.h``): layer weights times per-joint
weights, normalised; the rest pose fills in where they sum to less than
``threshold`` (entirely where they sum to zero); additive layers apply on top
of the normalised result as rotation deltas ``q_ref^-1 q_layer`` scaled
toward the identity by their weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import parallel
from ..errors import ValidationError
from ..kernels.anim import quat_blend as K

SLERP_NS = 120.0  # per (character, joint) on one core (ns), a few quaternion products and atan2s


def rotation_layout(skeleton) -> K.RotationLayout:
    """The per-joint rotation layout of ``skeleton`` on its device (cached on the skeleton)."""
    cache = skeleton.__dict__.setdefault("_rotation_layout", {})
    key = str(skeleton.device)
    if key in cache:
        return cache[key]
    J = skeleton.num_joints
    mode = np.zeros(J, np.int32)
    rot_dof = np.full((J, 3), -1, np.int32)
    rot_axis = np.zeros((J, 3), np.int32)
    units = {(1.0, 0.0, 0.0): 0, (0.0, 1.0, 0.0): 1, (0.0, 0.0, 1.0): 2}
    for j in range(J):
        rots = [d for d in range(skeleton.dof_start[j], skeleton.dof_start[j + 1]) if skeleton.dofs[d].kind == "rotate"]
        if not rots:
            continue
        if len(rots) == 1:
            mode[j], rot_dof[j, 0] = K.MODE_SINGLE, rots[0]
            continue
        axes = [units.get(tuple(skeleton.dofs[d].axis)) for d in rots]
        if len(rots) <= 3 and None not in axes and len(set(axes)) == len(axes):
            if len(axes) == 2:
                axes.append(3 - axes[0] - axes[1])
            mode[j] = K.MODE_EULER
            rot_dof[j, : len(rots)] = rots
            rot_axis[j] = axes
        else:
            mode[j] = K.MODE_FALLBACK
    lay = K.RotationLayout()
    dev = skeleton.device
    lay.mode = wp.array(mode, dtype=wp.int32, device=dev)
    lay.rot_dof = wp.array(rot_dof, dtype=wp.vec3i, device=dev)
    lay.rot_axis = wp.array(rot_axis, dtype=wp.vec3i, device=dev)
    cache[key] = lay
    return lay


def _poses(skeleton, x, name: str) -> tuple[wp.array, bool]:
    """``x`` as a checked ``[N, D]`` float32 array on the skeleton's device; whether it was numpy."""
    is_np = not isinstance(x, wp.array)
    try:
        arr = skeleton.as_dof_array(x)
    except ValidationError as e:
        raise ValidationError(f"{name}: {e}") from None
    return arr, is_np


def _per_instance(t, n: int, name: str, device) -> wp.array:
    if isinstance(t, wp.array):
        if t.shape != (n,):
            raise ValidationError(f"{name}: expected shape ({n},), got {t.shape}")
        return t
    v = np.asarray(t, dtype=np.float64)
    if v.ndim > 1 or (v.ndim == 1 and v.shape[0] not in (1, n)):
        raise ValidationError(f"{name}: expected a scalar or shape ({n},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValidationError(f"{name}: not finite")
    return wp.array(np.broadcast_to(v, (n,)).copy(), dtype=float, device=device)


def slerp(skeleton, a, b, t, out=None):
    """Blend poses ``a`` to ``b`` (``[N, D]`` DOF values) by ``t`` (scalar or ``[N]``), joint by joint.

    Each joint's local rotation follows the shortest arc between the two
    orientations (``t = 0`` gives ``a``'s, ``t = 1`` ``b``'s, constant angular
    speed in between); translations are linear. Returns ``[N, D]`` DOF values
    (radians, metres): a numpy array for numpy inputs, else a Warp array
    (``out`` when given). The DOF values of the result may differ from both
    inputs' by multiples of 2 pi or by the other Euler branch; the orientation
    and FK are what is blended (see :mod:`warpanim.kernels.anim.quat_blend`).
    """
    wa, np_a = _poses(skeleton, a, "a")
    wb, _ = _poses(skeleton, b, "b")
    if wa.shape != wb.shape:
        raise ValidationError(f"slerp: poses have shapes {wa.shape} and {wb.shape}")
    n = wa.shape[0]
    wt = _per_instance(t, n, "t", skeleton.device)
    res = out if out is not None else wp.empty(wa.shape, dtype=float, device=skeleton.device)
    if res.shape != wa.shape:
        raise ValidationError(f"slerp: out has shape {res.shape}, expected {wa.shape}")
    parallel.launch(
        K.slerp_poses,
        (n, skeleton.num_joints),
        [skeleton.model, rotation_layout(skeleton), wa, wb, wt, res],
        device=skeleton.device,
        cost_ns=SLERP_NS,
    )
    return res.numpy().astype(np.float64) if np_a and out is None else res


@dataclass
class BlendLayer:
    """One input of :func:`blend_poses`.

    ``pose``: ``[N, D]`` DOF values. ``weight``: scalar or ``[N]`` (normal layers:
    negative counts as 0; additive layers: negative subtracts the delta).
    ``joint_weights``: ``[J]`` per-joint weights in ``[0, 1]`` (a mask; default all 1).
    ``reference``: additive layers only, the pose the delta is taken from
    (``[N, D]`` or ``[D]``; default the skeleton's rest pose).
    """

    pose: object
    weight: object = 1.0
    joint_weights: object = None
    reference: object = None


def _stack(skeleton, layers, n, kind: str, additive: bool):
    J, D, dev = skeleton.num_joints, skeleton.num_dofs, skeleton.device
    poses, refs, weights, jw = [], [], [], []
    for i, layer in enumerate(layers):
        if not isinstance(layer, BlendLayer):
            raise ValidationError(f"{kind}[{i}]: a BlendLayer, got {type(layer).__name__}")
        p = np.asarray(layer.pose.numpy() if isinstance(layer.pose, wp.array) else layer.pose, dtype=np.float64)
        p = p[None] if p.ndim == 1 else p
        if p.shape != (n, D) or not np.all(np.isfinite(p)):
            raise ValidationError(f"{kind}[{i}].pose: expected finite values of shape ({n}, {D}), got {p.shape}")
        poses.append(p)
        w = np.asarray(layer.weight, dtype=np.float64)
        if w.ndim > 1 or (w.ndim == 1 and w.shape[0] not in (1, n)) or not np.all(np.isfinite(w)):
            raise ValidationError(f"{kind}[{i}].weight: a finite scalar or shape ({n},), got {w.shape}")
        weights.append(np.broadcast_to(w, (n,)))
        m = np.ones(J) if layer.joint_weights is None else np.asarray(layer.joint_weights, dtype=np.float64)
        if m.shape != (J,) or not np.all(np.isfinite(m)):
            raise ValidationError(f"{kind}[{i}].joint_weights: expected {J} finite values, got shape {m.shape}")
        jw.append(m)
        if additive:
            r = skeleton.pose_dofs() if layer.reference is None else layer.reference
            r = np.asarray(r.numpy() if isinstance(r, wp.array) else r, dtype=np.float64)
            r = np.broadcast_to(r, (n, D)) if r.shape in ((D,), (1, D)) else r
            if r.shape != (n, D) or not np.all(np.isfinite(r)):
                raise ValidationError(f"{kind}[{i}].reference: expected shape ({n}, {D}) or ({D},), got {r.shape}")
            refs.append(r)
    if not poses:  # Warp needs non-empty arrays; the kernel skips these
        poses, weights, jw, refs = [np.zeros((n, D))], [np.zeros(n)], [np.zeros(J)], [np.zeros((n, D))]
    arr = lambda x: wp.array(np.ascontiguousarray(np.stack(x)), dtype=float, device=dev)  # noqa: E731
    return arr(poses), arr(weights), arr(jw), (arr(refs) if additive else None)


def blend_poses(skeleton, layers, additive=(), rest=None, threshold: float = 0.1, out=None):
    """ozz-animation's ``BlendingJob`` on DOF poses: weighted layers, joint masks, additive layers.

    ``layers`` and ``additive`` are :class:`BlendLayer` lists over the same N
    characters. Per joint, each normal layer contributes with weight
    ``max(weight, 0) * max(joint_weights[j], 0)``; rotations average as
    quaternions (nlerp, each flipped into the running sum's hemisphere),
    translations as values, normalised by the total weight. Where the total is
    below ``threshold`` the rest pose (``rest``, default the skeleton's
    ``pose_dofs()``) adds weight ``threshold - total``, so a joint no layer
    covers takes the rest pose. Additive layers then multiply each joint's
    rotation by ``nlerp(1, q_ref^-1 q_layer, w)`` (on the joint's side, as
    ozz >= 0.14 does) and add ``w (t_layer - t_ref)`` to translations.
    Returns ``[N, D]`` DOF values (numpy, or ``out`` when given).
    """
    if not threshold > 0:
        raise ValidationError(f"threshold: must be > 0, got {threshold}")
    layers, additive = list(layers), list(additive)
    if not layers and not additive:
        raise ValidationError("blend_poses: no layers")
    first = (layers or additive)[0].pose
    n = int(np.shape(first)[0]) if np.ndim(first) == 2 else 1
    D, dev = skeleton.num_dofs, skeleton.device
    poses, weights, jw, _ = _stack(skeleton, layers, n, "layers", False)
    ap, aw, ajw, ar = _stack(skeleton, additive, n, "additive", True)
    r = skeleton.pose_dofs() if rest is None else np.asarray(rest, dtype=np.float64)
    if r.shape != (D,) or not np.all(np.isfinite(r)):
        raise ValidationError(f"rest: expected {D} finite values, got shape {r.shape}")
    res = out if out is not None else wp.empty((n, D), dtype=float, device=dev)
    parallel.launch(
        K.blend_layers,
        (n, skeleton.num_joints),
        [
            skeleton.model,
            rotation_layout(skeleton),
            poses,
            weights,
            jw,
            wp.array(r, dtype=float, device=dev),
            float(threshold),
            ap,
            ar,
            aw,
            ajw,
            len(additive),
            res,
        ],
        device=dev,
        cost_ns=SLERP_NS * (1 + len(layers) + len(additive)),
    )
    return res if out is not None else res.numpy().astype(np.float64)
