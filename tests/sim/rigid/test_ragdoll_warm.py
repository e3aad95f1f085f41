"""Warm-started joints on ragdoll-shaped trees (CPU): a root with many children, small
boxes on long anchor levers. Before the joints' point rows were solved as one exact block
per sweep, warm starting (the ContactSolver default) diverged on these in free space:
anchor gaps grew from 1e-8 to > 0.1 m within ~10 frames at dt = 1/240. Also: the ragdoll
scene comes to rest on the stairs (no residual jitter) and the forest test of BallJoints."""

import numpy as np
import pytest

import warpanim as wa
from warpanim.sim.rigid.bodies import RigidBodyBuilder, RigidBodySolver
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.joints import BallJoints
from warpanim.sim.rigid.ragdoll import ragdoll_from_skel

FPS, SUBSTEPS = 30, 8  # dt = 1/240, the ragdolls' step


def _star(
    height=1.0, children=13, grandchildren=9, lever=0.5, half=0.1, spin=0.0, seed=0, ground=True, limits=True, **solver
):
    """The wasp's shape built in code: a 0.3 m root box with ``children`` boxes (0.2 m
    cubes) whose centres sit ``lever`` m from their joint on the root, and
    ``grandchildren`` of them carrying one more box the same way (22 joints by default).
    Limits like the course's: one free, one limited and one locked axis per joint.
    ``spin``: random body angular velocities (rad/s) to start from; ``ground``: the plane
    y = 0, else free space (siblings may still collide with each other)."""
    rng = np.random.default_rng(seed)
    b = RigidBodyBuilder()
    b.add_box((0.15, 0.15, 0.15), density=300.0, x=(0.0, height, 0.0))
    k = np.arange(children) + 0.5
    phi, th = np.arccos(1 - 2 * k / children), np.pi * (1 + 5**0.5) * k
    dirs = np.stack([np.cos(th) * np.sin(phi), np.cos(phi), np.sin(th) * np.sin(phi)], 1)
    par, kid, ap, ac = [], [], [], []
    root = np.array([0.0, height, 0.0])
    for i, d in enumerate(dirs):
        joint = root + 0.15 * d
        x = joint + lever * d
        c = b.add_box((half, half, half), density=300.0, x=x)
        par.append(0), kid.append(c), ap.append(joint - root), ac.append(joint - x)
        if i < grandchildren:
            joint2, x2 = x + half * d, x + (half + lever) * d
            g = b.add_box((half, half, half), density=300.0, x=x2)
            par.append(c), kid.append(g), ap.append(joint2 - x), ac.append(joint2 - x2)
    n = len(par)
    lower, upper = np.tile([-np.pi, -0.5, 0.0], (n, 1)), np.tile([np.pi, 0.5, 0.0], (n, 1))
    if not limits:
        lower, upper = np.full((n, 3), -np.pi), np.full((n, 3), np.pi)
    m = 300.0 * (2 * half) ** 3
    joints = BallJoints(par, kid, ap, ac, lower=lower, upper=upper, friction=0.03 * m * 9.81 * lever)  # as ragdolls
    solver = {"iterations": 40, **solver, **({} if ground else {"planes": []})}
    cs = ContactSolver(joints=joints, **solver)
    system = b.build(solver=RigidBodySolver("split", stages=[cs]), device="cpu")
    system.solver_stage = cs
    if spin:
        _spin(system, rng.normal(scale=spin, size=(b.count, 3)))
    return system, cs


def _spin(system, w):
    """Set body angular velocities ``w`` (world, rad/s) and ``L = R I0 R^T w``."""
    R = system.rotations()
    Iw = np.einsum("nab,nb,ncb->nac", R, system.model.inertia_host, R)
    system.state.body_w.assign(w.astype(np.float32))
    system.state.body_L.assign(np.einsum("nab,nb->na", Iw, w).astype(np.float32))


