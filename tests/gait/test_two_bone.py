"""Analytic two-bone IK against a float64 numpy FK: exact reach, pole plane, limits, bad input."""

import math

import numpy as np
import pytest

from tests.rig.reference import fk_ball_skeleton
from warpanim.errors import ValidationError
from warpanim.ik.two_bone import TwoBoneIK, two_bone
from warpanim.rig.skeleton import DOF, Joint, Skeleton, ball_dofs, free_dofs

L1, L2 = 0.5, 0.4


def leg(l1=L1, l2=L2, knee_lo=-2.9):
    """root (free) -> hip (ball) -> knee (rz in [knee_lo, 0], rx = ry = 0) -> foot (fixed)."""
    knee = [DOF("rx", 0, 0, 0), DOF("ry", 0, 0, 0), DOF("rz", -0.5, knee_lo, 0.0)]
    joints = [
        Joint("root", -1, (0, 0, 0), free_dofs()),
        Joint("hip", 0, (0.2, -0.1, 0.05), ball_dofs()),
        Joint("knee", 1, (0, -l1, 0), knee),
        Joint("foot", 2, (0, -l2, 0), []),
    ]
    return Skeleton(joints, device="cpu")


def ref_points(dofs):
    """Hip, knee and foot world positions from the float64 reference FK."""
    out = []
    for d in dofs:
        # the reference reads 3 translations + 3 rotations for the root, then 3 per joint: pad the fixed foot
        w = fk_ball_skeleton([-1, 0, 1, 2], [(0, 0, 0), (0.2, -0.1, 0.05), (0, -L1, 0), (0, -L2, 0)], np.r_[d, 0, 0, 0])
        out.append(w[1:, :3, 3])
    return np.array(out)


def random_roots(rng, n):
    d = np.zeros((n, 12))
    d[:, 0:3] = rng.uniform(-1, 1, (n, 3))
    d[:, 3:6] = rng.uniform(-0.6, 0.6, (n, 3))
    d[:, 6:9] = rng.uniform(-0.5, 0.5, (n, 3))
    d[:, 11] = -0.5
    return d


def test_reachable_targets_are_met_exactly_with_the_knee_in_the_pole_plane():
    rng = np.random.default_rng(1)
    sk = leg()
    n = 400
    dofs = random_roots(rng, n)
    hip = ref_points(dofs)[:, 0]
    phi = rng.uniform(-2.8, -0.05, n)
    dist = np.sqrt(L1**2 + L2**2 + 2 * L1 * L2 * np.cos(phi))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    targets = hip + dist[:, None] * u
    poles = hip + rng.normal(size=(n, 3))
    r = two_bone(sk, dofs, [("hip", "knee", "foot")], targets[:, None], poles[:, None])
    p = ref_points(r.dofs)
    err = np.linalg.norm(p[:, 2] - targets, axis=1)
    assert err.max() < 2e-5, err.max()
    assert np.allclose(r.error[:, 0], err, atol=2e-5)
    assert r.reached.all()
    # the knee angle is the law of cosines' interior angle
    assert np.allclose(r.dofs[:, 11], phi, atol=2e-4)
    # hip, knee, target and pole are coplanar, the knee on the pole's side of the hip-target line
    t_hat = u
    k_perp = (p[:, 1] - hip) - np.sum((p[:, 1] - hip) * t_hat, 1)[:, None] * t_hat
    p_perp = (poles - hip) - np.sum((poles - hip) * t_hat, 1)[:, None] * t_hat
    cosang = np.sum(k_perp * p_perp, 1) / np.linalg.norm(k_perp, axis=1) / np.linalg.norm(p_perp, axis=1)
    assert cosang.min() > 1 - 1e-4
    # DOF limits hold
    assert np.all(r.dofs[:, 11] <= 0) and np.all(r.dofs[:, 9:11] == 0)


