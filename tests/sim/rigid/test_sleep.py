"""Sleeping islands (CPU): a settled stack sleeps, a body dropped on it wakes it, a
force wakes a sleeper, and the result matches a run without sleeping."""

import numpy as np

from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyDrag, BodyGravity

H = 0.25  # box half-extent (m)
FPS, SUB = 60, 4


def stack(sleep: bool, drop: bool):
    """Four boxes stacked, and (``drop``) a fifth one far above them, held still (static
    mass) until released."""
    b = RigidBodyBuilder()
    for k in range(4):
        b.add_box((H, H, H), x=(0.0, H + 2 * H * k, 0.0))
    b.add_box((H, H, H), x=(0.0, 8.0 if drop else 60.0, 0.0))
    sys = b.build(device="cpu")
    sys.add_force(BodyGravity())
    cs = ContactSolver(sleep=sleep, sleep_time=0.5)
    sys.add_constraint(cs)
    return sys, cs


def run(sys, seconds):
    for _ in range(int(round(seconds * FPS))):
        sys.advance(1 / FPS, substeps=SUB)


def test_a_settled_stack_sleeps_and_a_dropped_box_wakes_it_matching_a_run_without_sleep():
    # the fifth box falls from 8 m: it lands after about 1.1 s; the stack sleeps from 0.5 s
    s_on, _ = stack(sleep=True, drop=True)
    s_off, _ = stack(sleep=False, drop=True)
    run(s_on, 0.9)
    run(s_off, 0.9)
    awake = s_on.state.body_awake.numpy()
    assert awake[:4].tolist() == [0, 0, 0, 0]  # the stack sleeps
    assert awake[4] == 1  # the falling box does not
    assert np.all(s_on.state.body_v.numpy()[:4] == 0.0)
    x_sleep = s_on.positions()[:4].copy()
    run(s_on, 0.4)  # the box lands on the sleeping stack and wakes all of it
    assert s_on.state.body_awake.numpy().tolist() == [1, 1, 1, 1, 1]
    assert np.max(np.abs(s_on.positions()[:4] - x_sleep)) > 0.0
    run(s_on, 2.7)
    run(s_off, 3.1)
    d = np.abs(s_on.positions() - s_off.positions())
    assert np.max(d) < 1e-3  # within 1 mm of the run without sleeping
    assert s_on.positions()[4, 1] > 8.5 * H  # the fifth box rests on the stack
    run(s_on, 1.0)
    assert s_on.state.body_awake.numpy().tolist() == [0, 0, 0, 0, 0]  # and all sleep again


def test_a_lone_falling_body_never_sleeps_mid_air_and_sleepers_skip_integration():
    s, _ = stack(sleep=True, drop=False)
    run(s, 1.5)
    awake = s.state.body_awake.numpy()
    assert awake[:4].tolist() == [0, 0, 0, 0]
    assert awake[4] == 1  # 60 m up, falling fast
    x, q = s.positions()[:4].copy(), s.state.body_q.numpy()[:4].copy()
    run(s, 0.5)
    assert np.array_equal(s.positions()[:4], x)  # asleep: not integrated at all
    assert np.array_equal(s.state.body_q.numpy()[:4], q)


def test_a_force_wakes_a_sleeping_island():
    s, _ = stack(sleep=True, drop=False)
    drag = s.add_force(BodyDrag(cd=1.0))  # no force on a body at rest in still air
    run(s, 1.5)
    assert s.state.body_awake.numpy()[:4].tolist() == [0, 0, 0, 0]
    drag.set_wind((8.0, 0.0, 0.0))  # a gust: a force other than gravity on every box
    run(s, 1 / FPS)
    assert s.state.body_awake.numpy()[:4].tolist() == [1, 1, 1, 1]
    assert np.all(s.state.body_v.numpy()[:4, 0] > 0.0)
    drag.set_wind((0.0, 0.0, 0.0))
    run(s, 1.0)  # friction held them: calm again, they sleep a sleep_time later
    assert s.state.body_awake.numpy()[:4].tolist() == [0, 0, 0, 0]


def test_sleeping_state_rewinds_bit_for_bit():
    s, _ = stack(sleep=True, drop=True)
    run(s, 0.8)
    saved = s.state.copy()
    run(s, 0.6)
    a = s.positions().copy(), s.state.body_awake.numpy().copy()
    s.state.assign(saved)
    run(s, 0.6)
    assert np.array_equal(s.positions(), a[0])
    assert np.array_equal(s.state.body_awake.numpy(), a[1])
