"""Adaptive DLS damping: one step against the float64 formula with lambda = min(lambda_max, |r|)."""

import numpy as np

from warpanim.ik import solve

from .reference import ball_chain, positions


def _jacobian(skel, q, joint, h=1e-6):
    J = np.zeros((3, len(q)))
    for a in range(len(q)):
        dq = np.zeros(len(q))
        dq[a] = h
        J[:, a] = (positions(skel, q + dq, joint)[0] - positions(skel, q - dq, joint)[0]) / (2 * h)
    return J


def test_one_adaptive_dls_step_damps_by_the_smaller_of_lambda_max_and_the_residual():
    skel = ball_chain(3, 1.0)
    tip = skel.joint_names.index("tip")
    rng = np.random.default_rng(4)
    q0 = rng.uniform(-0.6, 0.6, (4, skel.num_dofs))
    # goals 0.03 .. 0.3 m away: lambda = |r| < lambda_max = 1 (the min), never lambda_max (the max)
    targets = positions(skel, q0 + rng.uniform(-0.15, 0.15, q0.shape), tip)
    res = solve(skel, q0, "tip", targets, "dls", max_iterations=1, tolerance=1e-9, damping=1.0, adaptive=True,
                max_angle=10.0)  # fmt: skip
    worst = 0.0
    for n in range(len(q0)):
        r = targets[n] - positions(skel, q0[n], tip)[0]
        J = _jacobian(skel, q0[n], tip)
        lam2 = min(1.0, r @ r)
        want = q0[n] + J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(3), r)
        worst = max(worst, float(np.abs(res.dofs[n] - want).max()))
    # measured 5.6e-7 (float32 kernel against float64); lambda = lambda_max moves the DOFs by ~1e-2
    assert worst < 1.5e-6, worst
