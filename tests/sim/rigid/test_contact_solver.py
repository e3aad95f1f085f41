"""ContactSolver against closed forms and invariants (CPU): bounce heights, sliding
distance, the friction angle on a slope, stacks and a pyramid, momentum and energy
of impulses, determinism and rewind."""

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity

G = 9.81


def make(builder, gravity=True, **solver):
    sys = builder.build(device="cpu")
    if gravity:
        sys.add_force(BodyGravity())
    cs = ContactSolver(**solver)
    sys.add_constraint(cs)
    return sys, cs


def run(sys, seconds, fps=60, substeps=4):
    for _ in range(int(round(seconds * fps))):
        sys.advance(1 / fps, substeps=substeps)


def test_bounce_heights_follow_e_squared_per_bounce():
    e, h0, r = 0.8, 1.0, 0.1
    b = RigidBodyBuilder()
    b.add_sphere(r, x=(0, h0 + r, 0), restitution=e)
    sys, _ = make(b, plane_restitution=0.0, rest_speed=0.05)
    dt = 1 / 1000
    ys, vs = [], []
    for _ in range(int(3.5 / dt)):
        sys.advance(dt)
        ys.append(sys.state.body_x.numpy()[0, 1] - r)
        vs.append(sys.state.body_v.numpy()[0, 1])
    ys, vs = np.array(ys), np.array(vs)
    apex = np.flatnonzero((vs[:-1] > 0) & (vs[1:] <= 0))
    heights = ys[apex][:4]
    assert len(heights) == 4
    want = h0 * e ** (2 * np.arange(1, 5))
    # the speculative contact reverses the ball up to v dt (4 mm) above the ground: +1..3 mm an apex
    np.testing.assert_allclose(heights, want, rtol=0.04)
    np.testing.assert_allclose(heights[1:] / heights[:-1], e**2, rtol=0.015)


def test_sliding_box_stops_at_v0_squared_over_2_mu_g():
    mu, v0, h = 0.4, 3.0, 0.1
    b = RigidBodyBuilder()
    b.add_box((h, h, h), x=(0, h, 0), v=(v0, 0, 0), friction=mu)
    sys, _ = make(b, plane_friction=mu)
    run(sys, 1.5, fps=60, substeps=8)
    x = sys.positions()[0]
    want = v0**2 / (2 * mu * G)
    assert x[0] == pytest.approx(want, rel=0.02)
    assert abs(x[2]) < 1e-4 and abs(x[1] - h) < 3e-3
    assert np.linalg.norm(sys.state.body_v.numpy()[0]) < 1e-3


def _slope_box(theta, mu, seconds=1.5):
    n = np.array([-np.sin(theta), np.cos(theta), 0.0])
    h = 0.1
    b = RigidBodyBuilder()
    q = (0.0, 0.0, np.sin(theta / 2), np.cos(theta / 2))
    b.add_box((h, h, h), x=n * h, q=q, friction=mu)
    sys, _ = make(b, planes=[(n, 0.0)], plane_friction=mu)
    x0 = sys.positions()[0]
    run(sys, seconds, fps=60, substeps=8)
    down = np.array([-np.cos(theta), -np.sin(theta), 0.0])
    return float((sys.positions()[0] - x0) @ down)


def test_box_on_slope_stays_below_friction_angle_and_slides_above():
    mu = 0.5
    crit = np.arctan(mu)
    t = 1.5
    assert abs(_slope_box(crit - np.radians(4), mu, t)) < 2e-3
    theta = crit + np.radians(6)
    s = _slope_box(theta, mu, t)
    want = 0.5 * G * (np.sin(theta) - mu * np.cos(theta)) * t**2  # sliding from rest
    assert s == pytest.approx(want, rel=0.06)


def test_stack_of_five_boxes_stands_ten_seconds():
    h = 0.25
    b = RigidBodyBuilder()
    for k in range(5):
        b.add_box((h, h, h), x=(0, h + 2 * h * k, 0))
    sys, _ = make(b)
    x0 = sys.positions()
    run(sys, 10.0)
    d = sys.positions() - x0
    assert np.max(np.abs(d[:, [0, 2]])) < 5e-3  # horizontal drift (m)
    assert np.max(np.abs(d[:, 1])) < 0.012  # settles by at most the slop per layer
    assert np.max(np.abs(sys.state.body_v.numpy())) < 1e-2
    R = sys.rotations()
    assert np.min(R[:, 1, 1]) > 0.9999  # still upright


def test_pyramid_of_fifteen_boxes_stands():
    h = 0.2
    b = RigidBodyBuilder()
    for row in range(5):
        for k in range(5 - row):
            b.add_box((h, h, h), x=((k - (4 - row) / 2) * 2.05 * h, h + 2 * h * row, 0))
    sys, _ = make(b)
    assert sys.count == 15
    x0 = sys.positions()
    run(sys, 5.0)
    d = np.linalg.norm(sys.positions() - x0, axis=1)
    assert np.max(d) < 0.012
    assert np.max(np.abs(sys.state.body_v.numpy())) < 1e-2


def _momenta(sys):
    x = sys.positions()
    P = sys.state.body_P.numpy().astype(np.float64)
    L = sys.state.body_L.numpy().astype(np.float64)
    return P.sum(0), (np.cross(x, P) + L).sum(0)


