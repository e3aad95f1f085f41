"""IK benchmark cases (loaded by scripts/bench.py): the FABRIK paper's setup and ikpy.

The setup of Aristidou & Lasenby 2011 ("FABRIK: a fast, iterative solver for the
Inverse Kinematics problem", Graphical Models 73, table 1): a 10-joint unconstrained
chain, random reachable targets, mean iterations to reach them. Here: 10 ball joints
(rx, ry, rz, no limits) with 1 m links (reach 10 m), targets at the tips of random
poses (every DOF uniform in [-pi, pi]; they cluster 2.9 m from the base on average)
and, harder, targets uniform in the reach ball (mean 7.5 m out, 14% beyond 95% of the
reach, where a chain must be nearly straight), each solve starting from the straight
chain, reached at 1 cm (1e-3 of the reach). The paper's means: CCD 26.3, Jacobian
transpose 1311, DLS 999, SVD-DLS 809 (FABRIK 15.5).

    .venv/bin/python scripts/bench.py ik_fabrik_setup ik_vs_ikpy ik_10k_chains
"""

from __future__ import annotations

import numpy as np

import bench

PAPER = {"ccd": 26.3, "jacobian_transpose": 1311.0, "dls": 999.0, "pseudo_inverse": 809.0}
PAPER_NAME = {"ccd": "CCD", "jacobian_transpose": "Jacobian transpose", "dls": "DLS", "pseudo_inverse": "SVD-DLS"}
LINKS, LENGTH, TOL = 10, 1.0, 1e-2


def _chain(device):
    from warpanim.rig import Joint, Skeleton, ball_dofs

    joints = [Joint("base", -1, (0.0, 0.0, 0.0), ball_dofs())]
    for i in range(1, LINKS):
        joints.append(Joint(f"link{i}", i - 1, (0.0, LENGTH, 0.0), ball_dofs()))
    joints.append(Joint("tip", LINKS - 1, (0.0, LENGTH, 0.0), []))
    return Skeleton(joints, device=device)


def _targets(skel, n, seed=0):
    """Tips of random poses: reachable by construction (float32 FK of the skeleton itself)."""
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, skel.num_dofs))
    return skel.joint_positions(q)[:, -1].astype(np.float64)


