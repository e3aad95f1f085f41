"""Joint-limit rows at large angles: the rows act on the rotation vector's own rates
(``Fp J_l^-T(th)``), so a twist limit holds while the joint is swung 80 degrees."""

import numpy as np

from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.joints import BallJoints

from .test_joints import rot


def _log(q):
    v, w = np.asarray(q[:3], float), float(q[3])
    if w < 0:
        v, w = -v, -w
    s = np.linalg.norm(v)
    return v * (2 * np.arctan2(s, w) / s) if s > 1e-12 else 2 * v


def test_a_twist_limit_holds_on_a_joint_swung_far_from_its_rest_frame():
    swing = 1.4  # rad about x: the plain frame axes are far from the rotation vector's rates here
    b = RigidBodyBuilder()
    w = 6.0 * np.array([0.0, np.cos(swing), np.sin(swing)])  # spinning about its own long axis
    b.add_box((0.05, 0.2, 0.05), x=(0, 1.0, 0), q=rot((1, 0, 0), swing), w=w)
    joints = BallJoints([-1], [0], [(0, 1.0, 0)], [(0, 0.0, 0)], lower=[-3, -0.3, -3], upper=[3, 0.3, 3])
    sys = b.build(device="cpu")
    sys.add_constraint(ContactSolver(joints=joints, planes=[], iterations=16))
    peak = 0.0
    for _ in range(90):
        sys.advance(1 / 60, substeps=8)
        peak = max(peak, abs(_log(sys.orientations()[0])[1]))
    # measured 0.2999998 (held to float32); rows on the plain frame axes let it reach 1.66 rad
    assert 0.29 < peak < 0.3 + 1e-6, peak
