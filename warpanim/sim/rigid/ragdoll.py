"""Ragdolls from course skeletons: :func:`ragdoll_from_skel` builds one box body per
joint from the ``.skel``'s ``boxmin``/``boxmax`` (or boxes fitted to a skin), ball
joints at the offsets with the DOF limits as joint limits, and a
:class:`~warpanim.sim.rigid.contact.ContactSolver` that solves joints and contacts together;
:class:`Ragdoll` hands a character over from animation (pose and finite-difference
velocities) and gives the skeleton's joint matrices back from the bodies, so a skin
follows the bodies through the skeleton.

Frames: joint ``j``'s world matrix ``W_j`` (column vectors, as
:meth:`~warpanim.rig.skeleton.Skeleton.fk` gives it) carries its box, whose centre
``c_j = (boxmin + boxmax) / 2`` is in the joint's frame. The body frame is the box's:
``body_q = rot(W_j)``, ``body_x = W_j c_j`` (a box's principal axes are its own), so
``W_j = [R(body_q) | body_x - R c_j]``. A ball joint's relative rotation
``F_p^-1 F_c`` is then the joint's local rotation ``Rz Ry Rx`` of the course.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.rigid import bodies as K
from ...validate import as_float_array, check_scalar
from .bodies import RigidBodyBuilder, RigidBodySolver, VelocityStage, matrix_to_quat, quat_to_matrix
from .joints import BallJoints

__all__ = ["JointDamping", "Ragdoll", "fit_boxes_to_skin", "ragdoll_from_skel", "rotation_vector"]

AXES = np.eye(3)


def rotation_vector(R) -> np.ndarray:
    """Rotation vectors (axis * angle, rad, angle in [0, pi]) of rotation matrices ``[..., 3, 3]``."""
    R = np.asarray(R, dtype=np.float64)
    flat = R.reshape(-1, 3, 3)
    q = matrix_to_quat(flat)  # w >= 0
    s = np.linalg.norm(q[:, :3], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 3])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)  # small angles: 2 v
    return (q[:, :3] * scale[:, None]).reshape(R.shape[:-2] + (3,))


def fit_boxes_to_skin(skin, lo_pct: float = 2.0, hi_pct: float = 98.0, min_vertices: int = 8) -> np.ndarray:
    """Boxes ``[J, 2, 3]`` (boxmin, boxmax in each joint's frame, m) around the skin
    vertices that each joint influences most (their ``lo_pct``..``hi_pct`` percentiles at
    the bind pose); joints with fewer than ``min_vertices`` keep the skeleton's box."""
    sk = skin.skeleton
    boxes = sk.boxes.copy()
    dominant = skin.joint_indices[np.arange(len(skin.rest_points)), np.argmax(skin.joint_weights, axis=1)]
    for j in range(sk.num_joints):
        sel = np.flatnonzero(dominant == j)
        if len(sel) < min_vertices:
            continue
        p = skin.rest_points[sel] @ skin.bind_inverse[j, :3, :3].T + skin.bind_inverse[j, :3, 3]
        boxes[j, 0] = np.percentile(p, lo_pct, axis=0)
        boxes[j, 1] = np.percentile(p, hi_pct, axis=0)
    return boxes


def _joint_limits(skeleton, j: int, local_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis limits (rad) of joint ``j`` from its rotation DOFs about x, y, z: missing
    axes are locked (0, 0); infinite limits become +-pi; widened to hold the rotation
    vector of the build pose (the solver's limit coordinate, equal to the Euler angles
    to first order), so the start pose is never outside its own limits."""
    lo, hi = np.zeros(3), np.zeros(3)
    for k in range(skeleton.dof_start[j], skeleton.dof_start[j + 1]):
        d = skeleton.dofs[k]
        if d.kind != "rotate":
            continue
        ax = np.flatnonzero(np.abs(np.abs(AXES @ np.asarray(d.axis)) - 1.0) < 1e-9)
        if ax.size != 1:
            raise ValidationError(
                f"joint {skeleton.joint_names[j]}: DOF {d.name} about {d.axis} is not about x, y or z"
            )
        a = int(ax[0])
        lo[a] = max(d.min, -np.pi)
        hi[a] = min(d.max, np.pi)
    theta = rotation_vector(local_rot)
    return np.minimum(lo, theta), np.maximum(hi, theta)


class JointDamping(VelocityStage):
    """Joint friction as a velocity stage: each step every joint's relative angular
    velocity decays by ``exp(-rate dt)`` (``rate`` in 1/s), through equal and opposite
    angular impulses on parent and child (angular momentum is kept; unconditionally
    stable). Without it a limb dangling off a ledge swings on like a frictionless
    pendulum and the ragdoll never comes to rest."""

    kernel = K.joint_angular_damping

    def __init__(self, joints: BallJoints, rate: float = 4.0):
        self.joints = joints
        self.rate = check_scalar("rate", rate, nonnegative=True)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        self.joints.check(model.body_count)
        d = model.device
        self._p = wp.array(self.joints.parent, dtype=wp.int32, device=d)
        self._c = wp.array(self.joints.child, dtype=wp.int32, device=d)

    def solve(self, model, state, dt: float) -> None:
        if self.joints.count == 0 or self.rate == 0.0:
            return
        f = 1.0 - math.exp(-self.rate * dt)
        wp.launch(self.kernel, 1, inputs=[self._p, self._c, state.body_q, model.body_inv_inertia, f, state.body_w],
                  device=model.device)  # fmt: skip


class Ragdoll:
    """A skeleton's bodies and joints (see :func:`ragdoll_from_skel`).

    Attributes: ``system`` (the :class:`~warpanim.sim.rigid.bodies.RigidBodySystem`, bodies
    0..J-1 are the joints, then any scenery), ``joints`` (:class:`BallJoints`),
    ``solver`` (the ContactSolver stage), ``box_center [J,3]`` and ``half_extents [J,3]``
    (joint frames, m), ``skeleton``.
    """

    def __init__(self, skeleton, system, joints, solver, box_center, half_extents):
        self.skeleton, self.system, self.joints, self.solver = skeleton, system, joints, solver
        self.box_center, self.half_extents = box_center, half_extents
        self.num_joints = skeleton.num_joints

    # -- poses ---------------------------------------------------------------------------
    def body_poses(self, world) -> tuple[np.ndarray, np.ndarray]:
        """Body ``(x [J,3], q [J,4])`` for joint world matrices ``world [J,4,4]``."""
        W = np.asarray(world, dtype=np.float64).reshape(self.num_joints, 4, 4)
        R = W[:, :3, :3]
        x = np.einsum("jab,jb->ja", R, self.box_center) + W[:, :3, 3]
        q = matrix_to_quat(_orthonormal(R))
        return x, q

    def joint_world(self, x=None, q=None) -> np.ndarray:
        """Joint world matrices ``[J,4,4]`` from body poses (default: the current state)."""
        J = self.num_joints
        if x is None:
            x = self.system.positions()[:J]
            q = self.system.orientations()[:J]
        R = quat_to_matrix(q)
        W = np.tile(np.eye(4), (J, 1, 1))
        W[:, :3, :3] = R
        W[:, :3, 3] = x - np.einsum("jab,jb->ja", R, self.box_center)
        return W

    def joint_local(self, world=None, rigid: bool = True) -> np.ndarray:
        """Joint-local matrices ``L [J,4,4]`` (``W = W_parent L``) from the bodies: the
        skeleton's own form, for FK, skinning and UsdSkel. With ``rigid`` each non-root
        translation is the joint's offset (the skeleton does not stretch where the
        joint solver leaves millimetres of anchor drift)."""
        W = self.joint_world() if world is None else np.asarray(world, dtype=np.float64)
        par = self.skeleton.parents
        L = W.copy()
        kids = np.flatnonzero(par >= 0)
        L[kids] = np.linalg.inv(W[par[kids]]) @ W[kids]
        if rigid:
            L[kids, :3, 3] = self.skeleton.offsets[kids]
            L[kids, :3, :3] = _orthonormal(L[kids, :3, :3])
        return L

    def world_from_local(self, local) -> np.ndarray:
        """FK of joint-local matrices: ``W_j = W_parent L_j`` (parents come first)."""
        L = np.asarray(local, dtype=np.float64)
        W = L.copy()
        for j, p in enumerate(self.skeleton.parents):
            if p >= 0:
                W[j] = W[p] @ L[j]
        return W

    def set_pose(self, world, world_before=None, world_after=None, span: float | None = None) -> None:
        """Put the bodies on the pose ``world [J,4,4]``; with ``world_before``/``world_after``
        (poses ``span`` s apart around it) give them the finite-difference velocities
        ``v = (x_after - x_before) / span``, ``w = log(R_after R_before^T) / span``
        (momenta follow: ``P = m v``, ``L = R I0 R^T w``). Host-side, between frames."""
        J = self.num_joints
        x, q = self.body_poses(world)
        v = np.zeros((J, 3))
        w = np.zeros((J, 3))
        if world_before is not None:
            span = check_scalar("span", span, positive=True)
            x0, q0 = self.body_poses(world_before)
            x1, q1 = self.body_poses(world_after)
            v = (x1 - x0) / span
            R0, R1 = quat_to_matrix(q0), quat_to_matrix(q1)
            w = rotation_vector(R1 @ np.transpose(R0, (0, 2, 1))) / span
        for name, a in (("pose", x), ("velocity", v), ("angular velocity", w)):
            if not np.all(np.isfinite(a)):
                raise ValidationError(f"Ragdoll.set_pose: {name} is not finite")
        st, m = self.system.state, self.system.model
        R = quat_to_matrix(q)
        Iw = np.einsum("jab,jb,jcb->jac", R, m.inertia_host[:J], R)
        for name, val in (("body_x", x), ("body_q", q), ("body_v", v), ("body_w", w),
                          ("body_P", m.mass_host[:J, None] * v), ("body_L", np.einsum("jab,jb->ja", Iw, w))):  # fmt: skip
            arr = getattr(st, name).numpy()
            arr[:J] = val
            getattr(st, name).assign(arr.astype(np.float32))

    def anchor_gaps(self) -> np.ndarray:
        """World distance (m) between each joint's two anchors, ``[joints]``."""
        J = self.joints
        x, R = self.system.positions(), self.system.rotations()
        pc = x[J.child] + np.einsum("jab,jb->ja", R[J.child], J.anchor_child)
        pp = np.where(
            (J.parent >= 0)[:, None],
            x[J.parent] + np.einsum("jab,jb->ja", R[J.parent], J.anchor_parent),
            J.anchor_parent,
        )
        return np.linalg.norm(pc - pp, axis=1)


def _orthonormal(R: np.ndarray) -> np.ndarray:
    """Nearest rotations (polar decomposition by SVD) of ``[K,3,3]`` matrices."""
    u, _, vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt


def ragdoll_from_skel(
    skeleton,
    dofs=None,
    placement=None,
    boxes=None,
    density: float = 1000.0,
    min_half_extent: float = 0.01,
    friction: float = 0.6,
    restitution: float = 0.0,
    scenery=(),
    planes=None,
    iterations: int = 40,
    joint_damping: float = 4.0,
    joint_friction: float = 0.03,
    device=None,
) -> Ragdoll:
    """One box body per joint of ``skeleton``, ball joints between parents and children.

    Args:
        skeleton: a :class:`~warpanim.rig.skeleton.Skeleton` (e.g. ``read_skel``).
        dofs: the pose to build at (default the file's ``pose``); sets the bodies'
            places and each joint's anchors.
        placement: 4x4 world matrix of the skeleton (column vectors).
        boxes: ``[J, 2, 3]`` boxmin/boxmax per joint (default the skeleton's, from the
            ``.skel``; :func:`fit_boxes_to_skin` fits them to a skin instead).
        density: kg/m^3 of every box; ``min_half_extent`` (m) thickens flat boxes.
        scenery: static boxes ``[(half_extents, centre[, quat]), ...]`` (stairs), added
            after the joints' bodies.
        planes: ground planes for the contact solver (default the ground y = 0).
        iterations: Gauss-Seidel sweeps of joints and contacts per step.
        joint_damping: viscous joint damping rate (1/s, :class:`JointDamping`); 0 turns it off.
        joint_friction: Coulomb joint friction as a fraction of each child box's largest
            gravity torque about its joint, ``m_c g |r_c|`` (``BallJoints(friction=)``): a
            hanging limb comes to rest within about ``asin(joint_friction)`` of plumb
            instead of swinging on; 0 turns it off.
    """
    from .contact import ContactSolver

    J = skeleton.num_joints
    d = skeleton.pose_dofs() if dofs is None else skeleton.clamp(as_float_array("dofs", dofs, (skeleton.num_dofs,)))
    P = np.eye(4) if placement is None else as_float_array("placement", placement, (4, 4))
    b = skeleton.boxes if boxes is None else as_float_array("boxes", boxes, (J, 2, 3))
    if np.any(b[:, 0] > b[:, 1]):
        j = int(np.flatnonzero((b[:, 0] > b[:, 1]).any(1))[0])
        raise ValidationError(
            f"joint {skeleton.joint_names[j]}: boxmin {b[j, 0].tolist()} exceeds boxmax {b[j, 1].tolist()}"
        )
    centre = 0.5 * (b[:, 0] + b[:, 1])
    half = np.maximum(0.5 * (b[:, 1] - b[:, 0]), min_half_extent)
    W = P @ skeleton.fk(d)[0].astype(np.float64)
    W[:, :3, :3] = _orthonormal(W[:, :3, :3])
    L = skeleton.fk_local(d)[0].astype(np.float64)
    builder = RigidBodyBuilder()
    R = W[:, :3, :3]
    xb = np.einsum("jab,jb->ja", R, centre) + W[:, :3, 3]
    for j in range(J):
        builder.add_box(half[j], density=density, x=xb[j], q=matrix_to_quat(R[j]), friction=friction,
                        restitution=restitution, name=skeleton.joint_names[j])  # fmt: skip
    for k, item in enumerate(scenery):
        h, c = item[0], item[1]
        q = item[2] if len(item) > 2 else (0.0, 0.0, 0.0, 1.0)
        builder.add_box(h, x=c, q=q, static=True, friction=friction, name=f"scenery{k}")
    kids = np.flatnonzero(skeleton.parents >= 0)
    par = skeleton.parents[kids]
    lower, upper = np.zeros((len(kids), 3)), np.zeros((len(kids), 3))
    for n, j in enumerate(kids):
        lower[n], upper[n] = _joint_limits(skeleton, int(j), L[j, :3, :3])
    # joint j's origin in its parent's body frame, and in its own (minus the box centres)
    origin_in_parent = np.einsum("nba,nb->na", W[par, :3, :3], W[kids, :3, 3] - W[par, :3, 3])
    joint_friction = check_scalar("joint_friction", joint_friction, nonnegative=True)
    mass = density * 8.0 * half[kids].prod(axis=1)
    torque = joint_friction * mass * 9.81 * np.linalg.norm(centre[kids], axis=1)
    joints = BallJoints(par, kids, origin_in_parent - centre[par], -centre[kids], lower=lower, upper=upper,
                        friction=torque)  # fmt: skip
    kw = {} if planes is None else {"planes": planes}
    # warm-started joints and contacts: the joints' point rows are solved as one exact
    # block per sweep (kernels/sim/rigid/joint_block.py), which is what keeps warm starting stable on
    # a root with many children and long anchor levers (tests/sim/rigid/test_ragdoll_warm.py)
    solver = ContactSolver(joints=joints, iterations=iterations, **kw)
    damping = JointDamping(joints, joint_damping)
    system = builder.build(solver=RigidBodySolver("split", stages=[damping, solver]), device=device)
    # bodies overlapping at the build pose (siblings at one joint, a wing on the thorax)
    # never collide: their contact would push the pose apart from the first step
    r = system.model.shape_radius.numpy()[:J]
    dist = np.linalg.norm(xb[:, None] - xb[None], axis=2)
    ii, jj = np.nonzero(np.triu(dist < (r[:, None] + r[None]) * 1.02, 1))
    n_all = system.model.body_count
    keys = np.concatenate([joints.excluded_pairs(n_all), ii.astype(np.int64) * n_all + jj])
    solver.collider.set_excluded(keys)
    rd = Ragdoll(skeleton, system, joints, solver, centre, half)
    rd.damping = damping
    return rd
