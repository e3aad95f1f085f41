"""Ground, oriented planes and boxes: restitution and Coulomb friction against closed forms."""

import math

import numpy as np
import pytest

import warpanim as wa

G = 9.81


def test_bounce_heights_follow_e_to_the_2n():
    e, h0 = 0.8, 1.0
    s = wa.ParticleSystem([[0.0, h0, 0.0]], radius=0.0, device="cpu")
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Ground(restitution=e, friction=0.0))
    ys = []
    for _ in range(3000):
        s.advance(1e-3, substeps=10)
        ys.append(s.positions()[0, 1])
    ys = np.array(ys)
    apex = np.flatnonzero((ys[1:-1] > ys[:-2]) & (ys[1:-1] >= ys[2:]) & (ys[1:-1] > 1e-3)) + 1
    heights = ys[apex][:4]
    assert len(heights) == 4
    for n, hgt in enumerate(heights, start=1):
        assert hgt == pytest.approx(e ** (2 * n) * h0, rel=0.01)


def test_block_sliding_under_friction_stops_at_v0_squared_over_2_mu_g():
    v0, mu = 3.0, 0.5
    s = wa.ParticleSystem([[0.0, 0.0, 0.0]], [[v0, 0.0, 0.0]], radius=0.0, device="cpu")
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Ground(restitution=0.0, friction=mu))
    s.advance(1.0, substeps=2000)  # stops after v0 / (mu g) = 0.61 s
    assert s.velocities()[0, 0] == 0.0  # static friction holds it once stopped
    assert s.positions()[0, 0] == pytest.approx(v0 * v0 / (2 * mu * G), rel=0.005)
    assert abs(s.positions()[0, 1]) < 1e-5  # stays on the ground


def _incline(theta, mu_s, mu_d):
    n = (-math.sin(theta), math.cos(theta), 0.0)
    s = wa.ParticleSystem([[0.0, 0.0, 0.0]], radius=0.0, device="cpu")
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Plane(normal=n, point=(0, 0, 0), restitution=0.0, friction=mu_d, static_friction=mu_s))
    return s


def test_block_on_an_incline_accelerates_at_g_sin_minus_mu_cos():
    theta, mu = math.radians(35), 0.3
    s = _incline(theta, mu, mu)
    t = 1.0
    s.advance(t, substeps=4000)
    down = np.array([-math.cos(theta), -math.sin(theta), 0.0])
    travelled = float(np.dot(s.positions()[0], down))
    a = G * (math.sin(theta) - mu * math.cos(theta))
    assert travelled == pytest.approx(0.5 * a * t * t, rel=0.01)


def test_static_friction_holds_a_block_on_a_shallow_incline():
    theta = math.radians(20)  # tan = 0.36 < mu_s
    s = _incline(theta, mu_s=0.5, mu_d=0.3)
    s.advance(2.0, substeps=2000)
    assert np.linalg.norm(s.positions()[0]) < 1e-5
    assert np.linalg.norm(s.velocities()[0]) < 1e-5


def test_box_keeps_particles_inside_and_inelastic_walls_lose_energy():
    rng = np.random.default_rng(2)
    n, r = 400, 0.02
    x = rng.uniform(0.1, 0.9, (n, 3))
    v = rng.normal(0, 5, (n, 3))
    s = wa.ParticleSystem(x, v, radius=r, device="cpu")
    s.add_constraint(wa.Box((0, 0, 0), (1, 1, 1), restitution=0.7, friction=0.1))
    ke0 = 0.5 * (v**2).sum()
    prev = ke0
    for _ in range(20):
        s.advance(0.05, substeps=10)
        p = s.positions()
        assert p.min() >= r - 1e-6 and p.max() <= 1 - r + 1e-6
        ke = 0.5 * (s.velocities().astype(np.float64) ** 2).sum()
        assert ke <= prev + 1e-6 * ke0  # no wall adds energy
        prev = ke
    assert prev < 0.5 * ke0


def test_elastic_box_without_friction_conserves_speed():
    s = wa.ParticleSystem([[0.5, 0.5, 0.5]], [[3.0, -2.0, 1.0]], radius=0.05, device="cpu")
    s.add_constraint(wa.Box((0, 0, 0), (1, 1, 1), restitution=1.0, friction=0.0))
    s.advance(3.0, substeps=3000)
    assert np.linalg.norm(s.velocities()[0]) == pytest.approx(math.sqrt(14.0), rel=1e-5)
