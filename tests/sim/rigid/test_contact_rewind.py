"""Rewinding a ContactSolver's system (``State.copy`` then ``State.assign``) replays bit for
bit: the warm starts (contact and joint impulses) live in the state, and the kernels' array
bundles follow the state's arrays when ``assign`` or a grown list replaces them."""

import numpy as np
import pytest

from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.joints import BallJoints

DT = 1 / 240


def _step(sys, n):
    for _ in range(n):
        sys.advance(DT)


def _snapshot(sys, cs):
    s = sys.state
    fields = [s.body_x, s.body_q, s.body_v, s.body_w]
    fields += [getattr(s, cs.prefix + k) for k in ("prev_jn", "prev_jt", "joint_impulse", "joint_friction_impulse")]
    return [f.numpy().copy() for f in fields]


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape and np.array_equal(x, y)


def _chain(**solver):
    n = 6
    b = RigidBodyBuilder()
    for i in range(n):
        b.add_box((0.1, 0.04, 0.04), x=(0.2 * i, 0.5 + 0.05 * i, 0.0), w=(0.0, 0.5 * i, 1.0))
    anchor_p = np.tile([0.1, 0.0, 0.0], (n - 1, 1))
    anchor_c = np.tile([-0.1, 0.0, 0.0], (n - 1, 1))
    lim = np.full((n - 1, 3), 0.6)
    joints = BallJoints(
        np.arange(n - 1), np.arange(1, n), anchor_p, anchor_c, lower=-lim, upper=lim, friction=np.full(n - 1, 0.01)
    )
    sys = b.build(device="cpu")
    sys.add_force(BodyGravity())
    cs = sys.add_constraint(ContactSolver(joints=joints, **solver))
    return sys, cs


@pytest.mark.parametrize(
    "solver",
    [{}, {"joint_block": 0}, {"joint_split": False, "rolling_resistance": 0.01}],
    ids=["block-split", "per-joint", "velocity-bias"],
)
def test_jointed_chain_falling_on_the_ground_rewinds_bit_for_bit(solver):
    sys, cs = _chain(**solver)
    _step(sys, 40)
    saved = sys.state.copy()
    _step(sys, 40)
    first = _snapshot(sys, cs)
    assert np.abs(first[-2]).max() > 0.0  # the joints carry warm-start impulses
    sys.state.assign(saved)
    _step(sys, 40)
    _assert_same(_snapshot(sys, cs), first)


def test_rewind_across_a_grown_warm_start_list_replays_bit_for_bit():
    # 16 boxes 1 cm apart on the ground: 4 ground and 4 speculative side contacts per
    # neighbour pair, more than the first list holds (4 per body), so the first step grows
    # the state's warm-start arrays and assigning the saved state shrinks them again
    rng = np.random.default_rng(3)
    b = RigidBodyBuilder()
    for i in range(16):
        x = (0.21 * (i % 4), 0.1005, 0.21 * (i // 4))
        b.add_box((0.1, 0.1, 0.1), x=x, v=rng.uniform(-0.3, 0.3, 3), w=rng.uniform(-1, 1, 3), friction=0.6)
    sys = b.build(device="cpu")
    sys.add_force(BodyGravity())
    cs = sys.add_constraint(ContactSolver())
    prev_b = cs.prefix + "prev_b"
    cap0 = getattr(sys.state, prev_b).shape[0]
    saved = sys.state.copy()
    layout0 = sys.state.layout
    _step(sys, 60)
    assert cs.count > cap0 and getattr(sys.state, prev_b).shape[0] > cap0
    assert sys.state.layout > layout0
    first = _snapshot(sys, cs)
    mid = sys.state.copy()
    sys.state.assign(saved)  # arrays of another shape: replaced, the bundles must follow
    assert getattr(sys.state, prev_b).shape[0] == cap0
    _step(sys, 60)
    _assert_same(_snapshot(sys, cs), first)
    _step(sys, 30)
    second = _snapshot(sys, cs)
    sys.state.assign(mid)
    _step(sys, 30)
    _assert_same(_snapshot(sys, cs), second)


def test_a_setting_changed_after_binding_acts_from_the_next_step_as_if_built_with_it():
    def pile(**solver):
        rng = np.random.default_rng(5)
        b = RigidBodyBuilder()
        for i in range(12):
            b.add_box((0.08, 0.06, 0.07), x=(rng.uniform(-0.2, 0.2), 0.1 + 0.15 * i, rng.uniform(-0.2, 0.2)))
        sys = b.build(device="cpu")
        sys.add_force(BodyGravity())
        return sys, sys.add_constraint(ContactSolver(**solver))

    want, _ = pile(iterations=5, beta=0.1, rolling_resistance=0.01)
    got, cs = pile()
    _step(got, 1)
    cs.iterations, cs.beta, cs.rolling = 5, 0.1, 0.01
    got.state.assign(want.state)  # the same start, then the same steps
    _step(want, 50)
    _step(got, 50)
    assert np.array_equal(got.state.body_x.numpy(), want.state.body_x.numpy())
    assert np.array_equal(got.state.body_w.numpy(), want.state.body_w.numpy())