def _run(system, cs, seconds):
    gaps, speeds = [], []
    for _ in range(int(seconds * FPS)):
        system.advance(1 / FPS, SUBSTEPS)
        gaps.append(cs.joint_error(system.state).max())
        speeds.append(np.linalg.norm(system.state.body_v.numpy(), axis=1).max())
    return np.array(gaps), np.array(speeds)


def test_warm_started_star_ragdoll_holds_its_joints_in_free_space():
    system, cs = _star(spin=2.0, ground=False)
    assert cs.warm == 1.0 and cs.joints.count == 22 and cs.direct == 1
    m = system.model.mass_host[:, None]
    x0 = (m * system.positions()).sum(0) / m.sum()
    gaps, _ = _run(system, cs, 2.0)
    assert np.all(np.isfinite(gaps))
    assert gaps.max() < 2e-3  # 2 s of tumbling from random spins: within 2 mm
    assert gaps[-30:].max() < 1e-4
    # free space, no gravity, internal impulses only: the centre of mass stays put
    assert np.abs((m * system.positions()).sum(0) / m.sum() - x0).max() < 1e-4


def test_warm_started_star_ragdoll_falls_onto_the_ground_and_rests():
    system, cs = _star(height=1.6)
    system.add_force(BodyGravity())
    gaps, speeds = _run(system, cs, 4.0)
    fall = int(np.sqrt(2 * 0.05 / 9.81) * FPS)  # before the lowest box reaches the ground
    assert gaps[:fall].max() < 1e-4
    assert gaps.max() < 1e-2  # through the impact
    assert gaps[-30:].max() < 1e-3
    assert speeds[-30:].max() < 5e-3  # at rest over the last second (m/s)
    assert system.positions()[:, 1].min() > 0.09  # boxes of half extent 0.1 on y = 0


def test_star_ragdoll_on_a_bouncy_ground_comes_to_rest():
    """Restitution e = 0.5 on the ground: a contact is a hit (bounces at ``-e v_n``) when
    it approaches faster than ``rest_speed``, judged on the step's velocities before any
    warm start. Judged after the joints' warm start (impulses that the contacts' warm
    start, not yet applied, balances), resting boxes looked like hits at every step and
    were bounced: the pile gained energy without end (4.7 m/s at e = 0.3, 18 m/s at 0.6
    after 4 s)."""
    system, cs = _star(height=1.6, plane_restitution=0.5)
    system.add_force(BodyGravity())
    gaps, speeds = _run(system, cs, 4.0)
    assert speeds[:20].max() > 1.0  # it falls, and bounces (restitution is on)
    assert speeds[-30:].max() < 0.02  # m/s, at rest over the last second
    assert gaps[-30:].max() < 1e-3
    assert system.positions()[:, 1].min() > 0.09


def test_warm_started_wasp_ragdoll_holds_its_joints_free_and_falling(cse169):
    sk = wa.read_skel(cse169 / "wasp.skel", device="cpu")
    P = np.eye(4)
    P[1, 3] = 2.0
    rd = ragdoll_from_skel(sk, placement=P, device="cpu")
    assert rd.solver.warm == 1.0 and rd.solver.direct == 1
    w = np.random.default_rng(1).normal(scale=1.0, size=(rd.num_joints, 3))
    _spin(rd.system, w)  # spin every box (inconsistent with the joints: projected)
    gaps, _ = _run(rd.system, rd.solver, 1.0)  # no gravity
    assert gaps.max() < 2e-3 and gaps[-10:].max() < 1e-4
    rd.system.add_force(BodyGravity())
    gaps, speeds = _run(rd.system, rd.solver, 4.0)
    assert gaps.max() < 2e-2 and gaps[-30:].max() < 1e-3
    assert speeds[-30:].max() < 5e-3


