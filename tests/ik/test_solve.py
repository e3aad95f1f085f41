"""Numerical IK: every solver reaches reachable goals (checked by an independent float64
FK), respects limits, stretches toward unreachable goals, and refuses bad input."""

import math

import numpy as np
import pytest

import warpanim as wa
from warpanim.ik import Goal, IKSolver, solve

from .reference import ball_chain, fk, mixed_arm, positions

METHODS = ["jacobian_transpose", "pseudo_inverse", "dls", "ccd"]


def _random_targets(skel, joint, n, seed, scale=1.0):
    rng = np.random.default_rng(seed)
    lo = np.maximum(skel.dof_min, -math.pi)
    hi = np.minimum(skel.dof_max, math.pi)
    q = rng.uniform(lo, hi, (n, skel.num_dofs)) * scale
    return q, positions(skel, q, joint)


@pytest.mark.parametrize(
    "method,options", [(m, {}) for m in METHODS] + [("dls", {"adaptive": True}), ("ccd", {"ccd_ball_joints": False})]
)
def test_every_solver_puts_the_tip_on_reachable_random_targets_by_float64_fk(method, options):
    skel = ball_chain(10, 1.0)
    tip = skel.joint_names.index("tip")
    _, targets = _random_targets(skel, tip, 48, seed=1)
    res = solve(
        skel, np.zeros((48, skel.num_dofs)), "tip", targets, method, max_iterations=500, tolerance=1e-2, **options
    )
    assert (res.reason == "reached").all(), dict(zip(*np.unique(res.reason, return_counts=True)))
    err = np.linalg.norm(positions(skel, res.dofs, tip) - targets, axis=1)
    assert err.max() < 1e-2 + 1e-4
    np.testing.assert_allclose(res.error, err, atol=1e-4)  # the reported error is the true one
    assert (res.iterations >= 1).all() and (res.iterations <= 500).all()


@pytest.fixture(params=["written", "course"])
def chain_skel(request):
    """A limited chain read from a .skel: one the tests write (every clone) or the course's."""
    if request.param == "written":
        return wa.read_skel(request.getfixturevalue("course_format")["chain"], device="cpu")
    return wa.read_skel(request.getfixturevalue("cse169") / "chain.skel", device="cpu")


@pytest.mark.parametrize("method", METHODS)
def test_every_solver_reaches_targets_on_a_course_format_chain_within_its_limits(method, chain_skel):
    skel = chain_skel
    tip = skel.num_joints - 1
    q, targets = _random_targets(skel, tip, 32, seed=2, scale=0.6)
    res = solve(skel, np.zeros((32, skel.num_dofs)), tip, targets, method, max_iterations=1000, tolerance=5e-3)
    ok = res.reason == "reached"
    assert ok.mean() >= 0.9, dict(zip(*np.unique(res.reason, return_counts=True)))
    err = np.linalg.norm(positions(skel, res.dofs, tip) - targets, axis=1)
    assert err[ok].max() < 5e-3 + 1e-4
    assert (res.dofs >= skel.dof_min - 1e-6).all() and (res.dofs <= skel.dof_max + 1e-6).all()


@pytest.fixture(params=["hexapod", "wasp"])
def six_feet(request):
    """``(skel, six foot goals)``: the hexapod read from its course-format file (every clone),
    its fixed foot joints; or the course's wasp, the far end of each knee's box."""
    if request.param == "hexapod":
        skel = wa.read_skel(request.getfixturevalue("course_format")["skel"], device="cpu")
        return skel, [Goal(j) for j, n in enumerate(skel.joint_names) if n.startswith("foot")]
    skel = wa.read_skel(request.getfixturevalue("cse169") / "wasp.skel", device="cpu")
    knees = [i for i, n in enumerate(skel.joint_names) if n.startswith("knee")]
    # the foot: the far end of the knee's box along its longest side
    feet = []
    for j in knees:
        lo, hi = skel.boxes[j]
        k = int(np.argmax(hi - lo))
        off = (lo + hi) / 2
        off[k] = hi[k] if abs(hi[k]) > abs(lo[k]) else lo[k]
        feet.append(Goal(j, offset=tuple(off)))
    return skel, feet


