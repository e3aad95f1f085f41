"""IK goals and the chain they move: which DOFs, which joints, which rows.

A :class:`Goal` sits on a joint of a :class:`~warpanim.rig.skeleton.Skeleton`:
a point fixed in the joint's frame (``offset``, m) that should reach a world
position, optionally with the joint's world orientation (``orientation=True``)
or one of its local axes pointing at the target (``aim``, a look-at). Weights
trade goals off against each other: the solvers minimise
``sum_g w_g |g_g - e_g|^2 + w_rot,g |theta_g|^2`` (m^2 and rad^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels.ik import common as KC
from ..kernels.rig.skeleton import DOF_ROTATE


@dataclass
class Goal:
    """One end-effector goal.

    Args:
        joint: joint name (or index) whose frame carries the effector.
        weight: weight of the position rows (0 for an aim-only goal).
        offset: the effector point in the joint's frame (m).
        orientation: also match the joint's world orientation (targets' quaternions).
        aim: a local axis of the joint to point at the target position (a look-at);
            exclusive with ``orientation``; the position weight is then 0.
        rotation_weight: weight of the orientation or aim rows (m^2 per rad^2).
    """

    joint: str | int
    weight: float = 1.0
    offset: tuple = (0.0, 0.0, 0.0)
    orientation: bool = False
    aim: tuple | None = None
    rotation_weight: float = 1.0


def joint_index(skeleton, joint) -> int:
    """Index of ``joint`` (a unique name, an original name, or an index)."""
    if isinstance(joint, (int, np.integer)):
        if not 0 <= int(joint) < skeleton.num_joints:
            raise ValidationError(f"joint index {joint} out of range: the skeleton has {skeleton.num_joints} joints")
        return int(joint)
    for names in (skeleton.joint_names, skeleton.original_names):
        if joint in names:
            return names.index(joint)
    raise ValidationError(f"no joint named {joint!r} (joints: {', '.join(skeleton.joint_names[:12])}...)")


def ancestors(skeleton, j: int) -> list[int]:
    """``j`` and its ancestors, root first."""
    out = []
    while j >= 0:
        out.append(j)
        j = int(skeleton.parents[j])
    return out[::-1]


class Chain:
    """The device description (:class:`~warpanim.kernels.ik.common.IKChain`) of goals on a skeleton.

    Attributes:
        goals: the :class:`Goal` list; ``goal_joints`` their joint indices.
        active: skeleton DOF indices the solve may change (on the goals' ancestor paths).
        rows: residual rows (3 per goal, 3 more per orientation or aim goal).
    """

    def __init__(self, skeleton, goals, locked=(), ccd_ball_joints: bool = True):
        if not goals:
            raise ValidationError("IK: no goals")
        # a DOF listed in ``locked`` keeps its value (e.g. the root while the feet plant)
        self.skeleton = skeleton
        self.goals = list(goals)
        self.goal_joints = [joint_index(skeleton, g.joint) for g in self.goals]
        paths = [ancestors(skeleton, j) for j in self.goal_joints]
        lock = set()
        for d in locked:
            if isinstance(d, str):
                lock.add(skeleton.dof_index(d))
            elif 0 <= int(d) < skeleton.num_dofs:
                lock.add(int(d))
            else:
                raise ValidationError(f"locked: DOF index {d} out of range ({skeleton.num_dofs} DOFs)")
        self.locked = sorted(lock)

        def free(j):
            return [d for d in range(skeleton.dof_start[j], skeleton.dof_start[j + 1]) if d not in lock]

        for g, (goal, path) in enumerate(zip(self.goals, paths)):
            if not any(free(j) for j in path):
                raise ValidationError(
                    f"goal {g} on joint {skeleton.joint_names[self.goal_joints[g]]!r}: no joint on its chain "
                    "to the root has a DOF, so nothing can move it"
                )
            for what, v in (("weight", goal.weight), ("rotation_weight", goal.rotation_weight)):
                if not (np.isfinite(v) and v >= 0):
                    raise ValidationError(f"goal {g}: {what} must be finite and >= 0, got {v}")
            off = np.asarray(goal.offset, dtype=np.float64)
            if off.shape != (3,) or not np.all(np.isfinite(off)):
                raise ValidationError(f"goal {g}: offset must be a finite 3-vector, got {goal.offset}")
            if goal.aim is not None:
                aim = np.asarray(goal.aim, dtype=np.float64)
                if aim.shape != (3,) or not np.all(np.isfinite(aim)) or np.linalg.norm(aim) < 1e-9:
                    raise ValidationError(f"goal {g}: aim must be a finite non-zero 3-vector, got {goal.aim}")
                if goal.orientation:
                    raise ValidationError(f"goal {g}: give aim or orientation, not both")
        joints = sorted({j for p in paths for j in p})
        active = [d for j in joints for d in free(j)]
        self.joints = joints
        self.active = np.array(active, dtype=np.int32)
        A, G = len(active), len(self.goals)
        dof_joint = skeleton.dof_joint[self.active]
        affects = np.array([[int(dof_joint[a]) in set(p) for a in range(A)] for p in paths], dtype=np.int32)
        # CCD: children before parents, and within a joint the innermost rotation (first DOF)
        # first; a ball joint (rx, ry, rz about x, y, z, all free) turns as one step
        order, ball = [], []
        for j in sorted(joints, reverse=True):
            mine = [a for a in range(A) if dof_joint[a] == j]
            own = list(range(skeleton.dof_start[j], skeleton.dof_start[j + 1]))
            is_ball = (
                ccd_ball_joints
                and len(own) == 3
                and [int(self.active[a]) for a in mine] == own
                and all(skeleton.dof_kind[d] == DOF_ROTATE for d in own)
                and np.allclose(skeleton.dof_axis[own], np.eye(3))
            )
            if is_ball:
                order.append(mine[0])
                ball.append(1)
            else:
                order += mine
                ball += [0] * len(mine)
        rot_row = []
        r = 3 * G
        for goal in self.goals:
            if goal.orientation or goal.aim is not None:
                rot_row.append(r)
                r += 3
            else:
                rot_row.append(-1)
        self.rows = r
        self.rot_rows = np.array(rot_row, dtype=np.int32)
        aim = np.array(
            [
                np.zeros(3) if g.aim is None else np.asarray(g.aim, np.float64) / np.linalg.norm(g.aim)
                for g in self.goals
            ]
        )
        weight = np.array([0.0 if g.aim is not None else g.weight for g in self.goals])
        rot_weight = np.array([g.rotation_weight if rr >= 0 else 0.0 for g, rr in zip(self.goals, rot_row)])
        dev = skeleton.device
        self._arrays = dict(
            dofs=wp.array(self.active, dtype=wp.int32, device=dev),
            dof_joint=wp.array(dof_joint.astype(np.int32), dtype=wp.int32, device=dev),
            order=wp.array(np.array(order, np.int32), dtype=wp.int32, device=dev),
            joints=wp.array(np.array(joints, np.int32), dtype=wp.int32, device=dev),
            goal_joint=wp.array(np.array(self.goal_joints, np.int32), dtype=wp.int32, device=dev),
            goal_offset=wp.array(np.array([g.offset for g in self.goals], np.float64), dtype=wp.vec3, device=dev),
            goal_aim=wp.array(aim, dtype=wp.vec3, device=dev),
            goal_weight=wp.array(weight, dtype=float, device=dev),
            goal_rot_weight=wp.array(rot_weight, dtype=float, device=dev),
            goal_rot_row=wp.array(self.rot_rows, dtype=wp.int32, device=dev),
            affects=wp.array(affects, dtype=wp.int32, device=dev),
            ccd_ball=wp.array(np.array(ball, np.int32), dtype=wp.int32, device=dev),
        )
        self.model = KC.IKChain()
        for k, v in self._arrays.items():
            setattr(self.model, k, v)
        self.model.rows = int(self.rows)
        self.affects = affects
        self.is_rotation = skeleton.dof_kind[self.active] == DOF_ROTATE

    @property
    def num_goals(self) -> int:
        return len(self.goals)

    @property
    def num_active(self) -> int:
        return len(self.active)
