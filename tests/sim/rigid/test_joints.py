"""Ball joints solved with the contacts: anchors held while a chain swings, falls and
lands; rotation limits held; bad joints refused."""

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.joints import BallJoints


def rot(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (*(axis * np.sin(ang / 2)), np.cos(ang / 2))


def chain(n, L, origin, to_world, box=False, tilt=0.0):
    """n links of length L laid from ``origin`` along -x tilted down by ``tilt`` rad; each
    body's +y points back up the chain."""
    b = RigidBodyBuilder()
    q = rot((0, 0, 1), tilt - np.pi / 2)
    d = np.array([-np.cos(tilt), -np.sin(tilt), 0.0])
    for k in range(n):
        x = np.asarray(origin, float) + (k + 0.5) * L * d
        if box:
            b.add_box((0.06, L / 2 - 0.01, 0.06), x=x, q=q, friction=0.8)
        else:
            b.add_capsule(0.05, L / 2 - 0.05, x=x, q=q, friction=0.8)
    parent = [-1 if to_world else 0] + list(range(n - 1))
    start = 0 if to_world else 1
    parent = parent[start:]
    child = list(range(start, n))
    ap = [(origin if to_world else (0, -L / 2, 0))] + [(0, -L / 2, 0)] * (n - 1)
    joints = BallJoints(parent, child, ap[start:], [(0, L / 2, 0)] * len(child))
    return b, joints


def test_hanging_chain_keeps_its_joints_while_it_swings():
    b, J = chain(5, 0.4, (0, 2.5, 0), to_world=True)
    sys = b.build(device="cpu")
    sys.add_force(BodyGravity())
    cs = ContactSolver(joints=J, iterations=16)
    sys.add_constraint(cs)
    E0 = None
    worst = 0.0
    for _f in range(120):  # 2 s
        sys.advance(1 / 60, substeps=8)
        worst = max(worst, cs.joint_error(sys.state).max())
        y = sys.positions()[:, 1]
        E = sys.kinetic_energy().sum() + (sys.model.mass_host * 9.81 * y).sum()
        E0 = E if E0 is None else E0
    assert worst < 0.01  # m, every joint at every frame
    assert E < E0 + 0.05 * abs(E0)  # no energy from the joints (it may lose some)
    assert np.min(sys.positions()[:, 1]) > 2.5 - 5 * 0.4 - 0.05  # hangs no lower than its length


def test_falling_chain_lands_and_comes_to_rest_with_joints_held():
    b, J = chain(6, 0.3, (1.0, 1.8, 0), to_world=False, box=True, tilt=0.5)  # lands end first and folds
    sys = b.build(device="cpu")
    sys.add_force(BodyGravity())
    cs = ContactSolver(joints=J, iterations=16)
    sys.add_constraint(cs)
    worst = 0.0
    for _ in range(240):  # 4 s
        sys.advance(1 / 60, substeps=4)
        worst = max(worst, cs.joint_error(sys.state).max())
    assert worst < 0.015
    assert np.max(np.linalg.norm(sys.state.body_v.numpy(), axis=1)) < 0.02
    assert np.max(np.linalg.norm(sys.state.body_w.numpy(), axis=1)) < 0.1
    assert np.min(sys.positions()[:, 1]) > 0.03  # on the ground, not through it


def test_rotation_limit_holds_a_spun_pendulum():
    b = RigidBodyBuilder()
    b.add_box((0.05, 0.2, 0.05), x=(0, 1.0, 0), w=(0, 0, 6.0))
    J = BallJoints([-1], [0], [(0, 1.2, 0)], [(0, 0.2, 0)], lower=[-0.3, -0.3, -0.3], upper=[0.3, 0.3, 0.3])
    sys = b.build(device="cpu")
    sys.add_force(BodyGravity())
    cs = ContactSolver(joints=J, planes=[], iterations=16)
    sys.add_constraint(cs)
    peak = 0.0
    for _ in range(90):
        sys.advance(1 / 60, substeps=8)
        q = sys.orientations()[0]
        peak = max(peak, 2 * np.arctan2(abs(q[2]), q[3]))
    assert 0.25 < peak < 0.3 + 0.03  # reached the limit, did not pass it
    assert cs.joint_error(sys.state).max() < 0.005


def test_bad_joints_are_refused():
    with pytest.raises(ValidationError, match="joins body 1 to itself"):
        BallJoints([0, 1], [1, 1], [(0, 0, 0)] * 2, [(0, 0, 0)] * 2)
    with pytest.raises(ValidationError, match="lower > upper"):
        BallJoints([-1], [0], [(0, 0, 0)], [(0, 0, 0)], lower=[0.1, 0, 0], upper=[0, 0, 0])
    with pytest.raises(ValidationError, match="anchor_child must have shape"):
        BallJoints([-1], [0], [(0, 0, 0)], [(0, 0)])
    with pytest.raises(ValidationError, match="NaN"):
        BallJoints([-1], [0], [(0, np.nan, 0)], [(0, 0, 0)])
    b = RigidBodyBuilder()
    b.add_sphere(0.1)
    sys = b.build(device="cpu")
    with pytest.raises(ValidationError, match="out of range"):
        sys.add_constraint(ContactSolver(joints=BallJoints([-1], [3], [(0, 0, 0)], [(0, 0, 0)])))
