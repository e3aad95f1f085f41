"""Skeletons: joints with DOFs and limits, and batched forward kinematics.

Joints are stored parent-before-child. Each DOF is a rotation about, or a
translation along, an axis of the joint's parent-side frame; a joint's
rotations apply in DOF order and its translations after them:
``L = T(offset + sum t_k a_k) * R_m ... R_1`` and ``W = W_parent * L``
(CSE169 review, "Skeletons"; the ball joint is rx, ry, rz so
``L = T(offset) Rz Ry Rx``). Angles in radians, lengths in metres,
column-vector matrices.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .. import parallel
from ..device import active_tape, resolve_device
from ..errors import GradientError, ValidationError
from ..kernels.rig import skeleton as K

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

# FK cost per joint of one character on one core of the build machine (ns), measured on 10k
# wasps (23 joints): the generic kernel ~45 ns, the skeleton-specialised one ~30 ns.
FK_JOINT_NS = 45.0
FK_FIXED_JOINT_NS = 30.0
# The specialised FK kernel (kernels.skeleton.fk_kernel_for) compiles in a few seconds once per
# skeleton layout (then Warp's disk cache has it); it is used on the CPU for batches of at least
# this many joint transforms and skeletons of at most FIXED_MAX_JOINTS joints (its code is unrolled).
FIXED_MIN_TRANSFORMS = 20_000
FIXED_MAX_JOINTS = 64


@dataclass
class DOF:
    """One degree of freedom: ``rx ry rz`` (rotations), ``tx ty tz`` (translations),
    or any name with an explicit ``axis`` and ``kind`` (``"rotate"``/``"translate"``).

    ``value`` is the default (the file's pose), clamped into ``[min, max]``.
    """

    name: str
    value: float = 0.0
    min: float = -math.inf
    max: float = math.inf
    axis: tuple | None = None
    kind: str | None = None

    def __post_init__(self):
        if self.kind is None:
            if len(self.name) == 2 and self.name[0] in "rt" and self.name[1] in _AXES:
                self.kind = "rotate" if self.name[0] == "r" else "translate"
            else:
                raise ValidationError(f"DOF {self.name!r}: give kind='rotate' or 'translate' and an axis")
        if self.kind not in ("rotate", "translate"):
            raise ValidationError(f"DOF {self.name!r}: kind must be 'rotate' or 'translate', got {self.kind!r}")
        if self.axis is None:
            if self.name[-1] not in _AXES:
                raise ValidationError(f"DOF {self.name!r}: needs an axis")
            self.axis = _AXES[self.name[-1]]
        a = np.asarray(self.axis, dtype=np.float64)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-12:
            raise ValidationError(f"DOF {self.name!r}: axis {self.axis} is not a finite non-zero 3-vector")
        self.axis = tuple(float(c) for c in a / np.linalg.norm(a))
        if math.isnan(self.min) or math.isnan(self.max) or self.min > self.max:
            raise ValidationError(f"DOF {self.name!r}: limits [{self.min}, {self.max}] are not ordered")
        self.value = float(min(max(self.value, self.min), self.max))


def _dof_code(d: DOF) -> int:
    """The FK kernel's code for a DOF (:data:`warpanim.kernels.rig.skeleton.ROT_X` ...)."""
    base = K.ROT_X if d.kind == "rotate" else K.SLIDE_X
    for k, unit in enumerate(_AXES.values()):
        if d.axis == unit:
            return base + k
    return base + 3


def ball_dofs(pose=(0.0, 0.0, 0.0), limits=None) -> list[DOF]:
    """The course's ball joint: rx, ry, rz applied X first."""
    limits = limits or [(-math.inf, math.inf)] * 3
    return [DOF(n, pose[i], *limits[i]) for i, n in enumerate(("rx", "ry", "rz"))]


def hinge_dof(axis, value=0.0, lo=-math.inf, hi=math.inf, name="angle") -> list[DOF]:
    """A single-axis hinge about ``axis``."""
    return [DOF(name, value, lo, hi, axis=axis, kind="rotate")]


def free_dofs(pose=(0.0,) * 6) -> list[DOF]:
    """A free root: tx, ty, tz then rx, ry, rz (``L = T(offset + t) Rz Ry Rx``)."""
    return [DOF(n, pose[i]) for i, n in enumerate(("tx", "ty", "tz", "rx", "ry", "rz"))]


@dataclass
class Joint:
    """A joint: ``parent`` index (-1 for a root), ``offset`` (m, in the parent's frame),
    its DOFs, and the course's display box ``(boxmin, boxmax)``."""

    name: str | None
    parent: int
    offset: tuple
    dofs: list = field(default_factory=list)
    box: tuple = ((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1))


def _usd_safe(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return s if s and not s[0].isdigit() else f"_{s}"


def unique_names(names) -> list[str]:
    """Unique, USD-safe names: unnamed joints become ``joint<i>``, repeats get ``_2``, ``_3``...

    Unique across the whole skeleton (Blender names bones by the last path
    component only).
    """
    out, seen = [], set()
    for i, n in enumerate(names):
        base = _usd_safe(n) if n else f"joint{i}"
        cand, k = base, 2
        while cand in seen:
            cand = f"{base}_{k}"
            k += 1
        seen.add(cand)
        out.append(cand)
    return out


class Skeleton:
    """A joint hierarchy with batched forward kinematics on a Warp device.

    Attributes:
        joint_names: unique names (as written to USD); ``original_names`` keeps the file's.
        parents: int32 ``[J]``, -1 for roots, every parent before its child.
        num_dofs: length of a DOF vector; ``dof_names`` like ``"knee_l.rx"``.
        fixed_fk: whether large CPU batches may run the FK kernel specialised to this
            skeleton (:meth:`fixed_kernel`; default True; same bits as the generic kernel).
    """

    def __init__(self, joints: list[Joint], device=None, source: str | None = None):
        if not joints:
            raise ValidationError("Skeleton: no joints")
        self.joints = list(joints)
        self.source = source
        self.device = resolve_device(device)
        J = len(joints)
        parents = np.array([j.parent for j in joints], dtype=np.int32)
        for i, p in enumerate(parents):
            if not -1 <= p < i:
                raise ValidationError(
                    f"joints[{i}]: parent {p} must be -1 or an earlier joint (parents before children)"
                )
        offsets = np.array([j.offset for j in joints], dtype=np.float64).reshape(J, 3)
        if not np.all(np.isfinite(offsets)):
            i = int(np.flatnonzero(~np.isfinite(offsets).all(1))[0])
            raise ValidationError(f"joints[{i}].offset: not finite")
        self.parents = parents
        self.offsets = offsets
        self.original_names = [j.name for j in joints]
        self.joint_names = unique_names(self.original_names)
        self.boxes = np.array([j.box for j in joints], dtype=np.float64).reshape(J, 2, 3)
        dofs = [d for j in joints for d in j.dofs]
        self.dofs = dofs
        self.dof_start = np.concatenate([[0], np.cumsum([len(j.dofs) for j in joints])]).astype(np.int32)
        self.dof_joint = np.repeat(np.arange(J), np.diff(self.dof_start)).astype(np.int32)
        self.dof_names = [f"{self.joint_names[self.dof_joint[k]]}.{d.name}" for k, d in enumerate(dofs)]
        self.dof_kind = np.array(
            [K.DOF_ROTATE if d.kind == "rotate" else K.DOF_TRANSLATE for d in dofs], dtype=np.int32
        )
        self.dof_axis = np.array([d.axis for d in dofs], dtype=np.float64).reshape(-1, 3)
        self.dof_min = np.array([d.min for d in dofs], dtype=np.float64)
        self.dof_max = np.array([d.max for d in dofs], dtype=np.float64)
        self.dof_default = np.array([d.value for d in dofs], dtype=np.float64)
        self.dof_code = np.array([_dof_code(d) for d in dofs], dtype=np.int32)
        dev = self.device
        self._d = dict(
            parent=wp.array(parents, dtype=wp.int32, device=dev),
            offset=wp.array(offsets, dtype=wp.vec3, device=dev),
            dof_start=wp.array(self.dof_start, dtype=wp.int32, device=dev),
            dof_kind=wp.array(self.dof_kind if dofs else np.zeros(1, np.int32), dtype=wp.int32, device=dev),
            dof_axis=wp.array(self.dof_axis if dofs else np.zeros((1, 3)), dtype=wp.vec3, device=dev),
            dof_min=wp.array(np.maximum(self.dof_min, -3e38) if dofs else np.zeros(1), dtype=float, device=dev),
            dof_max=wp.array(np.minimum(self.dof_max, 3e38) if dofs else np.zeros(1), dtype=float, device=dev),
            dof_code=wp.array(self.dof_code if dofs else np.zeros(1, np.int32), dtype=wp.int32, device=dev),
        )
        self.model = K.SkeletonModel()
        for k, v in self._d.items():
            setattr(self.model, k, v)
        self.fixed_fk = True  # large CPU batches may use the specialised FK kernel
        self._fixed = None

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def num_dofs(self) -> int:
        return len(self.dofs)

    def pose_dofs(self) -> np.ndarray:
        """The default DOF values (a ``.skel`` file's ``pose``), ``[num_dofs]``, clamped."""
        return self.dof_default.copy()

    def dof_index(self, name: str) -> int:
        """Index of the DOF called ``"joint.dof"`` (e.g. ``"knee_l.rx"``)."""
        try:
            return self.dof_names.index(name)
        except ValueError:
            raise ValidationError(f"no DOF named {name!r}") from None

    def clamp(self, dofs) -> np.ndarray:
        """DOF values clamped to their limits (float64 numpy)."""
        return np.clip(np.asarray(dofs, dtype=np.float64), self.dof_min, self.dof_max)

    # -- device FK ---------------------------------------------------------------
    def as_dof_array(self, dofs) -> wp.array:
        """``dofs`` as a ``[N, num_dofs]`` float32 Warp array on this device (checked)."""
        if isinstance(dofs, wp.array):
            if dofs.ndim != 2 or dofs.shape[1] != self.num_dofs:
                raise ValidationError(f"dofs: expected shape (N, {self.num_dofs}), got {dofs.shape}")
            return dofs if dofs.device == self.device else dofs.to(self.device)
        a = np.asarray(dofs, dtype=np.float64)
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != self.num_dofs:
            raise ValidationError(f"dofs: expected shape (N, {self.num_dofs}), got {np.shape(dofs)}")
        bad = ~np.isfinite(a)
        if bad.any():
            n, d = np.argwhere(bad)[0]
            raise ValidationError(f"dofs[{n}, {d}] ({self.dof_names[d]}): not finite")
        return wp.array(a, dtype=float, device=self.device)

    def fk_device(self, dofs: wp.array, out: wp.array | None = None, local: wp.array | None = None) -> wp.array:
        """World matrices ``[N, J]`` (``wp.mat44``) for ``dofs`` ``[N, D]``; one launch.

        The same pass writes the joint-local matrices ``L`` (``W = W_parent L``)
        into ``local`` when given (else they are not stored). On the CPU the
        characters are split over threads (:func:`warpanim.parallel.launch`);
        large batches use the kernel specialised to this skeleton
        (:meth:`fixed_kernel`), which gives the same bits as the generic one.
        """
        if dofs.requires_grad and active_tape() is not None:
            raise GradientError("fk_device: its kernel has no adjoint; under a wp.Tape use fk_tape(dofs)")
        n = dofs.shape[0]
        shape = (n, self.num_joints)
        if out is None:
            out = wp.empty(shape, dtype=wp.mat44, device=self.device)
        if out.shape != shape or (local is not None and local.shape != shape):
            raise ValidationError(
                f"fk_device: out and local must be ({n}, {self.num_joints}) mat44 arrays, got {out.shape}"
                f" and {None if local is None else local.shape}"
            )
        with_local = int(local is not None)
        if local is None:
            local = out  # never written (with_local = 0)
        J = self.num_joints
        if self.use_fixed_kernel(n):
            parallel.launch(
                self.fixed_kernel(),
                n,
                inputs=[dofs, with_local, local, out],
                device=self.device,
                cost_ns=FK_FIXED_JOINT_NS * J,
            )
        else:
            parallel.launch(
                K.forward_kinematics,
                n,
                inputs=[dofs, self.model, with_local, local, out],
                device=self.device,
                cost_ns=FK_JOINT_NS * J,
            )
        return out

    def fk_tape(self, dofs: wp.array) -> tuple[wp.array, wp.array]:
        """``(world, local)`` ``[N, J]`` mat44 for ``dofs`` ``[N, >= D]`` (the first D columns are
        read) in fresh arrays with gradients, by the differentiable kernel
        (:func:`warpanim.kernels.rig.grad.fk_kernel`; one plain launch), so a ``wp.Tape``
        carries gradients back to ``dofs.grad``. Past a DOF limit the gradient is zero."""
        from ..kernels.rig import grad as KG

        n = dofs.shape[0]
        if dofs.ndim != 2 or dofs.shape[1] < self.num_dofs:
            raise ValidationError(f"fk_tape: dofs must be (N, >= {self.num_dofs}), got {dofs.shape}")
        shape = (n, self.num_joints)
        world = wp.empty(shape, dtype=wp.mat44, device=self.device, requires_grad=True)
        local = wp.empty(shape, dtype=wp.mat44, device=self.device, requires_grad=True)
        max_dofs = max(1, int(np.diff(self.dof_start).max()))
        wp.launch(KG.fk_kernel(max_dofs), n, inputs=[dofs, self.model], outputs=[local, world], device=self.device)
        return world, local

    def use_fixed_kernel(self, n: int) -> bool:
        """Whether a batch of ``n`` characters runs the skeleton-specialised FK kernel."""
        return (
            self.device.is_cpu
            and self.fixed_fk
            and self.num_joints <= FIXED_MAX_JOINTS
            and n * self.num_joints >= FIXED_MIN_TRANSFORMS
        )

    def fixed_kernel(self):
        """This skeleton's specialised FK kernel (:func:`warpanim.kernels.rig.skeleton.fk_kernel_for`)."""
        if self._fixed is not None:
            return self._fixed
        f32 = lambda a: np.asarray(a, dtype=np.float32).astype(np.float64).tolist()  # noqa: E731
        self._fixed = K.fk_kernel_for(
            self.parents.tolist(),
            self.dof_start.tolist(),
            self.dof_code.tolist(),
            f32(self.dof_axis),
            f32(np.maximum(self.dof_min, -3e38)),
            f32(np.minimum(self.dof_max, 3e38)),
            f32(self.offsets),
        )
        return self._fixed

    def fk(self, dofs) -> np.ndarray:
        """World matrices as numpy ``[N, J, 4, 4]`` (column vectors) for ``dofs`` ``[N, D]``."""
        return self.fk_device(self.as_dof_array(dofs)).numpy()

    def fk_local(self, dofs) -> np.ndarray:
        """Joint-local matrices ``L`` as numpy ``[N, J, 4, 4]`` (``W = W_parent L``) for ``dofs`` ``[N, D]``."""
        d = self.as_dof_array(dofs)
        local = wp.empty((d.shape[0], self.num_joints), dtype=wp.mat44, device=self.device)
        self.fk_device(d, local=local)
        return local.numpy()

    def joint_positions(self, dofs) -> np.ndarray:
        """World positions of the joints, ``[N, J, 3]`` (m)."""
        return self.fk(dofs)[..., :3, 3]

    def bounds(self, dofs) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(lo[N, 3], hi[N, 3])`` of every joint's posed box corners."""
        w = self.fk(dofs).astype(np.float64)
        lo, hi = self.boxes[:, 0], self.boxes[:, 1]
        corners = np.stack([np.where([(c >> k) & 1 for k in range(3)], hi, lo) for c in range(8)], axis=1)  # [J, 8, 3]
        p = np.einsum("njab,jcb->njca", w[..., :3, :3], corners) + w[..., None, :3, 3]
        p = p.reshape(w.shape[0], -1, 3)
        return p.min(1), p.max(1)