def test_full_extension_is_exact_and_straightens_the_knee():
    rng = np.random.default_rng(2)
    sk = leg()
    dofs = random_roots(rng, 50)
    hip = ref_points(dofs)[:, 0]
    u = rng.normal(size=(50, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    targets = hip + (L1 + L2) * u
    r = two_bone(sk, dofs, [("hip", "knee")], targets[:, None])
    p = ref_points(r.dofs)
    assert np.linalg.norm(p[:, 2] - targets, axis=1).max() < 2e-5
    assert np.abs(r.dofs[:, 11]).max() < 5e-3  # acos near 1 is ill-conditioned: the angle, not the reach
    assert r.reached.all()


def test_zero_distance_with_equal_bones_folds_the_foot_onto_the_hip():
    sk = Skeleton(
        [
            Joint("root", -1, (0, 0, 0), free_dofs()),
            Joint("hip", 0, (0.2, -0.1, 0.05), ball_dofs()),
            Joint("knee", 1, (0, -0.45, 0), [DOF("rx", 0, 0, 0), DOF("ry", 0, 0, 0), DOF("rz", -0.5, -math.pi, 0)]),
            Joint("foot", 2, (0, -0.45, 0), []),
        ],
        device="cpu",
    )
    dofs = np.zeros((1, 12))
    dofs[0, 11] = -0.5
    hip = sk.joint_positions(dofs)[0, 1]
    r = two_bone(sk, dofs, [("hip", "knee", "foot")], hip[None, None])
    foot = sk.joint_positions(r.dofs)[0, 3]
    assert np.linalg.norm(foot - hip) < 2e-5
    assert abs(r.dofs[0, 11] + math.pi) < 1e-3
    assert np.all(np.isfinite(r.dofs))


def test_unreachable_target_stretches_the_leg_toward_it_without_nan():
    sk = leg()
    dofs = np.zeros((1, 12))
    dofs[0, 11] = -0.5
    hip = sk.joint_positions(dofs)[0, 1]
    target = hip + np.array([3.0, -1.0, 2.0])
    r = two_bone(sk, dofs, [("hip", "knee", "foot")], target[None, None])
    foot = ref_points(r.dofs)[0, 2]
    d = target - hip
    assert not r.reached[0, 0]
    assert np.all(np.isfinite(r.dofs))
    assert abs(np.linalg.norm(foot - hip) - (L1 + L2)) < 2e-5
    assert np.dot(foot - hip, d) / (L1 + L2) / np.linalg.norm(d) > 1 - 1e-6
    assert abs(r.error[0, 0] - (np.linalg.norm(d) - L1 - L2)) < 1e-4


def test_many_characters_and_legs_in_one_solve():
    rng = np.random.default_rng(3)
    joints = [Joint("root", -1, (0, 0, 0), free_dofs())]
    for s in (-1, 1):
        joints.append(Joint(f"hip{s}", 0, (0.2 * s, 0, 0), ball_dofs()))
        joints.append(Joint(f"knee{s}", len(joints) - 1, (0, -L1, 0), [DOF("rz", -0.5, -2.9, 0)]))
        joints.append(Joint(f"foot{s}", len(joints) - 1, (0, -L2, 0), []))
    sk = Skeleton(joints, device="cpu")
    ik = TwoBoneIK(sk, [("hip-1", "knee-1"), ("hip1", "knee1")])
    n = 64
    dofs = np.zeros((n, sk.num_dofs))
    dofs[:, :3] = rng.uniform(-1, 1, (n, 3))
    hips = sk.joint_positions(dofs)[:, [1, 4]]
    targets = hips + np.array([0.1, -0.7, 0.2])
    r = ik.solve(dofs, targets)
    feet = sk.joint_positions(r.dofs)[:, [3, 6]]
    assert np.abs(feet - targets).max() < 2e-5


def test_bad_input_is_refused():
    sk = leg()
    dofs = np.zeros((2, 12))
    good = np.zeros((2, 1, 3))
    with pytest.raises(ValidationError, match=r"targets\[1, 0\]: not finite"):
        two_bone(sk, dofs, [("hip", "knee")], np.array([[[0, 0, 0]], [[np.nan, 0, 0]]]))
    with pytest.raises(ValidationError, match="poles"):
        two_bone(sk, dofs, [("hip", "knee")], good, np.full((2, 1, 3), np.inf))
    with pytest.raises(ValidationError, match="expected shape"):
        two_bone(sk, dofs, [("hip", "knee")], np.zeros((2, 2, 3)))
    with pytest.raises(ValidationError, match="not a child"):
        two_bone(sk, dofs, [("root", "knee")], good)
    with pytest.raises(ValidationError, match="ball joint"):
        two_bone(sk, dofs, [("root", "hip")], good)
    with pytest.raises(ValidationError, match="no joint named"):
        two_bone(sk, dofs, [("hip", "shin")], good)
    fixed = Skeleton(
        [
            Joint("root", -1, (0, 0, 0), free_dofs()),
            Joint("hip", 0, (0, 0, 0), ball_dofs()),
            Joint("knee", 1, (0, -1, 0), []),
            Joint("foot", 2, (0, -1, 0), []),
        ],
        device="cpu",
    )
    with pytest.raises(ValidationError, match="a goal needs a DOF"):
        two_bone(fixed, np.zeros((1, 9)), [("hip", "knee")], np.zeros((1, 1, 3)))
