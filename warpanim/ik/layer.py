"""IK as a pose layer after the clip and the blends (the course's
``channels -> player -> pose -> blend ops -> pose -> rig``, with IK as one more
pose operation before the rig).

:class:`IKLayer` takes the animated pose ``[N, D]``, solves its goals starting
from it, and blends the solved DOFs back in by a weight (per character or one
for all): ``pose' = lerp(pose, IK(pose), weight)``, shortest arc for rotations
(:func:`warpanim.anim.blend.lerp`). Only the chain's DOFs change.

:class:`FootPlant` turns an animation's own feet into planting targets: a foot
below ``contact_height`` is held where it touched down until it lifts, so a
played walk whose feet slide (a walk cycle on a root that moves faster or slower
than the clip's stride, or a retimed clip) keeps its stance feet still.
:func:`look_at_goal` aims a head axis at a point.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..anim.blend import lerp, rotation_mask
from ..errors import ValidationError
from .goals import Goal
from .solve import REASONS, IKSolver


def look_at_goal(joint, forward=(0.0, 0.0, 1.0), weight: float = 1.0) -> Goal:
    """A goal turning ``joint``'s local ``forward`` axis toward the target point (a look-at)."""
    return Goal(joint, aim=tuple(forward), rotation_weight=weight)


class IKLayer:
    """A pose operation: solve ``goals`` from the incoming pose and blend by ``weight``.

    Args:
        skeleton: the skeleton the poses drive.
        goals: :class:`Goal` s (joint names mean position goals).
        method: any :data:`~warpanim.ik.solve.METHODS` name.
        weight: the default blend weight in [0, 1] (0 leaves the pose, 1 takes the IK).
        locked: DOFs the IK leaves to the animation (e.g. the root while feet plant).
        options: the :class:`IKSolver` settings (``max_iterations``, ``tolerance`` ...).
    """

    def __init__(self, skeleton, goals, method: str = "dls", weight: float = 1.0, locked=(), **options):
        if method == "dls":
            options.setdefault("adaptive", True)  # per-frame corrections are small: converge fast
        self.skeleton = skeleton
        self.solver = IKSolver(skeleton, goals, method, locked=locked, **options)
        self.weight = self._check_weight(weight)
        self.wrap = rotation_mask(skeleton)
        self.device = skeleton.device
        self._solved: wp.array | None = None
        self.last: dict = {}

    @staticmethod
    def _check_weight(w):
        a = np.asarray(w, dtype=np.float64)
        if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > 1):
            raise ValidationError(f"IKLayer weight: must be in [0, 1], got {w}")
        return w

    def apply(self, pose: wp.array, targets, orientations=None, weight=None, out: wp.array | None = None) -> wp.array:
        """The layered pose ``[N, D]`` (device) for the animated ``pose [N, D]`` (device array).

        ``targets``: ``[N, 3]`` (one goal) or ``[N, goals, 3]`` world metres (numpy, checked);
        ``weight``: overrides the layer's, scalar or ``[N]``; ``out``: where to write (a new
        array by default). The solve's report is in
        :attr:`last` (``iterations``, ``error``, ``reason`` as numpy on request, see :meth:`report`).
        """
        sk = self.skeleton
        if not isinstance(pose, wp.array) or pose.ndim != 2 or pose.shape[1] != sk.num_dofs:
            raise ValidationError(
                f"IKLayer pose: expected a ({'N'}, {sk.num_dofs}) Warp array, got {getattr(pose, 'shape', type(pose))}"
            )
        n = pose.shape[0]
        w = self.weight if weight is None else self._check_weight(weight)
        if np.ndim(w) and np.shape(w) != (n,):
            raise ValidationError(f"IKLayer weight: scalar or ({n},), got shape {np.shape(w)}")
        if self._solved is None or self._solved.shape != pose.shape:
            self._solved = wp.empty(pose.shape, dtype=float, device=self.device)
        wp.copy(self._solved, pose)
        t_pos, t_rot = self.solver._targets(n, targets, orientations)
        self.last = self.solver.solve_device(self._solved, t_pos, t_rot)
        return lerp(pose, self._solved, w, wrap=self.wrap, out=out)

    @property
    def solved(self) -> wp.array:
        """The full-weight IK pose of the last :meth:`apply` (device)."""
        return self._solved

    def report(self) -> dict:
        """The last solve's ``iterations``, ``error`` (m) and ``reason`` per character (numpy)."""
        b = self.last
        return dict(
            iterations=b["iterations"].numpy(),
            error=b["error"].numpy(),
            reason=np.array(REASONS)[b["reason"].numpy()],
        )


class FootPlant:
    """Planting targets for feet from the animated pose: a foot whose world height is
    below ``contact_height`` (m; scalar or per foot) is held at its touch-down point until it rises above it.

    ``update(world_feet [N, F, 3])`` returns the targets ``[N, F, 3]``: held points for
    planted feet, the animated position for swinging ones (so the IK leaves those be).
    Vectorised over characters and feet; the held points are :attr:`anchor`, the
    contact flags :attr:`planted` (numpy ``[N, F]``).
    """

    def __init__(self, count: int, feet: int, contact_height, up: int = 1):
        h = np.asarray(contact_height, dtype=np.float64)
        if not np.all(np.isfinite(h)) or h.shape not in ((), (feet,)):
            raise ValidationError(
                f"FootPlant contact_height: a finite scalar or [{feet}] per foot, got {contact_height}"
            )
        self.contact_height = h
        self.up = int(up)
        self.anchor = np.zeros((count, feet, 3))
        self.planted = np.zeros((count, feet), dtype=bool)

    def update(self, feet: np.ndarray) -> np.ndarray:
        feet = np.asarray(feet, dtype=np.float64)
        if feet.shape != self.anchor.shape:
            raise ValidationError(f"FootPlant: feet of shape {self.anchor.shape} expected, got {feet.shape}")
        down = feet[..., self.up] <= self.contact_height
        touch = down & ~self.planted
        self.anchor[touch] = feet[touch]
        self.planted = down
        return np.where(down[..., None], self.anchor, feet)
