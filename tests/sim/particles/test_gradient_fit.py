"""Fits by gradient through particle rollouts, and the time-of-impact contact they need."""

import numpy as np
import pytest
import warp as wp

import warpanim as wa

DT = 1.0 / 120.0
STEPS = 144  # 1.2 s: one bounce, then in flight
START = np.array([[0.0, 1.0, 0.0]])


def ball(v, toi=True, requires_grad=True):
    s = wa.ParticleSystem(START, v, mass=0.2, radius=0.05, device="cpu", requires_grad=requires_grad)
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(density=1.225, cd=0.47))
    s.add_constraint(wa.Ground(restitution=0.7, friction=0.2, toi=toi))
    return s


def final_position(v, toi=True):
    return ball(v, toi).rollout(DT, STEPS)[-1].x.numpy()[0].astype(np.float64)


def fit_throw(target, v, toi, iterations, rate=0.3):
    """Plain gradient descent on |x_T - target|^2 over the initial velocity."""
    v = np.array(v, dtype=np.float64)
    for it in range(iterations):
        with wp.Tape() as tape:
            states = ball(v[None], toi).rollout(DT, STEPS)
        err = states[-1].x.numpy()[0].astype(np.float64) - target
        if np.linalg.norm(err) < 1e-3:
            return v, np.linalg.norm(err), it
        tape.backward(grads={states[-1].x: wp.array([2.0 * err], dtype=wp.vec3, device="cpu")})
        v = v - rate * states[0].v.grad.numpy()[0]
    return v, np.linalg.norm(err), iterations


def test_thrown_ball_fit_lands_on_the_target_after_a_bounce_within_1_mm():
    hidden = [[2.0, 2.5, -0.8]]
    states = ball(hidden).rollout(DT, STEPS)
    vy = np.array([s.v.numpy()[0, 1] for s in states])
    assert ((vy[:-1] < 0) & (vy[1:] > 0)).sum() == 1 and vy[-1] < 0  # one bounce, then falling again
    assert states[-1].x.numpy()[0, 1] > 0.3
    target = states[-1].x.numpy()[0].astype(np.float64)
    v, err, iterations = fit_throw(target, [1.0, 2.0, 0.0], toi=True, iterations=150)
    assert err < 1e-3 and iterations < 150  # measured: 89 iterations
    np.testing.assert_allclose(v, hidden[0], atol=0.01)


def test_projected_contact_gradient_misses_the_impact_time_and_the_fit_stalls():
    # the documented reason for toi: the projection's gradient is exact for its discrete
    # step but blind to the impact time, so descent stalls far from the target
    target = final_position([[2.0, 2.5, -0.8]], toi=False)
    _, err, _ = fit_throw(target, [1.0, 2.0, 0.0], toi=False, iterations=40)
    assert err > 0.1


@pytest.mark.parametrize("vy", [1.7, 2.3, 2.9])
def test_toi_bounce_gradient_matches_central_differences_and_the_trend(vy):
    rng = np.random.default_rng(int(vy * 10))
    v = np.array([[2.0, vy, -0.8]]) + rng.normal(size=(1, 3)) * 0.1
    g = rng.normal(size=3)
    with wp.Tape() as tape:
        states = ball(v).rollout(DT, STEPS)
    tape.backward(grads={states[-1].x: wp.array([g.astype(np.float32)], dtype=wp.vec3, device="cpu")})
    grad = states[0].v.grad.numpy()[0].astype(np.float64)
    # the same forward code (2%), and the trend over impact times several steps apart (5%: the
    # impact time is placed to first order in the step, so a little of the step's sawtooth is left)
    for eps, tol in ((1e-3, 0.02), (5e-2, 0.05)):
        fd = np.array([(final_position(v + eps * e[None]) - final_position(v - eps * e[None])) @ g for e in np.eye(3)])
        fd /= 2 * eps
        assert np.linalg.norm(grad - fd) <= tol * np.linalg.norm(fd)


def test_toi_ground_rollout_matches_advance_and_rests_on_the_ground():
    s = ball([[1.0, 2.0, 0.0]], requires_grad=False)
    states = s.rollout(DT, 600)
    for _ in range(600):
        s.step(DT)
    np.testing.assert_allclose(states[-1].x.numpy(), s.state.x.numpy(), atol=1e-5)
    y, vy = s.state.x.numpy()[0, 1], s.state.v.numpy()[0, 1]
    assert abs(y - 0.05) < 1e-3 and abs(vy) < 0.2  # 5 s later: resting, not sinking
