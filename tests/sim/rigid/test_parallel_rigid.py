"""Rigid bodies on every core (CPU): piles, stacks and ragdolls give the same bits at
1, 2 and 4 threads, and the contact solver's launches really split."""

import sys

import numpy as np
import pytest

import warpanim as wa
from warpanim import parallel
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.ragdoll import ragdoll_from_skel

THREADS = (1, 2, 4)


@pytest.fixture
def split_everything(monkeypatch):
    """Split every launch of two or more elements (the cost thresholds at zero), so small
    scenes exercise every split path."""
    mod = sys.modules["warpanim.parallel.launch"]
    monkeypatch.setattr(mod, "MIN_CHUNK_US", 1e-6)
    monkeypatch.setattr(parallel, "MIN_CHUNK_US", 1e-6)


def _snapshot(sys_):
    s = sys_.state
    return [a.numpy().copy() for a in (s.body_x, s.body_q, s.body_v, s.body_w, s.body_P, s.body_L, s.body_awake)]


def _same_at_every_thread_count(make, steps, dt=1 / 240):
    out = {}
    for t in THREADS:
        with parallel.using_threads(t):
            s = make()
            for _ in range(steps):
                s.advance(dt, substeps=1)
            out[t] = _snapshot(s)
    for t in THREADS[1:]:
        for a, b in zip(out[1], out[t], strict=True):
            assert np.array_equal(a, b), f"{t} threads differ from 1"
    return out[1]


def _pile(n=60, seed=3, sleep=False, rolling=0.0):
    rng = np.random.default_rng(seed)
    b = RigidBodyBuilder()
    for k in range(n):
        x = (rng.uniform(-0.4, 0.4), 0.15 + 0.25 * k / 4, rng.uniform(-0.4, 0.4))
        q = rng.normal(size=4)
        if k % 3 == 0:
            b.add_box(rng.uniform(0.05, 0.1, 3), x=x, q=q, friction=0.6)
        elif k % 3 == 1:
            b.add_sphere(rng.uniform(0.05, 0.09), x=x, q=q, friction=0.6, restitution=0.3)
        else:
            b.add_capsule(0.04, 0.06, x=x, q=q, friction=0.6)
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    s.add_constraint(ContactSolver(iterations=10, sleep=sleep, rolling_resistance=rolling))
    return s


def _stack():
    b = RigidBodyBuilder()
    for k in range(6):
        b.add_box((0.2, 0.2, 0.2), x=(0.01 * k, 0.2 + 0.4 * k, 0))
    for row in range(3):  # and a pyramid beside it
        for k in range(3 - row):
            b.add_box((0.2, 0.2, 0.2), x=(2.0 + (k - (2 - row) / 2) * 0.41, 0.2 + 0.4 * row, 0))
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    s.add_constraint(ContactSolver())
    return s


def test_a_pile_is_bit_identical_at_one_two_and_four_threads(split_everything):
    x = _same_at_every_thread_count(_pile, 240)[0]
    assert np.all(np.isfinite(x)) and x[:, 1].min() > 0.0


def test_a_pile_with_sleep_and_rolling_resistance_is_bit_identical_at_every_thread_count(split_everything):
    _same_at_every_thread_count(lambda: _pile(sleep=True, rolling=0.02), 360)


def test_stacks_and_a_pyramid_are_bit_identical_at_every_thread_count(split_everything):
    x = _same_at_every_thread_count(_stack, 240)[0]
    assert np.abs(x[:6, 1] - (0.2 + 0.4 * np.arange(6))).max() < 0.01  # and they stand


def test_the_serial_sweep_is_bit_identical_at_every_thread_count(split_everything):
    def make():
        s = _pile(n=30)
        s.solver.stages[0].sweep = "serial"
        return s

    _same_at_every_thread_count(make, 120)


def _ragdoll(skel):
    def make():
        P = np.eye(4)
        P[1, 3] = 1.5
        rd = ragdoll_from_skel(skel, placement=P, device="cpu")
        rd.system.add_force(BodyGravity())
        return rd.system

    return make


def test_the_wasp_ragdoll_is_bit_identical_at_every_thread_count(cse169, split_everything):
    skel = wa.read_skel(cse169 / "wasp.skel", device="cpu")
    _same_at_every_thread_count(_ragdoll(skel), 240)


def test_a_jointed_chain_is_bit_identical_at_every_thread_count(split_everything):
    from warpanim.sim.rigid.joints import BallJoints

    def make():
        b = RigidBodyBuilder()
        n = 8
        for k in range(n):
            b.add_box((0.1, 0.05, 0.05), x=(0.2 * k, 1.0, 0.0))
        s = b.build(device="cpu")
        s.add_force(BodyGravity())
        J = BallJoints(
            parent=[-1] + list(range(n - 1)),
            child=list(range(n)),
            anchor_parent=[(-0.1, 1.0, 0.0)] + [(0.1, 0.0, 0.0)] * (n - 1),
            anchor_child=[(-0.1, 0.0, 0.0)] * n,
        )
        s.add_constraint(ContactSolver(joints=J, joint_block=0))  # per-joint colours, no block
        return s

    _same_at_every_thread_count(make, 240)


def test_the_contact_solver_launches_really_split():
    if not parallel.native.available():
        pytest.skip("the native hand-off is x86-64 only; the lock pool serves the splits here")
    b = RigidBodyBuilder()
    side, r = 22, 0.1
    for k in range(side * side * 5):  # a lattice of 2420 spheres and boxes, five layers
        layer, rem = divmod(k, side * side)
        ix, iz = divmod(rem, side)
        x = ((ix - side / 2) * 2.3 * r, r + 0.02 + layer * 2.3 * r, (iz - side / 2) * 2.3 * r + 0.01 * (layer % 2))
        if k % 2:
            b.add_box((r, r, r), x=x, friction=0.5)
        else:
            b.add_sphere(r, x=x, friction=0.5)
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    cs = s.add_constraint(ContactSolver(iterations=10))
    s.advance(60 / 240, substeps=60)  # landed and mixed: the first colour holds > 700 pairs
    served = {}
    run = parallel.native.TEAM.run

    def counted(cmd0, chunks):
        served.setdefault(cmd0.kernel.key, []).append(len(chunks))
        return run(cmd0, chunks)

    parallel.native.TEAM.run = counted
    try:
        with parallel.using_threads(2):
            s.advance(1 / 240, substeps=1)
    finally:
        parallel.native.TEAM.run = run
    assert cs.colours >= 2
    assert served.get("solve_colour") and set(served["solve_colour"]) == {2}  # colour sweeps on both threads
    assert len(served["solve_colour"]) >= cs.iterations
    for k in ("narrow_phase", "slot_pairs_grid", "prepare_contacts", "body_advance"):
        assert served.get(k) and set(served[k]) == {2}, k
