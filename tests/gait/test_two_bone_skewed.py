"""Analytic two-bone IK on a leg whose knee axis is not perpendicular to its bones: the
law of cosines' ``p = (u.a)(a.v)`` term (zero for a perpendicular knee) matters."""

import numpy as np

from tests.ik.reference import fk
from warpanim.ik.two_bone import two_bone
from warpanim.rig.skeleton import DOF, Joint, Skeleton, ball_dofs, free_dofs

KNEE_OFFSET = np.array([0.0, -0.5, 0.12])  # along the knee axis (z) too: u.a != 0
FOOT_OFFSET = np.array([0.03, -0.4, 0.15])  # a.v != 0


def skewed_leg():
    knee = [DOF("rx", 0, 0, 0), DOF("ry", 0, 0, 0), DOF("rz", -0.5, -2.9, 0.0)]
    joints = [
        Joint("root", -1, (0, 0, 0), free_dofs()),
        Joint("hip", 0, (0.2, -0.1, 0.05), ball_dofs()),
        Joint("knee", 1, tuple(KNEE_OFFSET), knee),
        Joint("foot", 2, tuple(FOOT_OFFSET), []),
    ]
    return Skeleton(joints, device="cpu")


def _dist(phi):
    c, s = np.cos(phi), np.sin(phi)
    v = np.array([c * FOOT_OFFSET[0] - s * FOOT_OFFSET[1], s * FOOT_OFFSET[0] + c * FOOT_OFFSET[1], FOOT_OFFSET[2]])
    return np.linalg.norm(KNEE_OFFSET + v)


def test_a_skewed_knee_reaches_targets_exactly_by_float64_fk():
    rng = np.random.default_rng(3)
    sk = skewed_leg()
    foot = sk.joint_names.index("foot")
    n = 200
    dofs = np.zeros((n, sk.num_dofs))
    dofs[:, 0:3] = rng.uniform(-1, 1, (n, 3))
    dofs[:, 3:6] = rng.uniform(-0.6, 0.6, (n, 3))
    dofs[:, 11] = -0.5
    hip = np.array([fk(sk, d)[1, :3, 3] for d in dofs])
    phi = rng.uniform(-2.6, -0.3, n)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    targets = hip + np.array([_dist(p) for p in phi])[:, None] * u
    poles = hip + rng.normal(size=(n, 3))
    r = two_bone(sk, dofs, [("hip", "knee", "foot")], targets[:, None], poles[:, None])
    got = np.array([fk(sk, d)[foot, :3, 3] for d in r.dofs])
    err = np.linalg.norm(got - targets, axis=1)
    # measured 8.4e-7 m; A = u.v + p (the sign of the p term) misses by centimetres
    assert err.max() < 2.5e-6, err.max()
