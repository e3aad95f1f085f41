"""Analytic two-bone IK: hip (ball joint) and knee (hinge) reach a target, bent toward a pole.

The law of cosines gives the knee angle that makes the hip-to-end distance
equal to the hip-to-target distance; the hip then swings the end onto the
target and twists about the hip-target line until the knee lies in the plane
of the target and the pole point (CSE169 review, "Inverse kinematics"; the
kernel is :mod:`warpanim.kernels.ik.two_bone`). It is exact: a reachable target
is met to float32 round-off, including full extension and, for equal bone
lengths, a target on the hip itself. An unreachable target stretches (or
folds) the leg as far as it goes, pointing at the target, and reports it.

Positions are world metres; angles radians. One thread per (instance, chain):
``N`` characters with ``C`` legs each are one launch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels.ik import two_bone as K
from ..kernels.rig import skeleton as SK


@dataclass
class TwoBoneResult:
    """``dofs [N, D]`` solved; ``error [N, C]`` end-to-target distance (m); ``reached [N, C]`` bool."""

    dofs: np.ndarray
    error: np.ndarray
    reached: np.ndarray


def _joint_index(skeleton, name) -> int:
    if isinstance(name, (int, np.integer)):
        if not 0 <= int(name) < skeleton.num_joints:
            raise ValidationError(f"joint index {name} outside [0, {skeleton.num_joints})")
        return int(name)
    for names in (skeleton.joint_names, skeleton.original_names):
        if name in names:
            return names.index(name)
    raise ValidationError(f"no joint named {name!r}")


class TwoBoneIK:
    """Two-bone chains of one skeleton, checked once; :meth:`solve` runs them batched.

    Args:
        skeleton: the :class:`~warpanim.rig.skeleton.Skeleton`.
        chains: ``[(hip, knee), ...]`` or ``[(hip, knee, end_joint), ...]`` (names or indices).
            The hip must be a ball joint (exactly rx, ry, rz); the knee a child of the
            hip with at least one rotational DOF. The end is ``end_joint``'s offset, an
            entry of ``end_offsets``, or the offset of the knee's first child.
        end_offsets: ``[C, 3]`` end points in the knee's frame (m), overriding the above.
        knee_dofs: per chain, the name of the knee DOF solved (``"rz"``); default the
            knee's rotational DOF with the widest limits.
    """

    def __init__(self, skeleton, chains, end_offsets=None, knee_dofs=None):
        sk = skeleton
        if not chains:
            raise ValidationError("TwoBoneIK: no chains")
        self.skeleton = sk
        self.device = sk.device
        hips, knees, kdofs, ends = [], [], [], []
        for c, chain in enumerate(chains):
            if len(chain) not in (2, 3):
                raise ValidationError(f"chains[{c}]: expected (hip, knee) or (hip, knee, end), got {chain!r}")
            h, k = _joint_index(sk, chain[0]), _joint_index(sk, chain[1])
            if sk.parents[k] != h:
                raise ValidationError(f"chains[{c}]: {sk.joint_names[k]} is not a child of {sk.joint_names[h]}")
            hs, he = sk.dof_start[h], sk.dof_start[h + 1]
            names = [d.name for d in sk.dofs[hs:he]]
            axes_ok = he - hs == 3 and np.allclose(sk.dof_axis[hs:he], np.eye(3))
            if names != ["rx", "ry", "rz"] or not axes_ok or np.any(sk.dof_kind[hs:he] != SK.DOF_ROTATE):
                raise ValidationError(
                    f"chains[{c}]: hip {sk.joint_names[h]} must be a ball joint (rx, ry, rz), has {names}"
                )
            ks, ke = sk.dof_start[k], sk.dof_start[k + 1]
            rot = [d for d in range(ks, ke) if sk.dof_kind[d] == SK.DOF_ROTATE]
            if len(rot) != ke - ks or not rot:
                raise ValidationError(
                    f"chains[{c}]: knee {sk.joint_names[k]} needs rotational DOFs only (it has {ke - ks} DOFs, "
                    f"{len(rot)} rotational); a goal needs a DOF to move"
                )
            if knee_dofs is not None and knee_dofs[c] is not None:
                kd = sk.dof_index(f"{sk.joint_names[k]}.{knee_dofs[c]}")
                if kd not in rot:
                    raise ValidationError(f"chains[{c}]: {sk.dof_names[kd]} is not a rotation of the knee")
            else:
                kd = max(rot, key=lambda d: (sk.dof_max[d] - sk.dof_min[d], -d))
            if end_offsets is not None:
                e = np.asarray(end_offsets, dtype=np.float64).reshape(len(chains), 3)[c]
            elif len(chain) == 3:
                j = _joint_index(sk, chain[2])
                if sk.parents[j] != k:
                    raise ValidationError(f"chains[{c}]: end {sk.joint_names[j]} is not a child of the knee")
                e = sk.offsets[j]
            else:
                kids = np.flatnonzero(sk.parents == k)
                if not kids.size:
                    raise ValidationError(
                        f"chains[{c}]: knee {sk.joint_names[k]} has no child; give end_offsets for its end point"
                    )
                e = sk.offsets[kids[0]]
            if not np.all(np.isfinite(e)) or np.linalg.norm(e) < 1e-9:
                raise ValidationError(f"chains[{c}]: end point {e} must be finite and away from the knee")
            hips.append(h)
            knees.append(k)
            kdofs.append(kd)
            ends.append(e)
        # a chain's hip must not sit below another chain's hip or knee (threads would race)
        moved = set(hips) | set(knees)
        for c, h in enumerate(hips):
            p = sk.parents[h]
            while p >= 0:
                if p in moved:
                    raise ValidationError(f"chains[{c}]: hip {sk.joint_names[h]} hangs below another chain's joint")
                p = sk.parents[p]
        if len(set(hips)) != len(hips):
            raise ValidationError("TwoBoneIK: two chains share a hip")
        self.hips, self.knees, self.knee_dofs = np.array(hips), np.array(knees), np.array(kdofs)
        self.end_offsets = np.array(ends, dtype=np.float64)
        self.upper = np.linalg.norm(sk.offsets[self.knees], axis=1)
        self.lower = np.linalg.norm(self.end_offsets, axis=1)
        dev = self.device
        self._d = dict(
            hip=wp.array(self.hips, dtype=wp.int32, device=dev),
            knee=wp.array(self.knees, dtype=wp.int32, device=dev),
            knee_dof=wp.array(self.knee_dofs, dtype=wp.int32, device=dev),
            end=wp.array(self.end_offsets, dtype=wp.vec3, device=dev),
        )

    @property
    def num_chains(self) -> int:
        return len(self.hips)

    def _points(self, name, a, n) -> wp.array:
        if isinstance(a, wp.array):
            if a.shape != (n, self.num_chains):
                raise ValidationError(f"{name}: expected a ({n}, {self.num_chains}) vec3 array, got {a.shape}")
            return a
        x = np.asarray(a, dtype=np.float64)
        if x.ndim == 2:
            x = x[None]
        if x.shape != (n, self.num_chains, 3):
            raise ValidationError(f"{name}: expected shape ({n}, {self.num_chains}, 3), got {np.shape(a)}")
        bad = ~np.isfinite(x)
        if bad.any():
            i, c, _ = np.argwhere(bad)[0]
            raise ValidationError(f"{name}[{i}, {c}]: not finite")
        return wp.array(x, dtype=wp.vec3, device=self.device)

    def solve_device(self, dofs: wp.array, targets: wp.array, poles=None, out=None, error=None, reach=None):
        """Device path: ``out [N, D]`` (may be ``dofs`` itself) gets the solved DOFs; no checks, one launch
        (plus a copy when ``out`` is a separate array). Returns ``(out, error [N, C], reach [N, C])``."""
        n = dofs.shape[0]
        if out is None:
            out = wp.clone(dofs)
        elif out is not dofs:
            wp.copy(out, dofs)
        shape = (n, self.num_chains)
        if error is None:
            error = wp.empty(shape, dtype=float, device=self.device)
        if reach is None:
            reach = wp.empty(shape, dtype=wp.int32, device=self.device)
        d = self._d
        wp.launch(
            K.two_bone_solve,
            shape,
            inputs=[
                self.skeleton.model,
                dofs,
                d["hip"],
                d["knee"],
                d["knee_dof"],
                d["end"],
                targets,
                targets if poles is None else poles,
                0 if poles is None else 1,
            ],
            outputs=[out, error, reach],
            device=self.device,
        )
        return out, error, reach

    def solve(self, dofs, targets, poles=None) -> TwoBoneResult:
        """Solve every chain of every instance: ``dofs [N, D]``, ``targets [N, C, 3]`` world points,
        ``poles [N, C, 3]`` world points the knees bend toward (None: the smallest hip turn)."""
        d = self.skeleton.as_dof_array(dofs)
        n = d.shape[0]
        t = self._points("targets", targets, n)
        p = None if poles is None else self._points("poles", poles, n)
        out, err, reach = self.solve_device(d, t, p)
        return TwoBoneResult(out.numpy().astype(np.float64), err.numpy().astype(np.float64), reach.numpy() != 0)


def two_bone(skeleton, dofs, chains, targets, poles=None, end_offsets=None, knee_dofs=None) -> TwoBoneResult:
    """Analytic two-bone IK in one call (see :class:`TwoBoneIK`): returns a :class:`TwoBoneResult`."""
    return TwoBoneIK(skeleton, chains, end_offsets=end_offsets, knee_dofs=knee_dofs).solve(dofs, targets, poles)
