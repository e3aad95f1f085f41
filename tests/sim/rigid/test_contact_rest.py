"""Resting contact and joints without jitter (CPU): a box's flat side lying across another
box's edge gets a line of contacts whose feature ids follow the edges, and joint gaps are
closed by split impulses that leave no kinetic energy behind."""

import numpy as np

from warpanim.sim.rigid.bodies import RigidBodyBuilder, RigidBodySolver
from warpanim.sim.rigid.collide import Collider
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.joints import BallJoints


def _quat(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return (*(a * np.sin(angle / 2)), np.cos(angle / 2))


def _qmul(p, q):
    x1, y1, z1, w1 = p
    x2, y2, z2, w2 = q
    return (
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    )


def _leg_on_nose(roll, pitch=0.1, pen=0.004):
    """A 0.26 x 0.08 x 0.08 m leg (long axis x) pitched by ``pitch`` about z over the nose
    of a static step (the edge x = y = 0 along z, 2 m long), rolled by ``roll`` about its
    long axis, its bottom face ``pen`` m into the nose; contacts as ``{feature: (point, sep)}``."""
    b = RigidBodyBuilder()
    h = np.array([0.13, 0.04, 0.04])
    q = _qmul(_quat((0, 0, 1), -pitch), _quat((1, 0, 0), roll))
    down = np.array([np.sin(pitch), -np.cos(pitch), 0.0])  # the leg's bottom normal (roll 0)
    x = -down * (h[1] - pen)  # bottom face through the nose at depth pen
    b.add_box(h, density=300.0, x=x, q=q)
    b.add_box((0.5, 0.5, 1.0), x=(-0.5, -0.5, 0.0), static=True)
    s = b.build(device="cpu")
    col = Collider(planes=[], margin=0.02)
    col.bind(s.model)
    col.detect(s.model, s.state)
    c = col.contacts()
    return {int(f): (p, d) for f, p, d in zip(c["feature"], c["point"], c["sep"], strict=True)}


def test_a_flat_side_across_an_edge_touches_along_a_line_whatever_the_roll():
    """Rolled by +-1e-3 rad (rocking on the nose), the SAT picks the edge-edge axis; one
    closest point would jump 8 cm across the leg's width with the sign of the roll. Both
    bottom edges are contacts instead, at the two ends of the line of touch, under the same
    feature ids both ways (so warm starts stay on their edge)."""
    plus, minus = _leg_on_nose(1e-3), _leg_on_nose(-1e-3)
    for cs in (plus, minus):
        assert len(cs) == 2 and all(f >= 100000 for f in cs)  # edge-edge contacts
        z = sorted(p[2] for p, _ in cs.values())
        np.testing.assert_allclose(z, [-0.04, 0.04], atol=2e-3)  # both ends of the line
        assert all(-0.005 < d < -0.004 for _, d in cs.values())  # ~pen deep, both
    assert plus.keys() == minus.keys()
    for f in plus:  # each feature stays on its edge (the same point within 1 mm)
        assert np.linalg.norm(plus[f][0] - minus[f][0]) < 1e-3


def _pair(split, gap=0.01):
    """Two boxes joined by a ball joint in free space, the child started ``gap`` m off its anchor."""
    b = RigidBodyBuilder()
    b.add_box((0.1, 0.1, 0.1), density=500.0, x=(0.0, 1.0, 0.0))
    b.add_box((0.1, 0.1, 0.1), density=500.0, x=(0.3 + gap, 1.0, 0.0))
    J = BallJoints([0], [1], [(0.15, 0.0, 0.0)], [(-0.15, 0.0, 0.0)])
    cs = ContactSolver(joints=J, planes=[], iterations=20, joint_split=split)
    s = b.build(solver=RigidBodySolver("split", stages=[cs]), device="cpu")
    return s, cs


def test_split_impulses_close_a_joint_gap_without_adding_kinetic_energy():
    """Baumgarte through the velocities closes a gap by giving the bodies speed (kept in
    their momenta after the gap is gone); split impulses move the poses only: the gap
    closes (geometrically, by beta per step) and both bodies stay at rest."""
    speeds = {}
    for split in (True, False):
        s, cs = _pair(split)
        gaps, v = [], []
        for _ in range(60):
            s.advance(1 / 240, 1)
            gaps.append(cs.joint_error(s.state)[0])
            v.append(np.abs(np.concatenate([s.state.body_v.numpy(), s.state.body_w.numpy()])).max())
        assert gaps[-1] < 1e-5  # closed either way
        speeds[split] = max(v)
        if split:
            np.testing.assert_allclose(gaps[0], 0.01 * 0.8, rtol=1e-3)  # beta = 0.2 of it in one step
            np.testing.assert_allclose(s.positions().mean(0), [0.155, 1.0, 0.0], atol=1e-6)  # the centre stays
    assert speeds[True] == 0.0  # never any speed: nothing for a contact to turn into jitter
    assert speeds[False] > 0.1  # Baumgarte: ~beta gap / (2 dt) = 0.24 m/s while it closes
