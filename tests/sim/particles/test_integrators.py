"""Integrators and gravity/drag against closed forms."""

import math

import numpy as np
import pytest

import warpanim as wa

G = 9.81


def _drop(integrator, h, steps, v0=(1.0, 2.0, 0.0)):
    s = wa.ParticleSystem([[0.0, 100.0, 0.0]], [v0], mass=2.0, radius=0.0, integrator=integrator, device="cpu")
    s.add_force(wa.Gravity((0.0, -G, 0.0)))
    s.advance(h * steps, substeps=steps)
    return s.positions()[0].astype(np.float64)


@pytest.mark.parametrize("integrator,sign", [("symplectic", +1.0), ("euler", -1.0)])
def test_free_fall_error_is_half_g_t_dt_with_the_integrators_sign(integrator, sign):
    t, v0y = 1.0, 2.0
    exact = 100.0 + v0y * t - 0.5 * G * t * t
    errs = []
    for steps in (50, 100, 200):
        h = t / steps
        y = _drop(integrator, h, steps)[1]
        # symplectic Euler ends at exact - g t h / 2, forward Euler at exact + g t h / 2
        discrete = exact - sign * 0.5 * G * t * h
        assert y == pytest.approx(discrete, abs=2e-4)
        errs.append(abs(y - exact))
    # first order: halving dt halves the error
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.02)
    assert errs[1] / errs[2] == pytest.approx(2.0, rel=0.04)
    assert _drop(integrator, 0.01, 100)[0] == pytest.approx(1.0, abs=1e-5)  # x = v0x t


def test_drag_reaches_terminal_velocity_and_follows_tanh():
    m, r, rho, cd = 0.05, 0.05, 1.225, 0.47
    area = math.pi * r * r
    vt = math.sqrt(2 * m * G / (rho * cd * area))
    s = wa.ParticleSystem([[0.0, 0.0, 0.0]], mass=m, radius=r, device="cpu")
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(density=rho, cd=cd))
    t = 0.0
    for _ in range(130):
        s.advance(0.05, substeps=50)
        t += 0.05
        v = -s.velocities()[0, 1]
        assert v == pytest.approx(vt * math.tanh(G * t / vt), rel=0.01)
    assert t > 3 * vt / G  # well past the knee
    assert -s.velocities()[0, 1] == pytest.approx(vt, rel=0.01)


def test_wind_drag_decays_relative_speed_as_one_over_one_plus_k_u0_t():
    # quadratic drag alone: du/dt = -k u^2, k = rho c_d a / (2 m)  =>  u(t) = u0 / (1 + k u0 t)
    m, r, rho, cd = 0.01, 0.05, 1.225, 0.47
    k = rho * cd * math.pi * r * r / (2 * m)
    wind = np.array([3.0, 0.0, -1.0])
    u0 = np.linalg.norm(wind)
    s = wa.ParticleSystem([[0.0, 0.0, 0.0]], mass=m, radius=r, device="cpu")
    drag = s.add_force(wa.Drag(density=rho, cd=cd))
    drag.set_wind(wind)
    for i in range(1, 11):
        s.advance(1.0, substeps=1000)
        u = wind - s.velocities()[0].astype(np.float64)
        assert np.linalg.norm(u) == pytest.approx(u0 / (1 + k * u0 * i), rel=0.005)
        np.testing.assert_allclose(u / np.linalg.norm(u), wind / u0, atol=1e-5)  # along the wind


def _orbit_angle_period(steps_per_orbit, orbits):
    # two bodies, m1 = m2 = 1/2 (M = 1), separation a = 1, G = 1: T = 2 pi sqrt(a^3 / (G M)) = 2 pi
    x = [[-0.5, 0, 0], [0.5, 0, 0]]
    v = [[0, 0, -0.5], [0, 0, 0.5]]
    s = wa.ParticleSystem(x, v, mass=0.5, radius=0.0, device="cpu")
    s.add_force(wa.NBodyGravity(G=1.0))
    h = 2 * math.pi / steps_per_orbit
    chunk = 20
    angle, prev, t = 0.0, 0.0, 0.0
    target = orbits * 2 * math.pi
    while True:
        s.advance(h * chunk, substeps=chunk)
        p = s.positions().astype(np.float64)
        d = p[1] - p[0]
        a = math.atan2(d[2], d[0])
        da = (a - prev + math.pi) % (2 * math.pi) - math.pi
        if angle + da >= target:  # interpolate the crossing inside this chunk
            return (t + h * chunk * (target - angle) / da) / orbits, s
        angle += da
        prev = a
        t += h * chunk


def test_two_body_kepler_orbit_has_period_two_pi():
    period, s = _orbit_angle_period(steps_per_orbit=2000, orbits=10)
    assert period == pytest.approx(2 * math.pi, rel=0.005)
    p = s.positions().astype(np.float64)
    assert np.linalg.norm(p[1] - p[0]) == pytest.approx(1.0, rel=0.01)  # still circular