@pytest.mark.parametrize("method", ["dls", "ccd"])
def test_six_feet_reach_their_goals_at_once(method, six_feet):
    skel, feet = six_feet
    assert len(feet) == 6
    pose = skel.pose_dofs()
    rng = np.random.default_rng(3)
    n = 16
    q = pose + rng.uniform(-0.3, 0.3, (n, skel.num_dofs))
    q[:, :6] = pose[:6]  # the body stays: only the legs reach
    targets = np.stack([[(fk(skel, x)[f.joint] @ np.append(f.offset, 1))[:3] for x in q] for f in feet], axis=1)
    solver = IKSolver(skel, feet, method, max_iterations=300, tolerance=1e-3, locked=range(6))
    res = solver.solve(np.tile(pose, (n, 1)), targets)
    assert (res.reason == "reached").mean() >= 0.9
    for k, f in enumerate(feet):
        got = np.array([(fk(skel, x)[f.joint] @ np.append(f.offset, 1))[:3] for x in res.dofs])
        e = np.linalg.norm(got - targets[:, k], axis=1)
        assert e[res.reason == "reached"].max() < 1e-3 + 1e-4
    np.testing.assert_array_equal(res.dofs[:, :6], np.tile(pose[:6], (n, 1)).astype(np.float32))


def _fd_jacobian(skel, solver, q, h=1e-6):
    """Central differences of the float64 reference FK: position rows, then orientation rows
    (rotation vector of R(q+h) R(q-h)^T / 2h); weighted like the solver's rows."""
    c = solver.chain
    cols = []
    for d in c.active:
        qp, qm = q.copy(), q.copy()
        qp[d] += h
        qm[d] -= h
        Wp, Wm = fk(skel, qp), fk(skel, qm)
        rows = np.zeros(c.rows)
        for g, (goal, j) in enumerate(zip(c.goals, c.goal_joints)):
            off = np.append(goal.offset, 1.0)
            w = 0.0 if goal.aim is not None else goal.weight
            rows[3 * g : 3 * g + 3] = math.sqrt(w) * ((Wp[j] @ off)[:3] - (Wm[j] @ off)[:3]) / (2 * h)
            r0 = c.rot_rows[g]
            if r0 >= 0:
                R = Wp[j, :3, :3] @ Wm[j, :3, :3].T
                ang = math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))
                axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
                vec = axis / (2 * math.sin(ang)) * ang if ang > 1e-12 else 0.5 * axis
                rows[r0 : r0 + 3] = math.sqrt(goal.rotation_weight) * vec / (2 * h)
        cols.append(rows)
    return np.array(cols).T


def test_jacobian_columns_match_finite_differences_of_float64_fk_for_every_dof_kind():
    skel = mixed_arm()
    goals = [
        Goal("hand", weight=2.0, offset=(0.0, 0.05, 0.02), orientation=True, rotation_weight=0.5),
        Goal("thumb", weight=1.0),
    ]
    solver = IKSolver(skel, goals, "dls")
    rng = np.random.default_rng(4)
    q = rng.uniform(np.maximum(skel.dof_min, -1), np.minimum(skel.dof_max, 1), (8, skel.num_dofs))
    J = solver.jacobian(q)
    assert J.shape == (8, 9, skel.num_dofs)
    for i in range(len(q)):
        ref = _fd_jacobian(skel, solver, q[i])
        np.testing.assert_allclose(J[i], ref, atol=1e-4)
    # the translations' columns: the sliding base moves the hand along x exactly
    np.testing.assert_allclose(J[:, 0:3, 0], np.tile([math.sqrt(2.0), 0, 0], (8, 1)), atol=1e-6)


def test_course_format_chain_jacobian_matches_finite_differences(chain_skel):
    skel = chain_skel
    solver = IKSolver(skel, [Goal(skel.num_joints - 1, orientation=True)], "pseudo_inverse")
    q = np.random.default_rng(5).uniform(-1, 1, (4, skel.num_dofs))
    J = solver.jacobian(q)
    for i in range(4):
        np.testing.assert_allclose(J[i], _fd_jacobian(skel, solver, q[i]), atol=1e-4)


