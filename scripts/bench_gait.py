"""Locomotion benchmarks: batched analytic two-bone IK and the procedural walker's step.

.venv/bin/python scripts/bench.py two_bone_10k walker_100_hexapods
"""

from __future__ import annotations

import numpy as np

import bench


def _numpy_two_bone(hip, qp_inv, u, v, axis, cur_knee, cur_hip_rot, target):
    """The same law-of-cosines solve in float64 numpy, vectorised over chains (the peer).

    hip [C, 3] world hip positions; qp_inv [C, 3, 3] world-to-parent rotations; u, v the knee
    offset and end point; axis the knee hinge (shared); cur_* the current knee angle and hip
    rotation matrix [C, 3, 3]. Returns (knee angles [C], hip rotations [C, 3, 3]).
    """
    a = axis
    av, ua = v @ a, u @ a
    p = ua * av
    A = u @ v - p
    B = u @ np.cross(a, v)
    M = np.hypot(A, B)
    uu, vv = u @ u, v @ v
    to_goal = target - hip
    dist = np.linalg.norm(to_goal, axis=1)
    dmax = np.sqrt(uu + vv + 2 * (p + M))
    dmin = np.sqrt(np.maximum(uu + vv + 2 * (p - M), 0))
    d = np.clip(dist, dmin, dmax)
    cc = np.clip(((d * d - uu - vv) * 0.5 - p) / M, -1, 1)
    base, alpha = np.arctan2(B, A), np.arccos(cc)
    p1, p2 = base + alpha, base - alpha
    phi = np.where(np.abs(p2 - cur_knee) < np.abs(p1 - cur_knee), p2, p1)
    c, s = np.cos(phi), np.sin(phi)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + s[:, None, None] * K + (1 - c)[:, None, None] * (K @ K)  # Rodrigues
    f_h = u + R @ v
    t_loc = np.einsum("cab,cb->ca", qp_inv, to_goal)
    f_now = np.einsum("cab,cb->ca", cur_hip_rot, f_h)
    x = f_now / np.linalg.norm(f_now, axis=1, keepdims=True)
    y = t_loc / np.linalg.norm(t_loc, axis=1, keepdims=True)
    w = np.cross(x, y)
    cos = np.sum(x * y, 1)
    Kw = np.zeros((len(w), 3, 3))
    Kw[:, 0, 1], Kw[:, 0, 2], Kw[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    Kw -= Kw.transpose(0, 2, 1)
    swing = np.eye(3) + Kw + (Kw @ Kw) / (1 + cos)[:, None, None]
    return phi, swing @ cur_hip_rot


@bench.case
def two_bone_10k(device):
    """10,000 two-bone legs (one per character) solved in one launch, per chain."""
    import warp as wp

    from warpanim.ik.two_bone import TwoBoneIK
    from warpanim.rig.skeleton import DOF, Joint, Skeleton, ball_dofs, free_dofs

    n, l1, l2 = 10_000, 0.5, 0.4
    knee = [DOF("rx", 0, 0, 0), DOF("ry", 0, 0, 0), DOF("rz", -0.5, -2.9, 0.0)]
    sk = Skeleton(
        [
            Joint("root", -1, (0, 0, 0), free_dofs()),
            Joint("hip", 0, (0.2, -0.1, 0.05), ball_dofs()),
            Joint("knee", 1, (0, -l1, 0), knee),
            Joint("foot", 2, (0, -l2, 0), []),
        ],
        device=device,
    )
    rng = np.random.default_rng(0)
    dofs = np.zeros((n, 12))
    dofs[:, :3] = rng.uniform(-1, 1, (n, 3))
    dofs[:, 11] = -0.5
    hip = sk.joint_positions(dofs)[:, 1].astype(np.float64)
    phi = rng.uniform(-2.8, -0.05, n)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    targets = hip + np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(phi))[:, None] * u
    ik = TwoBoneIK(sk, [("hip", "knee", "foot")])
    d = wp.array(dofs, dtype=float, device=sk.device)
    out = wp.empty_like(d)
    t = wp.array(targets[:, None], dtype=wp.vec3, device=sk.device)
    err = wp.empty((n, 1), dtype=float, device=sk.device)
    reach = wp.empty((n, 1), dtype=wp.int32, device=sk.device)
    ours = bench.timeit(
        lambda: ik.solve_device(d, t, out=out, error=err, reach=reach), sync=lambda: wp.synchronize_device(sk.device)
    )
    foot = sk.joint_positions(out.numpy())[:, 3]
    ik_err = float(np.linalg.norm(foot - targets, axis=1).max())
    eye = np.tile(np.eye(3), (n, 1, 1))
    args = (hip, eye, np.array([0, -l1, 0.0]), np.array([0, -l2, 0.0]), np.array([0, 0, 1.0]), -0.5, eye, targets)
    peer = bench.timeit(lambda: _numpy_two_bone(*args), repeat=5)
    knee_np, _ = _numpy_two_bone(*args)
    dev = float(np.abs(knee_np - out.numpy()[:, 11]).max())
    per = lambda x: (x[0] / n, x[1] / n)  # noqa: E731
    return [
        bench.Row(
            "two_bone_10k",
            "analytic two-bone IK, 10,000 chains in one launch, per chain",
            per(ours),
            per(peer),
            "numpy (float64, vectorised)",
            note=f"max foot error (FK of the result) {ik_err:.1e} m; knee angles agree with numpy to {dev:.1e} rad",
        )
    ]


@bench.case
def walker_100_hexapods(device):
    """100 hexapods over hills, one walker step (body, gait, feet kernel, two-bone IK), per step."""
    import warp as wp

    from warpanim.gait.terrain import Heightfield
    from warpanim.gait.walker import creature_walker
    from warpanim.rig.creatures import creature

    n = 100
    c = creature("hexapod", device=device)
    rng = np.random.default_rng(0)
    start = np.c_[rng.uniform(-8, 8, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    wk = creature_walker(c, terrain=Heightfield.hills(size=30, device=device), count=n, start=start)
    wk.command(rng.uniform(0.1, 0.5, n), rng.uniform(-0.3, 0.3, n))
    ours = bench.timeit(lambda: wk.step(1 / 30), repeat=20, sync=lambda: wp.synchronize_device(wk.device))
    return [
        bench.Row(
            "walker_100_hexapods",
            "procedural walker: 100 hexapods x 6 legs, one step",
            ours,
            note=f"stance feet planted; max IK error {wk.ik_error().max():.1e} m",
        )
    ]
