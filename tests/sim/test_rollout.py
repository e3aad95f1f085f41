"""System.rollout: two-state steps a wp.Tape replays; gradients against finite differences."""

import numpy as np
import pytest
import warp as wp

import warpanim as wa

DT = 0.01


def thrown(x, v, springs=True, ground=True, drag=True, requires_grad=True, **kw):
    s = wa.ParticleSystem(x, v, mass=0.5, radius=0.05, device="cpu", requires_grad=requires_grad, **kw)
    s.add_force(wa.Gravity())
    if drag:
        s.add_force(wa.Drag(density=1.2, cd=0.5))
    if springs:
        s.add_force(wa.SpringDampers([[0, 1], [1, 2]], ks=50.0, kd=0.3, rest_length=0.3))  # fixed: x0 moves
    if ground:
        s.add_constraint(wa.Ground(restitution=0.6, friction=0.3))
    return s


def loss(states, g):
    return float((states[-1].x.numpy().astype(np.float64) * g).sum())


def tape_grads(system, steps, g):
    with wp.Tape() as tape:
        states = system.rollout(DT, steps)
    tape.backward(grads={states[-1].x: wp.array(g, dtype=wp.vec3, device="cpu")})
    return states, states[0].x.grad.numpy().astype(np.float64), states[0].v.grad.numpy().astype(np.float64)


def directional_fd(fn, a, u, eps=1e-3):
    return (fn(a + eps * u) - fn(a - eps * u)) / (2 * eps)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rollout_gradient_matches_central_differences_with_every_force_and_the_ground(seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(3, 3)) * 0.3 + [0.0, 0.8, 0.0]
    v = rng.normal(size=(3, 3))
    g = rng.normal(size=(3, 3)).astype(np.float32)
    steps = 60
    states, gx, gv = tape_grads(thrown(x, v), steps, g)
    assert min(st.x.numpy()[:, 1].min() for st in states) <= 0.05 + 1e-6  # some particle touched the ground
    for _ in range(2):
        u = rng.normal(size=(3, 3))
        fd_v = directional_fd(lambda w: loss(thrown(x, w).rollout(DT, steps), g), v, u)
        fd_x = directional_fd(lambda w: loss(thrown(w, v).rollout(DT, steps), g), x, u)
        assert abs((gv * u).sum() - fd_v) <= 0.01 * np.linalg.norm(gv) * np.linalg.norm(u)
        assert abs((gx * u).sum() - fd_x) <= 0.01 * np.linalg.norm(gx) * np.linalg.norm(u)


def test_rollout_carries_gradients_to_spring_and_drag_parameters():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(3, 3)) * 0.3 + [0.0, 1.5, 0.0]
    v = rng.normal(size=(3, 3))
    g = rng.normal(size=(3, 3)).astype(np.float32)
    steps = 40

    def build(ks, cd):
        s = wa.ParticleSystem(x, v, mass=0.5, radius=0.05, device="cpu", requires_grad=True)
        s.add_force(wa.Gravity())
        drag = s.add_force(wa.Drag(density=1.2, cd=cd))
        springs = s.add_force(wa.SpringDampers([[0, 1], [1, 2]], ks=ks, kd=0.3, rest_length=0.3))
        return s, springs, drag

    s, springs, drag = build([50.0, 80.0], 0.5)
    tape_grads(s, steps, g)
    gks = springs.ks.grad.numpy().astype(np.float64)
    gcd = float(drag.cd_array.grad.numpy()[0])
    for k in range(2):
        e = np.eye(2)[k]
        fd = directional_fd(lambda w: loss(build(w, 0.5)[0].rollout(DT, steps), g), np.array([50.0, 80.0]), e, 0.5)
        assert gks[k] == pytest.approx(fd, rel=0.02)
    fd = directional_fd(lambda c: loss(build([50.0, 80.0], c[0])[0].rollout(DT, steps), g), np.array([0.5]), 1.0, 0.05)
    assert gcd == pytest.approx(fd, rel=0.02)


def test_loss_on_final_positions_backpropagates_through_tape_backward_of_a_scalar():
    s = thrown([[0.0, 1.0, 0.0]], [[1.0, 2.0, 0.5]], springs=False, drag=False, ground=False)
    steps = 50
    loss_arr = wp.zeros(1, dtype=float, device="cpu", requires_grad=True)
    with wp.Tape() as tape:
        states = s.rollout(DT, steps)
        wp.launch(_sum_x, 1, inputs=[states[-1].x], outputs=[loss_arr], device="cpu")
    tape.backward(loss=loss_arr)
    # free flight: x_T = x_0 + T v_0 + (terms free of v_0), so d sum(x_T) / d v_0 = T (1, 1, 1)
    np.testing.assert_allclose(states[0].v.grad.numpy()[0], [steps * DT] * 3, rtol=1e-5)
    np.testing.assert_allclose(states[0].x.grad.numpy()[0], [1.0] * 3, rtol=1e-6)


@wp.kernel
def _sum_x(x: wp.array(dtype=wp.vec3), out: wp.array(dtype=float)):
    p = x[0]
    out[0] = p[0] + p[1] + p[2]