@pytest.mark.parametrize("method", METHODS)
def test_dof_limits_are_never_exceeded_even_for_targets_out_of_range(method):
    lim = [(-0.4, 0.3), (-0.2, 0.5), (-0.6, 0.1)]
    skel = ball_chain(6, 0.5, limits=lim)
    rng = np.random.default_rng(6)
    targets = rng.normal(0, 2.0, (64, 3))
    start = rng.uniform(-2, 2, (64, skel.num_dofs))  # out of range: clamped first
    res = solve(skel, start, "tip", targets, method, max_iterations=200)
    assert np.isfinite(res.dofs).all()
    assert (res.dofs >= skel.dof_min - 1e-6).all() and (res.dofs <= skel.dof_max + 1e-6).all()
    arm = mixed_arm()
    res = solve(arm, np.zeros((64, arm.num_dofs)), "hand", targets, method, max_iterations=200)
    assert (res.dofs >= arm.dof_min - 1e-6).all() and (res.dofs <= arm.dof_max + 1e-6).all()
    # a DOF pinned at its limit by the solve is dropped, not fought: the chain still gets close
    near = positions(skel, np.clip(rng.uniform(-1, 1, (64, skel.num_dofs)), skel.dof_min, skel.dof_max), 6)
    res = solve(skel, np.zeros((64, skel.num_dofs)), "tip", near, method, max_iterations=500, tolerance=1e-2)
    assert (res.reason == "reached").mean() >= 0.75


