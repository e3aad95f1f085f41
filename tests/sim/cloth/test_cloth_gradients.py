"""Cloth rollouts on a tape: springs, aerodynamic triangles and the ground, against finite differences."""

import numpy as np
import pytest
import warp as wp

import warpanim as wa

DT = 1.0 / 240.0
STEPS = 40


def flag(requires_grad=True, wind=(3.0, 0.0, 1.0), cd=1.2, ks=(40.0, 10.0, 1.0), field=None, ground=True):
    mesh = wa.ClothMesh.grid_mesh(4, 4, size=(0.5, 0.5), center=(0.0, 0.3, 0.0), axes="xy")
    system, springs = wa.make_cloth(
        mesh, mass=0.5, ks=ks, kd=(0.1, 0.05, 0.01), pinned=[0, 4], device="cpu", requires_grad=requires_grad
    )
    system.add_force(wa.Gravity())
    aero = system.add_force(wa.AeroTriangles(mesh.triangles, cd=cd, wind=field or wa.ConstantWind(wind)))
    if ground:
        system.add_constraint(wa.Ground(restitution=0.0, friction=0.5))
    return system, springs, aero


def run(system, g):
    return float((system.rollout(DT, STEPS)[-1].x.numpy().astype(np.float64) * g).sum())


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cloth_gradient_to_initial_velocity_matches_central_differences(seed):
    # no ground here: a cloth resting on it sits on contact events (stick/slip, touch/leave) that
    # a finite difference may straddle; contact gradients are checked in tests/sim/test_rollout.py
    rng = np.random.default_rng(seed)
    system, _, _ = flag(ground=False)
    n = system.count
    v0 = rng.normal(size=(n, 3)) * 0.5
    g = rng.normal(size=(n, 3))
    system.state.v.assign(v0.astype(np.float32))
    with wp.Tape() as tape:
        states = system.rollout(DT, STEPS)
    tape.backward(grads={states[-1].x: wp.array(g.astype(np.float32), dtype=wp.vec3, device="cpu")})
    grad = states[0].v.grad.numpy().astype(np.float64)

    def loss(v):
        s, _, _ = flag(ground=False)
        s.state.v.assign(v.astype(np.float32))
        return run(s, g)

    for _ in range(3):
        u = rng.normal(size=(n, 3))
        fd = (loss(v0 + 1e-3 * u) - loss(v0 - 1e-3 * u)) / 2e-3
        assert (grad * u).sum() == pytest.approx(fd, rel=0.02, abs=0.01 * np.linalg.norm(grad) * np.linalg.norm(u))


def test_cloth_gradients_reach_stiffness_drag_coefficient_and_wind():
    rng = np.random.default_rng(3)
    system, springs, aero = flag(ground=False)
    g = rng.normal(size=(system.count, 3))
    with wp.Tape() as tape:
        states = system.rollout(DT, STEPS)
    tape.backward(grads={states[-1].x: wp.array(g.astype(np.float32), dtype=wp.vec3, device="cpu")})
    g_cd = float(aero.cd_array.grad.numpy()[0])
    g_wind = aero.wind.grad.numpy()[0].astype(np.float64)
    kind = springs.kind
    g_ks = np.array([springs.ks.grad.numpy()[kind == k].sum() for k in range(3)], dtype=np.float64)
    fd_cd = (run(flag(cd=1.3, ground=False)[0], g) - run(flag(cd=1.1, ground=False)[0], g)) / 0.2
    assert g_cd == pytest.approx(fd_cd, rel=0.02)
    wind = [run(flag(wind=(3.0 + h, 0.0, 1.0), ground=False)[0], g) for h in (0.2, -0.2)]
    assert g_wind[0] == pytest.approx((wind[0] - wind[1]) / 0.4, rel=0.02)
    ks = [run(flag(ks=(40.0 + h, 10.0, 1.0), ground=False)[0], g) for h in (2.0, -2.0)]
    assert g_ks[0] == pytest.approx((ks[0] - ks[1]) / 4.0, rel=0.02)


def test_cloth_rollout_matches_advance_and_gusts_are_refused():
    system, _, _ = flag(requires_grad=False)
    states = system.rollout(DT, STEPS)
    for _ in range(STEPS):
        system.step(DT)
    np.testing.assert_allclose(states[-1].x.numpy(), system.state.x.numpy(), atol=1e-5)
    gusty, _, _ = flag(field=wa.GustWind())
    with pytest.raises(wa.GradientError, match="AeroTriangles"):
        gusty.rollout(DT, 2)
    implicit = wa.make_cloth(wa.ClothMesh.grid_mesh(3, 3), integrator="implicit", device="cpu", requires_grad=True)[0]
    with pytest.raises(wa.GradientError, match="ImplicitEuler"):
        implicit.rollout(DT, 2)


def test_drag_coefficient_recovered_from_a_target_drape_within_1_percent():
    steps = 120
    target = flag(cd=1.2)[0].rollout(DT, steps)[-1].x.numpy().astype(np.float64)  # the hidden value
    cd, iterations = 0.6, 0
    while iterations < 30:
        system, _, aero = flag(cd=cd)
        with wp.Tape() as tape:
            states = system.rollout(DT, steps)
        err = states[-1].x.numpy().astype(np.float64) - target
        tape.backward(grads={states[-1].x: wp.array((2.0 * err).astype(np.float32), dtype=wp.vec3, device="cpu")})
        step = 3.0 * float(aero.cd_array.grad.numpy()[0])  # gradient descent on |x_T - target|^2
        cd -= step
        iterations += 1
        if abs(step) < 1e-4:
            break
    assert cd == pytest.approx(1.2, rel=0.01) and iterations < 30  # measured: 5 iterations to 0.1%


def test_hair_rollout_gradient_matches_central_differences():
    rng = np.random.default_rng(11)

    def strands(v):
        system, _, _ = wa.make_hair(
            [[0.0, 1.0, 0.0], [0.1, 1.0, 0.0]],
            [[1.0, -0.2, 0.0]] * 2,
            0.2,
            segments=4,
            mass=0.01,
            ks=(20.0, 0.5),
            device="cpu",
            requires_grad=True,
        )
        system.add_force(wa.Gravity())
        system.add_force(wa.Drag(cd=1.0))
        system.state.v.assign(v.astype(np.float32))
        return system

    n = strands(np.zeros((10, 3))).count
    v0 = rng.normal(size=(n, 3)) * 0.3
    g = rng.normal(size=(n, 3))
    with wp.Tape() as tape:
        states = strands(v0).rollout(DT, STEPS)
    tape.backward(grads={states[-1].x: wp.array(g.astype(np.float32), dtype=wp.vec3, device="cpu")})
    grad = states[0].v.grad.numpy().astype(np.float64)
    for _ in range(3):
        u = rng.normal(size=(n, 3))
        fd = (run(strands(v0 + 1e-3 * u), g) - run(strands(v0 - 1e-3 * u), g)) / 2e-3
        assert abs((grad * u).sum() - fd) <= 0.01 * np.linalg.norm(grad) * np.linalg.norm(u)