def _ball_targets(n, seed=0):
    """Uniform in the ball of 0.999 times the reach."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * (0.999 * LINKS * LENGTH * rng.uniform(0, 1, n) ** (1 / 3))[:, None]


def _solver(skel, method, **kw):
    from warpanim.ik import IKSolver

    opts = dict(max_iterations=5000, tolerance=TOL)
    if method == "dls":
        opts["damping"] = 1.0  # 10% of the reach: the tuned lambda
    opts.update(kw)
    return IKSolver(skel, ["tip"], method, **opts)


def _timed_solve(solver, skel, targets, repeat=3):
    """(min, median) seconds for one batched solve of all ``targets`` and its result."""
    import warp as wp

    n = len(targets)
    d0 = wp.zeros((n, skel.num_dofs), dtype=float, device=skel.device)
    d = wp.empty_like(d0)
    tp, tr = solver._targets(n, targets, None)

    def run():
        wp.copy(d, d0)
        solver.solve_device(d, tp, tr)

    t = bench.timeit(run, repeat=repeat, sync=lambda: wp.synchronize_device(skel.device))
    res = solver.solve(np.zeros((n, skel.num_dofs)), targets)
    return t, res


def _per(t, n):
    return (t[0] / n, t[1] / n)


@bench.case
def ik_fabrik_setup(device):
    """Mean iterations and time per solve, each solver, 1,000 random reachable targets."""
    skel = _chain(device)
    n = 1000
    rows = []
    variants = [
        ("ccd", {}),
        ("ccd", {"ccd_ball_joints": False}),
        ("jacobian_transpose", {}),
        ("dls", {}),
        ("dls", {"adaptive": True}),
        ("pseudo_inverse", {}),
    ]
    for where, targets in (("pose", _targets(skel, n)), ("ball", _ball_targets(n))):
        for method, kw in variants:
            solver = _solver(skel, method, **kw)
            t, res = _timed_solve(solver, skel, targets, repeat=3 if where == "pose" else 1)
            name = (
                method + ("_adaptive" if kw.get("adaptive") else "") + ("_per_dof" if "ccd_ball_joints" in kw else "")
            )
            it = res.iterations
            inner = np.linalg.norm(targets, axis=1) <= 0.9 * LINKS * LENGTH
            band = (
                f"; within 90% of the reach {it[inner].mean():.1f}, beyond {it[~inner].mean():.0f}"
                if where == "ball"
                else ""
            )
            rows.append(
                bench.Row(
                    f"ik_fabrik_{where}_{name}",
                    f"10-joint chain, {'random-pose' if where == 'pose' else 'in-ball'} targets, {name}: time per solve",
                    _per(t, n),
                    note=(
                        f"iterations mean {it.mean():.1f}, median {np.median(it):.0f}, p95 {np.percentile(it, 95):.0f}{band} "
                        f"(paper {PAPER_NAME[method]}: {PAPER[method]:g}); reached {100 * res.reached.mean():.1f}%, "
                        f"max error {res.error.max() * 1e3:.2f} mm"
                    ),
                )
            )
    return rows


def _ikpy_chain():
    from ikpy.chain import Chain
    from ikpy.link import OriginLink, URDFLink

    links = [OriginLink()]
    for i in range(LINKS):
        # warpanim's ball joint: L = T(offset) Rz Ry Rx, so z first along the chain
        off = (0.0, 0.0, 0.0) if i == 0 else (0.0, LENGTH, 0.0)
        for k, axis in enumerate(((0, 0, 1), (0, 1, 0), (1, 0, 0))):
            links.append(
                URDFLink(f"j{i}_{k}", off if k == 0 else (0, 0, 0), (0, 0, 0), rotation=axis, use_symbolic_matrix=False)
            )
    links.append(URDFLink("tip", (0.0, LENGTH, 0.0), (0, 0, 0), joint_type="fixed", use_symbolic_matrix=False))
    mask = [False] + [True] * (3 * LINKS) + [False]
    return Chain(links, active_links_mask=mask)


@bench.case
def ik_vs_ikpy(device):
    """The same chain and targets, warpanim (1,000 chains in one launch) vs ikpy one at a time."""
    import ikpy  # noqa: F401  (ImportError: the peer is missing, the case is skipped)

    skel = _chain(device)
    chain = _ikpy_chain()
    n, n_peer = 1000, 12
    targets = _targets(skel, n)
    # the same FK: ikpy's chain at random angles equals warpanim's (so the problems match)
    q = np.random.default_rng(1).uniform(-1, 1, (3, skel.num_dofs))
    ours_fk = skel.joint_positions(q)[:, -1]
    for i in range(3):
        ang = np.concatenate([[0.0], q[i].reshape(LINKS, 3)[:, ::-1].ravel(), [0.0]])
        assert np.allclose(chain.forward_kinematics(ang)[:3, 3], ours_fk[i], atol=1e-4)
    zero = np.zeros(len(chain.links))
    peer_err = []

    def ikpy_all():
        peer_err.clear()
        for t in targets[:n_peer]:
            ang = chain.inverse_kinematics(t, initial_position=zero)
            peer_err.append(np.linalg.norm(chain.forward_kinematics(ang)[:3, 3] - t))

    peer = bench.timeit(ikpy_all, repeat=1, warmup=0)
    rows = []
    for method, tol in (("dls", TOL), ("ccd", TOL), ("dls", 1e-5)):
        solver = _solver(skel, method, adaptive=method == "dls", tolerance=tol)
        t, res = _timed_solve(solver, skel, targets)
        rows.append(
            bench.Row(
                f"ik_vs_ikpy_{method}_{tol * 1e3:g}mm",
                f"10-joint chain, time per solve: {method} to {tol * 1e3:g} mm (1,000 chains at once) vs ikpy",
                _per(t, n),
                _per(peer, n_peer),
                f"ikpy {__import__('ikpy').__version__} (scipy least_squares, defaults), one chain at a time",
                note=(
                    f"final error: ours max {res.error.max() * 1e3:.3g} mm, reached {100 * res.reached.mean():.1f}%, "
                    f"mean {res.iterations.mean():.1f} iterations; ikpy ({n_peer} targets) median "
                    f"{np.median(peer_err) * 1e3:.2g} mm, max {np.max(peer_err) * 1e3:.2g} mm"
                ),
            )
        )
    return rows


@bench.case
def ik_10k_chains(device):
    """10,000 chains solved at once: time per chain."""
    skel = _chain(device)
    n = 10_000
    targets = _targets(skel, n, seed=2)
    rows = []
    for method, kw in (("ccd", {}), ("dls", {"adaptive": True}), ("jacobian_transpose", {}), ("pseudo_inverse", {})):
        solver = _solver(skel, method, **kw)
        t, res = _timed_solve(solver, skel, targets, repeat=2)
        rows.append(
            bench.Row(
                f"ik_10k_{method}",
                f"10,000 10-joint chains at once, {method}: time per chain",
                _per(t, n),
                note=f"mean {res.iterations.mean():.1f} iterations, reached {100 * res.reached.mean():.1f}%",
            )
        )
    return rows