@pytest.mark.parametrize("method", METHODS)
def test_unreachable_goals_stop_stuck_with_the_chain_stretched_toward_them(method):
    skel = ball_chain(5, 1.0)
    rng = np.random.default_rng(7)
    d = rng.normal(size=(32, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    targets = 8.0 * d  # reach is 5 m
    start = rng.uniform(-0.5, 0.5, (32, skel.num_dofs))
    res = solve(skel, start, "tip", targets, method, max_iterations=2000, tolerance=1e-3)
    assert set(res.reason) <= {"stuck", "max_iterations"}
    assert np.isfinite(res.dofs).all() and np.isfinite(res.error).all()
    tip = positions(skel, res.dofs, 5)
    cos = np.sum(tip * d, axis=1) / np.linalg.norm(tip, axis=1)
    assert cos.min() > 0.999  # pointing at the goal
    assert np.linalg.norm(tip, axis=1).min() > 5.0 * 0.99  # stretched out
    np.testing.assert_allclose(res.error, 3.0, atol=0.06)  # as close as a 5 m chain gets to 8 m


@pytest.mark.parametrize("method", METHODS)
def test_an_unreachable_solve_never_raises_its_error_and_settles_at_distance_minus_reach(method):
    skel = ball_chain(5, 1.0)
    targets = np.array([[0.0, 9.0, 1.0], [3.0, -7.0, 0.0]])
    errs = [
        solve(skel, np.full((2, 15), 0.2), "tip", targets, method, max_iterations=k, patience=10**6).error
        for k in (25, 50, 100, 200, 400, 800)
    ]
    assert (np.diff(errs, axis=0) <= 1e-5).all(), errs  # no oscillation: more iterations never do worse
    np.testing.assert_allclose(errs[-1], np.linalg.norm(targets, axis=1) - 5.0, atol=1e-2)


@pytest.mark.parametrize("method", METHODS)
def test_orientation_goals_are_reached_as_well_as_positions(method):
    from warpanim.rig.skeleton import Skeleton  # noqa: F401

    skel = ball_chain(6, 0.5)
    rng = np.random.default_rng(8)
    q = rng.uniform(-0.7, 0.7, (24, skel.num_dofs))
    W = np.array([fk(skel, x)[6] for x in q])
    targets = W[:, :3, 3]
    from scipy.spatial.transform import Rotation

    quats = Rotation.from_matrix(W[:, :3, :3]).as_quat()  # x, y, z, w
    res = solve(skel, np.zeros_like(q), "tip", targets, method, max_iterations=1000, orientations=quats)
    assert (res.reason == "reached").mean() >= 0.9
    ok = res.reason == "reached"
    Wr = np.array([fk(skel, x)[6] for x in res.dofs])
    ang = Rotation.from_matrix(Wr[:, :3, :3] @ np.transpose(W[:, :3, :3], (0, 2, 1))).magnitude()
    assert ang[ok].max() < 1e-2 + 1e-4
    assert np.linalg.norm(Wr[ok, :3, 3] - targets[ok], axis=1).max() < 1e-3 + 1e-4


@pytest.mark.parametrize("method", ["pseudo_inverse", "dls", "ccd"])
def test_two_weighted_goals_on_one_joint_meet_at_the_weighted_mean(method):
    skel = ball_chain(4, 1.0)
    a = np.array([[1.0, 2.0, 0.5]])
    b = np.array([[1.4, 2.0, -0.3]])
    solver = IKSolver(skel, [Goal("tip", weight=1.0), Goal("tip", weight=3.0)], method, max_iterations=500)
    res = solver.solve(np.full((1, 12), 0.1), np.stack([a, b], axis=1))
    tip = positions(skel, res.dofs, 4)
    np.testing.assert_allclose(tip, (a + 3 * b) / 4, atol=2e-3)
    assert res.reason[0] == "stuck"  # neither goal can be met; the compromise is stable


def test_the_aim_goal_points_a_head_axis_at_a_look_target():
    skel = mixed_arm()
    solver = IKSolver(skel, [Goal("wrist", aim=(0.0, 1.0, 0.0))], "dls", max_iterations=300)
    targets = np.array([[1.0, 2.0, 0.5], [-0.5, 1.0, 1.0], [0.3, 0.5, -1.0]])
    res = solver.solve(np.zeros((3, skel.num_dofs)), targets)
    W = np.array([fk(skel, x)[4] for x in res.dofs])
    fwd = W[:, :3, 1]
    to = targets - W[:, :3, 3]
    cos = np.sum(fwd * to, axis=1) / np.linalg.norm(to, axis=1)
    assert (res.reason == "reached").all()
    assert cos.min() > math.cos(1e-2 + 1e-3)


def test_bad_input_is_refused_with_a_clear_error():
    skel = ball_chain(3, 1.0)
    fixed = wa.Skeleton([wa.Joint("root", -1, (0, 0, 0), []), wa.Joint("end", 0, (0, 1, 0), [])], device="cpu")
    z = np.zeros((2, skel.num_dofs))
    t = np.ones((2, 3))
    with pytest.raises(wa.ValidationError, match="no joint on its chain"):
        solve(fixed, np.zeros((2, 0)), "end", t, "dls")
    with pytest.raises(wa.ValidationError, match=r"targets\[1, 0\]: not finite"):
        solve(skel, z, "tip", np.array([[0, 1, 0], [np.nan, 0, 0]]), "dls")
    with pytest.raises(wa.ValidationError, match="targets: expected shape"):
        solve(skel, z, "tip", np.ones((3, 3)), "dls")
    with pytest.raises(wa.ValidationError, match="dofs: expected shape"):
        solve(skel, np.zeros((2, 4)), "tip", t, "dls")
    with pytest.raises(wa.ValidationError, match="not finite"):
        solve(skel, np.full((2, skel.num_dofs), np.inf), "tip", t, "dls")
    with pytest.raises(wa.ValidationError, match="method"):
        solve(skel, z, "tip", t, "newton")
    with pytest.raises(wa.ValidationError, match="no joint named"):
        solve(skel, z, "hand", t, "dls")
    with pytest.raises(wa.ValidationError, match="orientations"):
        solve(skel, z, "tip", t, "dls", orientations=np.zeros((2, 4)))
    with pytest.raises(wa.ValidationError, match="damping"):
        solve(skel, z, "tip", t, "dls", damping=-1.0)
    with pytest.raises(wa.ValidationError, match="aim or orientation"):
        IKSolver(skel, [Goal("tip", aim=(0, 1, 0), orientation=True)])


@pytest.mark.parametrize("method", METHODS)
def test_each_solve_reports_which_stopping_rule_ended_it(method):
    skel = ball_chain(4, 1.0)
    far = np.array([[0.5, 2.0, 2.5], [0.0, 0.0, 9.0], [0.3, 3.2, 0.4]])  # reachable, out of reach, reachable
    start = np.full((3, skel.num_dofs), 0.3)
    res = solve(skel, start, "tip", far, method, max_iterations=1, tolerance=1e-4)
    assert res.reason[0] == "max_iterations" and res.iterations[0] == 1
    res = solve(skel, start, "tip", far, method, max_iterations=3000, tolerance=1e-3)
    assert list(res.reason[[0, 2]]) == ["reached", "reached"] and res.reason[1] == "stuck"
    assert res.iterations[1] < 3000 and res.error[0] <= 1e-3
    # a start already on the goal stops at once
    on = positions(skel, start, 4)
    res = solve(skel, start, "tip", on, method)
    assert (res.reason == "reached").all() and (res.iterations == 0).all()
