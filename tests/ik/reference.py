"""Float64 numpy references for IK tests: FK of any warpanim Skeleton (any DOF axes and
kinds), and test chains built in code."""

import math

import numpy as np

from warpanim.rig import DOF, Joint, Skeleton, ball_dofs, hinge_dof


def rotation(axis, angle):
    """Rodrigues' rotation matrix about a unit axis."""
    a = np.asarray(axis, dtype=np.float64)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def fk(skel, dofs):
    """World 4x4 matrices ``[J, 4, 4]`` for one DOF vector: ``L = T(offset + sum t a) R_m ... R_1``."""
    dofs = np.clip(np.asarray(dofs, np.float64), skel.dof_min, skel.dof_max)
    W = np.zeros((skel.num_joints, 4, 4))
    for j in range(skel.num_joints):
        t = skel.offsets[j].astype(np.float64).copy()
        R = np.eye(3)
        for d in range(skel.dof_start[j], skel.dof_start[j + 1]):
            if skel.dof_kind[d] == 0:
                R = rotation(skel.dof_axis[d], dofs[d]) @ R
            else:
                t = t + dofs[d] * skel.dof_axis[d]
        L = np.eye(4)
        L[:3, :3], L[:3, 3] = R, t
        p = skel.parents[j]
        W[j] = L if p < 0 else W[p] @ L
    return W


def positions(skel, dofs, joint):
    """World position of ``joint`` for each row of ``dofs [N, D]``."""
    return np.array([fk(skel, d)[joint, :3, 3] for d in np.atleast_2d(dofs)])


def ball_chain(links=10, length=1.0, limits=None, device="cpu"):
    """A straight chain along +Y of ``links`` ball joints (rx, ry, rz) and a DOF-less tip."""
    joints = [Joint("base", -1, (0.0, 0.0, 0.0), ball_dofs(limits=limits))]
    for i in range(1, links):
        joints.append(Joint(f"link{i}", i - 1, (0.0, length, 0.0), ball_dofs(limits=limits)))
    joints.append(Joint("tip", links - 1, (0.0, length, 0.0), []))
    return Skeleton(joints, device=device)


def mixed_arm(device="cpu"):
    """An arm mixing every DOF kind: a sliding base (tx), a yawing shoulder about a tilted
    axis, a ball elbow with limits, a hinge wrist, a telescoping forearm (translate along
    its own axis), a hand with no DOFs and a branch (a second finger) off the wrist."""
    joints = [
        Joint("base", -1, (0.0, 0.0, 0.0), [DOF("tx", 0.0, -1.0, 1.0)]),
        Joint("shoulder", 0, (0.0, 0.3, 0.0), hinge_dof((0.2, 1.0, 0.1), 0.1, name="yaw")),
        Joint("elbow", 1, (0.0, 0.5, 0.0), ball_dofs(limits=[(-1.5, 1.5), (-1.0, 1.0), (-2.0, 2.0)])),
        Joint("forearm", 2, (0.0, 0.4, 0.0), [DOF("slide", 0.05, 0.0, 0.2, axis=(0, 1, 0), kind="translate")]),
        Joint("wrist", 3, (0.0, 0.3, 0.0), hinge_dof((1.0, 0.0, 0.0), 0.0, -1.2, 1.2)),
        Joint("hand", 4, (0.0, 0.15, 0.0), []),
        Joint("thumb", 4, (0.08, 0.1, 0.0), []),
    ]
    return Skeleton(joints, device=device)