def test_spring_mass_oscillates_with_period_two_pi_sqrt_m_over_k():
    m, k = 2.0, 50.0
    expected = 2 * math.pi * math.sqrt(m / k)
    s = wa.ParticleSystem([[0, 0, 0], [1.2, 0, 0]], mass=m, radius=0.0, pinned=[True, False], device="cpu")
    s.add_force(wa.SpringDampers([[0, 1]], ks=k, kd=0.0, rest_length=1.0))
    h, chunk = 1e-4, 10
    xs = []
    for _ in range(int(4 * expected / (h * chunk))):
        s.advance(h * chunk, substeps=chunk)
        xs.append(s.positions()[1, 0] - 1.0)
    xs = np.array(xs)
    t = (np.arange(len(xs)) + 1) * h * chunk
    up = np.flatnonzero((xs[:-1] < 0) & (xs[1:] >= 0))
    tc = t[up] + (t[up + 1] - t[up]) * (-xs[up] / (xs[up + 1] - xs[up]))
    assert len(tc) >= 3
    assert np.diff(tc).mean() == pytest.approx(expected, rel=0.002)
    assert np.abs(xs).max() == pytest.approx(0.2, rel=0.01)  # undamped: amplitude kept
    np.testing.assert_array_equal(s.positions()[0], [0, 0, 0])  # the pin holds


def test_spring_only_system_conserves_momentum():
    rng = np.random.default_rng(3)
    n, m = 200, 800
    x = rng.uniform(-1, 1, (n, 3))
    v = rng.normal(0, 1, (n, 3))
    mass = rng.uniform(0.5, 2.0, n)
    pairs = rng.integers(0, n, (m, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    s = wa.ParticleSystem(x, v, mass=mass, radius=0.0, device="cpu")
    s.add_force(
        wa.SpringDampers(
            pairs, ks=rng.uniform(10, 100, len(pairs)), kd=0.5, rest_length=rng.uniform(0.2, 1.0, len(pairs))
        )
    )
    p0 = (mass[:, None] * v).sum(0)
    scale = (mass[:, None] * np.abs(v)).sum()
    for _ in range(20):
        s.advance(0.01, substeps=10)
    p1 = (mass[:, None] * s.velocities().astype(np.float64)).sum(0)
    assert np.abs(p1 - p0).max() < 2e-5 * scale
    assert not np.allclose(s.velocities(), v, atol=0.1)  # the springs did act


def test_spring_damper_force_matches_the_course_formula():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (2, 3))
    v = rng.normal(0, 1, (2, 3))
    ks, kd, l0 = 40.0, 3.0, 0.7
    s = wa.ParticleSystem(x, v, radius=0.0, device="cpu")
    s.add_force(wa.SpringDampers([[0, 1]], ks=ks, kd=kd, rest_length=l0))
    s.step(1e-3)
    f = s.state.f.numpy().astype(np.float64)
    d = x[1] - x[0]
    length = np.linalg.norm(d)
    e = d / length
    fsd = -ks * (l0 - length) - kd * np.dot(v[0] - v[1], e)
    np.testing.assert_allclose(f[0], fsd * e, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(f[1], -fsd * e, rtol=1e-5, atol=1e-5)


def test_nbody_forces_match_float64_numpy_with_softening():
    rng = np.random.default_rng(1)
    n, Gc, eps = 64, 0.7, 0.05
    x = rng.uniform(-1, 1, (n, 3))
    mass = rng.uniform(0.1, 1.0, n)
    s = wa.ParticleSystem(x, mass=mass, radius=0.0, device="cpu")
    s.add_force(wa.NBodyGravity(G=Gc, softening=eps))
    s.step(1e-6)
    d = x[None, :, :] - x[:, None, :]
    r2 = (d * d).sum(-1) + eps * eps
    np.fill_diagonal(r2, np.inf)
    ref = Gc * mass[:, None] * ((mass[None, :] / r2**1.5)[..., None] * d).sum(1)
    f = s.state.f.numpy().astype(np.float64)
    np.testing.assert_allclose(f, ref, rtol=1e-4, atol=1e-4 * np.abs(ref).max())
    assert np.abs(f.sum(0)).max() < 1e-4 * np.abs(f).sum()  # Newton's third law


def test_graph_replay_matches_launching_each_step():
    def make():
        rng = np.random.default_rng(5)
        s = wa.ParticleSystem(rng.uniform(0, 1, (300, 3)), rng.normal(0, 2, (300, 3)), radius=0.01, device="cpu")
        s.add_force(wa.Gravity())
        s.add_force(wa.Drag())
        s.add_constraint(wa.Box((0, 0, 0), (1, 1, 1), restitution=0.6, friction=0.2))
        return s

    a, b = make(), make()
    for _ in range(10):
        a.advance(1 / 24, substeps=8, graph=True)
        b.advance(1 / 24, substeps=8, graph=False)
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.velocities(), b.velocities())
    assert a.step_count == b.step_count == 80


def test_state_copy_rewinds_and_replays_identically():
    s = wa.ParticleSystem([[0, 1, 0], [1, 2, 0]], [[1, 0, 0], [0, 0, 1]], device="cpu")
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Ground(restitution=0.5))
    saved = s.state.copy()
    s.advance(0.5, substeps=20)
    first = s.positions().copy()
    s.state.assign(saved)
    s.advance(0.5, substeps=20)
    np.testing.assert_array_equal(s.positions(), first)