def test_impulses_conserve_linear_and_angular_momentum():
    b = RigidBodyBuilder()
    b.add_box((0.3, 0.2, 0.25), x=(-0.6, 0.05, 0.1), q=(0.1, 0.3, 0.2, 0.9), v=(2, 0, 0), w=(0, 1, 0), friction=0.8)
    b.add_box((0.2, 0.3, 0.2), x=(0.2, -0.1, 0), q=(0.3, -0.1, 0.2, 0.9), v=(-1, 0.2, 0), mass=3.0, friction=0.8)
    b.add_sphere(0.2, x=(0.1, 0.6, 0.05), v=(0, -2, 0), friction=0.8, restitution=0.5)
    sys, cs = make(b, gravity=False, planes=[])
    P0, L0 = _momenta(sys)
    touched = 0
    for _ in range(60):
        sys.advance(1 / 240)
        touched += cs.count
    P1, L1 = _momenta(sys)
    assert touched > 10  # they really collided
    np.testing.assert_allclose(P1, P0, atol=1e-4 * np.linalg.norm(P0))
    np.testing.assert_allclose(L1, L0, atol=2e-4 * max(np.linalg.norm(L0), 1.0))


def _two_spheres(e, offset=0.0):
    b = RigidBodyBuilder()
    b.add_sphere(0.2, x=(-0.5, 0, 0), v=(2, 0, 0), restitution=e, friction=0.0)
    b.add_sphere(0.2, x=(0.5, offset, 0), v=(0, 0, 0), restitution=e, friction=0.0)
    sys, _ = make(b, gravity=False, planes=[], rest_speed=0.0)
    for _ in range(120):
        sys.advance(1 / 240)
    return sys


def test_equal_spheres_head_on_swap_velocities():
    v = _two_spheres(1.0).state.body_v.numpy()
    np.testing.assert_allclose(v, [[0, 0, 0], [2, 0, 0]], atol=2e-3)


def test_elastic_impulses_conserve_kinetic_energy():
    b = RigidBodyBuilder()
    b.add_sphere(0.2, x=(-0.5, 0, 0), v=(2, 0.3, 0), restitution=1.0, friction=0.0)
    b.add_sphere(0.3, x=(0.5, 0.15, 0), v=(-0.5, 0, 0.2), restitution=1.0, friction=0.0, mass=5.0)
    b.add_box((0.2, 0.2, 0.2), x=(0.0, 1.0, 0), v=(0.2, -2, 0), restitution=1.0, friction=0.0)
    sys, cs = make(b, gravity=False, planes=[], rest_speed=0.0)
    E0 = sys.kinetic_energy().sum()
    hits = 0
    for _ in range(240):
        sys.advance(1 / 240)
        hits += cs.count
    assert hits > 0
    assert sys.kinetic_energy().sum() == pytest.approx(E0, rel=5e-3)
    # and a perfectly inelastic head-on hit keeps half of it
    v = _two_spheres(0.0).state.body_v.numpy()
    np.testing.assert_allclose(v, [[1, 0, 0], [1, 0, 0]], atol=2e-3)


def _random_pile(seed=3, n=40):
    rng = np.random.default_rng(seed)
    b = RigidBodyBuilder()
    for k in range(n):
        x = rng.uniform([-1, 0.3, -1], [1, 3, 1])
        q = rng.normal(size=4)
        kind = k % 3
        if kind == 0:
            b.add_box(rng.uniform(0.08, 0.2, 3), x=x, q=q)
        elif kind == 1:
            b.add_sphere(rng.uniform(0.08, 0.2), x=x, restitution=0.3)
        else:
            b.add_capsule(rng.uniform(0.05, 0.12), rng.uniform(0.05, 0.2), x=x, q=q)
    return b


def test_pile_is_deterministic_and_rewinds_bit_for_bit():
    runs = []
    for _ in range(2):
        sys, _ = make(_random_pile())
        run(sys, 0.5)
        runs.append(sys.positions())
    assert np.array_equal(runs[0], runs[1])
    sys, _ = make(_random_pile())
    run(sys, 0.3)
    saved = sys.state.copy()
    run(sys, 0.3)
    a = sys.positions()
    sys.state.assign(saved)
    run(sys, 0.3)
    assert np.array_equal(sys.positions(), a)


def test_random_pile_settles_above_the_ground():
    sys, cs = make(_random_pile(5, 60))
    run(sys, 3.0)
    x = sys.positions()
    assert np.all(np.isfinite(x))
    assert np.min(x[:, 1]) > 0.03
    # the boxes rest (spheres and capsules may roll on: no rolling resistance), nothing sinks
    speed = np.linalg.norm(sys.state.body_v.numpy(), axis=1)
    assert np.percentile(speed[0::3], 90) < 0.02
    r = sys.model.shape_size_host[1::3, 0]
    assert np.all(x[1::3, 1] > r - 0.01)
    c = cs.impulses()
    assert np.min(c["sep"]) > -0.02


def test_contact_solver_refuses_bad_settings():
    with pytest.raises(ValidationError, match="iterations"):
        ContactSolver(iterations=0)
    with pytest.raises(ValidationError, match="plane 0"):
        b = RigidBodyBuilder()
        b.add_sphere(0.1)
        make(b, planes=[((0, 0, 0), 0.0)])
    with pytest.raises(ValidationError, match="joints must be BallJoints"):
        ContactSolver(joints=[(0, 1)])
