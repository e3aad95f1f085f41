"""Ball joints with per-axis rotation limits between rigid bodies, solved as rows in
the same Gauss-Seidel iterations as the contacts (:class:`warpanim.sim.rigid.contact.ContactSolver`).

A joint keeps the child's anchor on the parent's anchor (three point rows solved
as one block with the inverse of the course's ``K(r_p, r_c)``) and, per axis of
the parent's joint frame, keeps the component of the relative rotation vector
``theta = log(F_p^-1 F_c)`` (``F = q_body * frame``) inside ``[lower, upper]``
(radians; the course's ``rotxlimit/rotylimit/rotzlimit``). The rotation-vector
components equal the Euler angles for a rotation about one axis and agree with
them to first order otherwise; that is the approximation.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...errors import ValidationError


class BallJoints:
    """Arrays over joints (J of them).

    Args:
        parent: int[J] parent body, ``-1`` = the world (then ``anchor_parent`` and
            ``frame_parent`` are in world coordinates).
        child: int[J] child body (never the parent itself, never -1).
        anchor_parent, anchor_child: (J, 3) anchor in each body's frame (m, about the centre of mass).
        frame_parent, frame_child: (J, 4) joint frames (xyzw quaternions) in each body's frame;
            default identity.
        lower, upper: (J, 3) rotation limits (rad) per axis of the parent's joint frame;
            default unlimited (+-pi: bounds within 1e-3 of +-pi are no limit).
        friction: (J,) Coulomb joint friction torque (N m): the relative angular velocity
            is stopped by an angular impulse of at most ``friction * dt`` per step, so a
            limb whose gravity torque is below it stays put; default 0.
    """

    def __init__(
        self,
        parent,
        child,
        anchor_parent,
        anchor_child,
        frame_parent=None,
        frame_child=None,
        lower=None,
        upper=None,
        friction=None,
    ):
        p = np.asarray(parent)
        c = np.asarray(child)
        if p.ndim != 1 or c.shape != p.shape:
            raise ValidationError(f"BallJoints: parent and child must be 1-D of one length, got {p.shape}, {c.shape}")
        if not (np.issubdtype(p.dtype, np.integer) or p.size == 0) or not (
            np.issubdtype(c.dtype, np.integer) or c.size == 0
        ):
            raise ValidationError("BallJoints: parent and child must be integer body indices")
        n = self.count = p.shape[0]
        self.parent = p.astype(np.int32)
        self.child = c.astype(np.int32)
        self.anchor_parent = self._rows("anchor_parent", anchor_parent, n, 3, None)
        self.anchor_child = self._rows("anchor_child", anchor_child, n, 3, None)
        ident = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        self.frame_parent = self._quats("frame_parent", frame_parent, n, ident)
        self.frame_child = self._quats("frame_child", frame_child, n, ident)
        self.lower = self._rows("lower", lower, n, 3, np.full((n, 3), -np.pi))
        self.upper = self._rows("upper", upper, n, 3, np.full((n, 3), np.pi))
        f = np.zeros(n) if friction is None else np.asarray(friction, dtype=np.float64)
        if f.ndim == 0:
            f = np.full(n, float(f))
        if f.shape != (n,) or not np.all(np.isfinite(f)) or np.any(f < 0):
            raise ValidationError(f"BallJoints: friction must be {n} finite values >= 0 (N m), got {f!r}")
        self.friction = f
        bad = np.flatnonzero(self.lower > self.upper)
        if bad.size:
            raise ValidationError(f"BallJoints: joint {bad[0] // 3} has lower > upper on axis {bad[0] % 3}")
        same = np.flatnonzero(self.parent == self.child)
        if same.size:
            raise ValidationError(f"BallJoints: joint {same[0]} joins body {self.child[same[0]]} to itself")
        if np.any(self.child < 0):
            raise ValidationError(f"BallJoints: joint {int(np.argmax(self.child < 0))} has no child body (-1)")
        if np.any(self.parent < -1):
            raise ValidationError(f"BallJoints: joint {int(np.argmax(self.parent < -1))} has parent < -1")

    @staticmethod
    def _rows(name, value, n, k, default) -> np.ndarray:
        if value is None:
            if default is None:
                raise ValidationError(f"BallJoints: {name} is required")
            return np.asarray(default, np.float64)
        a = np.asarray(value, dtype=np.float64)
        if a.shape == (k,):
            a = np.tile(a, (n, 1))
        if a.shape != (n, k):
            raise ValidationError(f"BallJoints: {name} must have shape ({n}, {k}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValidationError(f"BallJoints: {name} has NaN or infinite values")
        return a

    @classmethod
    def _quats(cls, name, value, n, default) -> np.ndarray:
        q = cls._rows(name, value, n, 4, default)
        ln = np.linalg.norm(q, axis=1)
        if np.any(ln < 1e-9):
            raise ValidationError(f"BallJoints: {name} row {int(np.argmin(ln))} is a zero quaternion")
        return q / ln[:, None]

    def check(self, body_count: int) -> None:
        """Refuse indices outside ``[0, body_count)`` (parents may be -1)."""
        hi = max(int(self.parent.max(initial=-1)), int(self.child.max(initial=-1)))
        if hi >= body_count:
            raise ValidationError(f"BallJoints: body index {hi} out of range for {body_count} bodies")

    def is_forest(self) -> bool:
        """Whether bodies and joints form a forest (no loop: every joint joins two
        different trees, and a body is anchored to the world at most once), so the
        joints' point rows are independent and ``J M^-1 J^T`` is positive definite."""
        n = int(max(self.parent.max(initial=-1), self.child.max(initial=-1))) + 2
        root = list(range(n))  # union-find; node n-1 is the world

        def find(a):
            while root[a] != a:
                root[a] = root[root[a]]
                a = root[a]
            return a

        for p, c in zip(self.parent.tolist(), self.child.tolist(), strict=True):
            a, b = find(c), find(p if p >= 0 else n - 1)
            if a == b:
                return False
            root[a] = b
        return True

    def excluded_pairs(self, body_count: int) -> np.ndarray:
        """Sorted int64 keys ``min * N + max`` of jointed body pairs (they do not collide)."""
        m = self.parent >= 0
        a = np.minimum(self.parent[m], self.child[m]).astype(np.int64)
        b = np.maximum(self.parent[m], self.child[m]).astype(np.int64)
        return np.unique(a * body_count + b)

    def to_device(self, device) -> dict:
        f = np.float32
        return {
            "parent": wp.array(self.parent, dtype=wp.int32, device=device),
            "child": wp.array(self.child, dtype=wp.int32, device=device),
            "anchor_p": wp.array(self.anchor_parent.astype(f), dtype=wp.vec3, device=device),
            "anchor_c": wp.array(self.anchor_child.astype(f), dtype=wp.vec3, device=device),
            "frame_p": wp.array(self.frame_parent.astype(f), dtype=wp.quat, device=device),
            "frame_c": wp.array(self.frame_child.astype(f), dtype=wp.quat, device=device),
            "lower": wp.array(self.lower.astype(f), dtype=wp.vec3, device=device),
            "upper": wp.array(self.upper.astype(f), dtype=wp.vec3, device=device),
            "friction": wp.array(self.friction.astype(f), dtype=float, device=device),
        }