def _stairs_rest(mod, jitter, seed, frames=480, window=30):
    """Run the ragdoll scene to ``frames``; the last ``window`` frames' max body speed
    (m/s), max |w| (rad/s) and max anchor gap (m), and the final body positions."""
    sc = mod.build(mod.Config(device="cpu", frames=frames, pose_jitter=jitter, jitter_seed=seed))
    rd, J = sc.ragdoll, sc.skel.num_joints
    v, w, g = [], [], []
    for f in range(1, frames):
        sc.advance(f)
        if f >= frames - window:
            v.append(np.linalg.norm(rd.system.state.body_v.numpy()[:J], axis=1).max())
            w.append(np.linalg.norm(rd.system.state.body_w.numpy()[:J], axis=1).max())
            g.append(rd.anchor_gaps().max())
    return max(v), max(w), max(g), rd.system.positions()[:J]


def test_ragdoll_scene_comes_to_rest_on_the_stairs(cse169):
    """The fall down the stairs is chaotic: a 1e-6 rad change of the pose at the switch
    (the size of float32 FK round-off) ends in another pile. Every one of them must come
    to rest (no resting-contact jitter, no creeping): the nominal pose and three seeded
    perturbations, over the 16th second (the ragdoll takes over at 2.5 s; the runs
    measured rest by frame 380 at the latest)."""
    from warpanim.scene import load_scene_module

    mod = load_scene_module("ragdoll")
    finals = []
    for jitter, seed in ((0.0, 0), (1e-6, 1), (1e-6, 2), (1e-6, 3)):
        v, w, g, x = _stairs_rest(mod, jitter, seed)
        assert v < 0.01, (seed, v)  # m/s (jittered at 0.01-0.15 m/s, limbs rocking on stair edges)
        assert w < 0.05, (seed, w)  # rad/s (was up to 5 rad/s)
        assert g < 1e-3, (seed, g)  # m
        finals.append(x)
    # the perturbations do change where it lands (else this would test one pile four times)
    spread = max(np.abs(x - finals[0]).max() for x in finals[1:])
    assert spread > 1e-2


def test_joint_forest_detection():
    J = BallJoints([-1, 0, 0], [0, 1, 2], np.zeros((3, 3)), np.zeros((3, 3)))
    assert J.is_forest()
    assert not BallJoints([0, 1, 2], [1, 2, 0], np.zeros((3, 3)), np.zeros((3, 3))).is_forest()  # a loop
    assert not BallJoints([-1, -1], [0, 0], np.zeros((2, 3)), np.zeros((2, 3))).is_forest()  # pinned twice
    assert BallJoints([-1, -1], [0, 1], np.zeros((2, 3)), np.zeros((2, 3))).is_forest()  # two pinned trees


def test_pendulum_chain_matches_with_and_without_the_joint_block():
    """The direct block and per-joint Gauss-Seidel solve the same equations: a 3-link
    chain pinned to the world, few links (GS converges), agrees to a millimetre."""
    out = []
    for blk in (0, 64):
        b = RigidBodyBuilder()
        for i in range(3):
            b.add_box((0.2, 0.05, 0.05), density=500.0, x=(0.2 + 0.4 * i, 1.0, 0.0))
        J = BallJoints([-1, 0, 1], [0, 1, 2], [(0, 1, 0), (0.2, 0, 0), (0.2, 0, 0)], [(-0.2, 0, 0)] * 3)
        cs = ContactSolver(joints=J, planes=[], iterations=40, joint_block=blk)
        s = b.build(solver=RigidBodySolver("split", stages=[cs]), device="cpu")
        s.add_force(BodyGravity())
        assert cs.direct == (1 if blk else 0)
        for _ in range(15):
            s.advance(1 / FPS, SUBSTEPS)
        assert cs.joint_error(s.state).max() < 5e-3
        out.append(s.positions())
    np.testing.assert_allclose(out[0], out[1], atol=2e-3)