def test_rollout_returns_distinct_states_and_matches_advance():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(3, 3)) * 0.3 + [0.0, 0.8, 0.0]
    v = rng.normal(size=(3, 3))
    s = thrown(x, v, requires_grad=False)
    x_before = s.state.x.numpy().copy()
    states = s.rollout(DT, 30)
    assert len(states) == 31
    assert len({id(st.x) for st in states}) == 31 and len({id(st.v) for st in states}) == 31
    np.testing.assert_array_equal(states[0].x.numpy(), x_before)
    np.testing.assert_array_equal(s.state.x.numpy(), x_before)  # the system's state is left alone
    assert states[-1].time == pytest.approx(0.3)
    assert int(states[-1].status.numpy()[0]) == 30
    ref = thrown(x, v, requires_grad=False)
    for _ in range(30):
        ref.step(DT)
    np.testing.assert_allclose(states[-1].x.numpy(), ref.state.x.numpy(), atol=1e-5)
    np.testing.assert_allclose(states[-1].v.numpy(), ref.state.v.numpy(), atol=1e-4)


def test_stepping_in_place_under_a_tape_raises_instead_of_a_wrong_gradient():
    s = thrown([[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]], springs=False)
    with wp.Tape():
        with pytest.raises(wa.GradientError, match="rollout"):
            s.advance(DT)
        with pytest.raises(wa.GradientError, match="rollout"):
            s.step(DT)
    s.advance(DT)  # outside a tape it steps as ever


def test_rollout_refuses_components_without_a_differentiable_form():
    s = thrown([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]] * 2, springs=False)
    s.add_force(wa.NBodyGravity(G=1.0, softening=0.1))
    with pytest.raises(wa.GradientError, match="NBodyGravity"):
        s.rollout(DT, 2)
    s = thrown([[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]], springs=False)
    s.add_constraint(wa.Box(lo=(-1, -1, -1), hi=(1, 2, 1)))
    with pytest.raises(wa.GradientError, match="Box"):
        s.rollout(DT, 2)
    s = thrown([[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]], springs=False, integrator="euler")
    assert len(s.rollout(DT, 2)) == 3  # forward Euler is differentiable too


def test_rollout_reports_the_first_non_finite_step():
    s = wa.ParticleSystem([[0.0, 1.0, 0.0]], [[3e38, 0.0, 0.0]], device="cpu", requires_grad=True)
    s.add_force(wa.Drag())  # |v| v overflows float32 in the first step
    with pytest.raises(wa.SimulationError, match="step 0"):
        s.rollout(DT, 3)


def test_systems_without_requires_grad_allocate_no_gradients():
    s = thrown([[0.0, 1.0, 0.0]] * 3, [[1.0, 0.0, 0.0]] * 3, requires_grad=False)
    st = s.state
    assert all(getattr(st, n).grad is None for n in st.fields)
    assert s.forces[2].ks.grad is None and s.forces[1].cd_array.grad is None
    g = thrown([[0.0, 1.0, 0.0]] * 3, [[1.0, 0.0, 0.0]] * 3)
    assert g.state.x.grad is not None and g.forces[2].ks.grad is not None


def test_memory_per_stored_step_is_what_the_docstring_says():
    n = 1000
    for requires_grad, per_particle in ((False, 44), (True, 80)):
        s = wa.ParticleSystem(np.zeros((n, 3)), device="cpu", requires_grad=requires_grad)
        s.add_force(wa.Gravity())
        states = s.rollout(DT, 2)
        shared = {id(a) for a in (states[0].lifetime, states[0].ids)}

        def nbytes(st):
            total = 0
            for name in st.fields:
                a = getattr(st, name)
                if id(a) in shared:
                    continue
                total += a.capacity + (a.grad.capacity if a.grad is not None else 0)
            return total

        assert nbytes(states[2]) == per_particle * n + 12  # + the 3-int status
        assert states[2].lifetime is states[1].lifetime and states[2].ids is states[1].ids


def test_checkpointed_gradient_equals_the_taped_rollout_and_stores_every_kth_state():
    rng = np.random.default_rng(8)
    x = rng.normal(size=(3, 3)) * 0.3 + [0.0, 0.8, 0.0]
    v = rng.normal(size=(3, 3))
    g = rng.normal(size=(3, 3)).astype(np.float32)
    steps = 50
    s = thrown(x, v)
    states, gx, gv = tape_grads(s, steps, g)
    g_ks = s.forces[2].ks.grad.numpy().copy()
    c = thrown(x, v)
    final, start = c.rollout_gradient(DT, steps, lambda final: (g, None), every=8)  # 6 full segments and 2 steps
    np.testing.assert_array_equal(final.x.numpy(), states[-1].x.numpy())
    np.testing.assert_allclose(start.v.grad.numpy(), gv, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(start.x.grad.numpy(), gx, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(c.forces[2].ks.grad.numpy(), g_ks, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(c.state.x.numpy(), x.astype(np.float32))  # the system's state is left alone
