"""Batched numerical IK on a :class:`~warpanim.rig.skeleton.Skeleton`: Jacobian
transpose, SVD pseudo-inverse, damped least squares and CCD.

One Warp thread per character runs the whole iteration loop
(:func:`warpanim.kernels.ik.solve.ik_solve`): one launch per solve for any number of
characters, on the CPU or CUDA. The equations, step control and stopping rules
are documented in :mod:`warpanim.kernels.ik.solve`.

    res = warpanim.ik.solve(skel, dofs, "hand", targets, "dls")
    res.dofs, res.iterations, res.error, res.reason
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels.ik import solve as K
from .goals import Chain, Goal

METHODS = {
    "jacobian_transpose": K.METHOD_TRANSPOSE,
    "pseudo_inverse": K.METHOD_PINV,
    "dls": K.METHOD_DLS,
    "ccd": K.METHOD_CCD,
}
REASONS = ("reached", "stuck", "max_iterations")


@dataclass
class IKResult:
    """What a solve returns (numpy, one row per character).

    ``dofs [N, num_dofs]`` (only the chain's DOFs differ from the input),
    ``iterations [N]``, ``error [N]`` (m: the largest position error over the goals),
    ``rotation_error [N]`` (rad: the largest orientation/aim error, 0 without such goals),
    ``reason [N]``: ``"reached"``, ``"stuck"`` or ``"max_iterations"``.
    """

    dofs: np.ndarray
    iterations: np.ndarray
    error: np.ndarray
    rotation_error: np.ndarray
    reason: np.ndarray

    @property
    def reached(self) -> np.ndarray:
        return self.reason == "reached"


class IKSolver:
    """A reusable solver for fixed goals on one skeleton (keeps its device buffers).

    Args:
        skeleton: the :class:`~warpanim.rig.skeleton.Skeleton`.
        goals: :class:`Goal` s (or joint names: position goals of weight 1).
        method: ``"jacobian_transpose"``, ``"pseudo_inverse"``, ``"dls"`` or ``"ccd"``.
        max_iterations: the "taking too long" stop.
        tolerance: position error (m) below which a goal is reached.
        angle_tolerance: orientation/aim error (rad) below which it is reached.
        beta: ``de = beta (g - e)``.
        max_step: the largest ``|de|`` per goal and translation change per iteration (m).
        max_angle: the largest rotation DOF change per iteration (rad; a CCD step's turn);
            default 0.5 for the Jacobian methods, 1.0 for CCD.
        damping: DLS ``lambda`` (m); default 10% of the longest goal's reach.
        adaptive: DLS only: ``lambda = min(damping, |weighted residual|)``, damped far from
            the goal and undamped at it (Yamashita & Fukushima 2001).
        threshold: pseudo-inverse: singular values below ``threshold * s_max`` are zero.
        stuck_tolerance, patience: "stuck" when the weighted squared error has not
            dropped by this fraction in ``patience`` iterations.
        locked: DOF names or indices the solve leaves alone (a root while feet plant).
        ccd_ball_joints: CCD turns a ball joint (rx, ry, rz) as one step (Kabsch), else one
            DOF at a time.
    """

    def __init__(
        self,
        skeleton,
        goals,
        method: str = "dls",
        *,
        max_iterations: int = 100,
        tolerance: float = 1e-3,
        angle_tolerance: float = 1e-2,
        beta: float = 1.0,
        max_step: float = math.inf,
        max_angle: float | None = None,
        damping: float | None = None,
        adaptive: bool = False,
        threshold: float = 1e-3,
        stuck_tolerance: float = 1e-4,
        patience: int = 10,
        locked=(),
        ccd_ball_joints: bool = True,
    ):
        if method not in METHODS:
            raise ValidationError(f"method: one of {', '.join(METHODS)}, got {method!r}")
        goals = [g if isinstance(g, Goal) else Goal(g) for g in goals]
        self.skeleton = skeleton
        self.method = method
        self.chain = Chain(skeleton, goals, locked, ccd_ball_joints)
        self.device = skeleton.device
        if max_angle is None:
            max_angle = 1.0 if method == "ccd" else 0.5
        if damping is None:
            damping = 0.1 * max(self.reach(j) for j in range(self.chain.num_goals))
        checks = dict(
            tolerance=(tolerance, False),
            angle_tolerance=(angle_tolerance, False),
            beta=(beta, False),
            max_step=(max_step, True),
            max_angle=(max_angle, True),
            damping=(damping, False),
            threshold=(threshold, False),
            stuck_tolerance=(stuck_tolerance, False),
        )
        for name, (v, inf_ok) in checks.items():
            if not (v >= 0 and (inf_ok or np.isfinite(v))):
                raise ValidationError(f"{name}: must be {'' if inf_ok else 'finite and '}>= 0, got {v}")
        if not beta > 0 or not max_step > 0 or not max_angle > 0:
            raise ValidationError("beta, max_step and max_angle must be > 0")
        if int(max_iterations) < 0 or int(patience) < 1:
            raise ValidationError(f"max_iterations >= 0 and patience >= 1, got {max_iterations} and {patience}")
        p = K.IKParams()
        p.method = METHODS[method]
        p.max_iterations = int(max_iterations)
        p.tolerance = float(tolerance)
        p.angle_tolerance = float(angle_tolerance)
        p.beta = float(beta)
        p.max_step = float(min(max_step, 3e38))
        p.max_angle = float(min(max_angle, 3e38))
        p.damping = float(damping)
        p.adaptive = int(bool(adaptive))
        p.threshold = float(threshold)
        p.stuck_tolerance = float(stuck_tolerance)
        p.patience = int(patience)
        self.params = p
        self._scratch: dict = {}

    def reach(self, g: int) -> float:
        """Length (m) of goal g's chain: bone offsets from the first joint with a DOF to the effector."""
        sk, j = self.skeleton, self.chain.goal_joints[g]
        path = []
        while j >= 0:
            path.append(j)
            j = int(sk.parents[j])
        path = path[::-1]
        first = next(i for i, j in enumerate(path) if sk.dof_start[j + 1] > sk.dof_start[j])
        length = sum(float(np.linalg.norm(sk.offsets[j])) for j in path[first + 1 :])
        return length + float(np.linalg.norm(self.chain.goals[g].offset)) or 1.0

    # -- inputs ----------------------------------------------------------------
    def _targets(self, n: int, targets, orientations):
        G = self.chain.num_goals
        t = np.asarray(targets, dtype=np.float64)
        if t.ndim == 2 and G == 1:
            t = t[:, None, :]
        if t.shape != (n, G, 3):
            raise ValidationError(
                f"targets: expected shape ({n}, 3)" * (G == 1) + f" or ({n}, {G}, 3), got {np.shape(targets)}"
            )
        bad = ~np.isfinite(t).all(-1)
        if bad.any():
            i, g = np.argwhere(bad)[0]
            raise ValidationError(f"targets[{i}, {g}]: not finite ({t[i, g].tolist()})")
        needs_rot = any(g.orientation for g in self.chain.goals)
        if orientations is None:
            if needs_rot:
                raise ValidationError("orientations: the goals ask for orientations, give [N, goals, 4] quaternions")
            q = np.zeros((n, G, 4))
            q[..., 3] = 1.0
        else:
            q = np.asarray(orientations, dtype=np.float64)
            if q.ndim == 2 and G == 1:
                q = q[:, None, :]
            if q.shape != (n, G, 4):
                raise ValidationError(
                    f"orientations: expected shape ({n}, {G}, 4) (x, y, z, w), got {np.shape(orientations)}"
                )
            norm = np.linalg.norm(q, axis=-1)
            if not np.all(np.isfinite(q)) or np.any(norm < 1e-9):
                i, g = np.argwhere(~np.isfinite(q).all(-1) | (norm < 1e-9))[0]
                raise ValidationError(f"orientations[{i}, {g}]: not a finite non-zero quaternion")
            q = q / norm[..., None]
        dev = self.device
        return wp.array(t, dtype=wp.vec3, device=dev), wp.array(q, dtype=wp.quat, device=dev)

    def _bufs(self, n: int) -> dict:
        b = self._scratch.get(n)
        if b is None:
            dev, c = self.device, self.chain
            m, A, G, J = max(c.rows, 1), max(c.num_active, 1), c.num_goals, self.skeleton.num_joints
            s = K.IKScratch()
            s.world = wp.zeros((n, J), dtype=wp.transform, device=dev)
            s.jac = wp.zeros((n, m, A), dtype=float, device=dev)
            s.mat = wp.zeros((n, m, m), dtype=float, device=dev)
            s.evec = wp.zeros(
                (n, m, m) if self.params.method in (K.METHOD_PINV, K.METHOD_DLS) else (1, 1, 1), dtype=float, device=dev
            )
            s.vec = wp.zeros((n, 4, m), dtype=float, device=dev)
            s.dphi = wp.zeros((n, A), dtype=float, device=dev)
            s.prev = wp.zeros((n, A), dtype=float, device=dev)
            s.eff_pos = wp.zeros((n, G), dtype=wp.vec3, device=dev)
            s.eff_rot = wp.zeros((n, G), dtype=wp.quat, device=dev)
            b = dict(
                scratch=s,
                iterations=wp.zeros(n, dtype=wp.int32, device=dev),
                error=wp.zeros(n, dtype=float, device=dev),
                rot_error=wp.zeros(n, dtype=float, device=dev),
                reason=wp.zeros(n, dtype=wp.int32, device=dev),
            )
            self._scratch = {n: b}
        return b

    # -- solving -----------------------------------------------------------------
    def solve_device(self, dofs: wp.array, t_pos: wp.array, t_rot: wp.array) -> dict:
        """Solve in place on the device: ``dofs [N, D]`` float32 (overwritten), targets
        ``[N, G]`` vec3 and quat arrays (already checked). Returns the device buffers
        ``iterations, error, rot_error, reason``. One launch."""
        n = dofs.shape[0]
        b = self._bufs(n)
        wp.launch(
            K.ik_solve,
            n,
            inputs=[self.skeleton.model, self.chain.model, self.params, t_pos, t_rot, dofs, b["scratch"]],
            outputs=[b["iterations"], b["error"], b["rot_error"], b["reason"]],
            device=self.device,
        )
        return b

    def solve(self, dofs, targets, orientations=None) -> IKResult:
        """Solve every character from its ``dofs [N, D]`` toward ``targets`` (``[N, 3]`` for
        one goal, else ``[N, goals, 3]``, world metres) and ``orientations`` (``[N, goals, 4]``
        unit quaternions ``(x, y, z, w)``, for orientation goals)."""
        sk = self.skeleton
        d = sk.as_dof_array(dofs)
        d = wp.clone(d)
        t_pos, t_rot = self._targets(d.shape[0], targets, orientations)
        b = self.solve_device(d, t_pos, t_rot)
        return IKResult(
            dofs=d.numpy().astype(np.float64),
            iterations=b["iterations"].numpy().astype(np.int64),
            error=b["error"].numpy().astype(np.float64),
            rotation_error=b["rot_error"].numpy().astype(np.float64),
            reason=np.array(REASONS, dtype=object)[b["reason"].numpy()].astype(str),
        )

    def jacobian(self, dofs) -> np.ndarray:
        """The weighted goal Jacobian ``[N, rows, active DOFs]`` at ``dofs [N, D]``: rows are
        3 position rows per goal, then 3 orientation rows per orientation/aim goal;
        columns follow :attr:`Chain.active`."""
        d = self.skeleton.as_dof_array(dofs)
        b = self._bufs(d.shape[0])
        wp.launch(
            K.ik_jacobian,
            d.shape[0],
            inputs=[self.skeleton.model, self.chain.model, d, b["scratch"]],
            device=self.device,
        )
        return b["scratch"].jac.numpy().astype(np.float64)


def solve(
    skeleton,
    dofs,
    joint,
    targets,
    method: str = "dls",
    max_iterations: int = 100,
    tolerance: float = 1e-3,
    orientations=None,
    **options,
) -> IKResult:
    """Move ``joint``'s origin to ``targets [N, 3]`` (world, m) from ``dofs [N, num_dofs]``.

    ``method``: ``"jacobian_transpose"``, ``"pseudo_inverse"``, ``"dls"`` or ``"ccd"``;
    ``orientations [N, 4]`` (x, y, z, w) adds an orientation goal; ``options`` go to
    :class:`IKSolver` (``damping``, ``adaptive``, ``max_angle`` ...). Returns an
    :class:`IKResult` with ``.dofs``, ``.iterations``, ``.error`` (m) and ``.reason``.
    """
    goal = Goal(joint, orientation=orientations is not None)
    solver = IKSolver(skeleton, [goal], method, max_iterations=max_iterations, tolerance=tolerance, **options)
    return solver.solve(dofs, targets, orientations)