@pytest.mark.parametrize("ratio", [1.1, 0.9])
def test_joint_friction_holds_a_tilted_pendulum_below_its_gravity_torque(ratio):
    """Coulomb joint friction (closed form): a box hanging from a world ball joint, tilted by
    th0 = 0.4 rad and released at rest, stays put when the friction torque tau exceeds
    ``m g d sin(th0)`` (d: pivot to centre); below it, it swings down and sticks where the
    work of gravity equals friction's, ``m g d (cos th1 - cos th0) = tau (th0 - th1)``."""
    th0, d, m = 0.4, 0.5, 300.0 * 0.1 * 0.1 * 1.0
    b = RigidBodyBuilder()
    x = np.array([d * np.sin(th0), 2.0 - d * np.cos(th0), 0.0])
    q = (0.0, 0.0, np.sin(th0 / 2), np.cos(th0 / 2))  # body +y along the rod, tilted about z
    b.add_box((0.05, 0.5, 0.05), density=300.0, x=x, q=q)
    tau = ratio * m * 9.81 * d * np.sin(th0)
    J = BallJoints([-1], [0], [(0.0, 2.0, 0.0)], [(0.0, d, 0.0)], friction=[tau])
    cs = ContactSolver(joints=J, planes=[], iterations=40)
    s = b.build(solver=RigidBodySolver("split", stages=[cs]), device="cpu")
    s.add_force(BodyGravity())
    _run(s, cs, 1.5)
    x1 = s.positions()[0]
    th1 = np.arctan2(x1[0], 2.0 - x1[1])
    assert cs.joint_error(s.state).max() < 1e-4
    assert np.linalg.norm(s.state.body_v.numpy()) < 1e-4  # stuck, either way
    if ratio > 1:
        assert abs(th1 - th0) < 1e-4
    else:
        lo, hi = 0.0, 0.999 * th0  # bisection on the work balance: < 0 at lo, > 0 at hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            w = m * 9.81 * d * (np.cos(mid) - np.cos(th0)) - tau * (th0 - mid)
            lo, hi = (mid, hi) if w < 0 else (lo, mid)
        np.testing.assert_allclose(th0 - th1, th0 - lo, rtol=0.05)


def _rolling_sphere(mu_r, v0=1.0, r=0.1, seconds=4.0):
    b = RigidBodyBuilder()
    b.add_sphere(r, density=1000.0, x=(0.0, r, 0.0), v=(v0, 0.0, 0.0), w=(0.0, 0.0, -v0 / r), friction=0.8)
    cs = ContactSolver(rolling_resistance=mu_r)
    s = b.build(solver=RigidBodySolver("split", stages=[cs]), device="cpu")
    s.add_force(BodyGravity())
    x, v = [], []
    for _ in range(int(seconds * FPS)):
        s.advance(1 / FPS, SUBSTEPS)
        x.append(s.positions()[0, 0])
        v.append(s.state.body_v.numpy()[0, 0])
    return np.array(x), np.array(v)


def test_rolling_resistance_stops_a_rolling_sphere_at_the_closed_form_distance():
    """A solid sphere rolling without slip at v0 under a rolling-resistance couple
    ``mu_r N`` decelerates at ``a = mu_r g / (r (1 + 2/5))`` and stops after
    ``v0^2 / (2 a)``; without it, it rolls on at v0."""
    r, v0, mu_r = 0.1, 1.0, 0.005
    x, v = _rolling_sphere(mu_r, v0, r)
    a = mu_r * 9.81 / (r * 1.4)
    np.testing.assert_allclose(x[-1], v0**2 / (2 * a), rtol=0.03)
    t = np.arange(1, len(v) + 1) / FPS
    early = t < 0.8 * v0 / a
    np.testing.assert_allclose(v[early], v0 - a * t[early], atol=0.02)
    assert abs(v[-1]) < 1e-3
    x0, v0s = _rolling_sphere(0.0, v0, r, seconds=1.0)
    np.testing.assert_allclose(v0s, v0, atol=2e-3)  # rolls on without it
