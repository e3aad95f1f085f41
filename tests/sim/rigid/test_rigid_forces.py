"""Forces on bodies against closed forms: drag's terminal velocity and tanh approach,
angular damping's exponential decay, face aerodynamics (terminal velocity of a flat
plate, the windward faces only, damping torque), and springs between body points and
particles (equilibrium stretch, period, momentum of a free pair)."""

import math

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.sim.coupling.body_springs import BodyParticleSprings, advance_together
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.forces import BodyAero, BodyDrag, BodyGravity

G, RHO = 9.81, 1.225


def test_drag_terminal_velocity_and_tanh_profile():
    r, m, cd = 0.1, 0.5, 0.47
    b = RigidBodyBuilder()
    b.add_sphere(r, mass=m, x=(0, 1000, 0))
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    s.add_force(BodyDrag(density=RHO, cd=cd))
    vt = math.sqrt(2 * m * G / (RHO * cd * math.pi * r * r))
    for t in (1.0, 2.0, 4.0):
        s.advance(t - s.time, int(round((t - s.time) * 1000)))
        assert -s.state.body_v.numpy()[0, 1] == pytest.approx(vt * math.tanh(G * t / vt), rel=2e-3)
    s.advance(30.0, 3000)
    assert -s.state.body_v.numpy()[0, 1] == pytest.approx(vt, rel=1e-4)


def test_angular_damping_decays_exponentially():
    b = RigidBodyBuilder()
    b.add_sphere(0.5, mass=2.0, w=(0, 3.0, 0))
    s = b.build(device="cpu")
    c = 0.2
    s.add_force(BodyDrag(density=0.0, angular=c))
    I = 0.4 * 2.0 * 0.25
    s.advance(1.0, 1000)
    assert s.state.body_w.numpy()[0, 1] == pytest.approx(3.0 * math.exp(-c / I * 1.0), rel=1e-3)


def test_flat_plate_falls_at_the_face_aero_terminal_velocity_without_turning():
    hx, hz, m, cd = 0.3, 0.2, 0.2, 1.2
    b = RigidBodyBuilder()
    b.add_box((hx, 0.01, hz), mass=m, x=(0, 500, 0))
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    s.add_force(BodyAero(density=RHO, cd=cd))
    s.advance(20.0, 4000)
    vt = math.sqrt(2 * m * G / (RHO * cd * 4 * hx * hz))  # only the bottom face meets the flow
    assert -s.state.body_v.numpy()[0, 1] == pytest.approx(vt, rel=1e-3)
    np.testing.assert_allclose(s.orientations()[0], [0, 0, 0, 1], atol=1e-4)  # float32 sums only


def test_face_aero_in_wind_loads_the_windward_faces_only():
    u, cd = 5.0, 1.1
    # a unit cube turned 45 degrees about y: two faces meet the wind at 45 degrees
    q = [0.0, math.sin(math.pi / 8), 0.0, math.cos(math.pi / 8)]
    b = RigidBodyBuilder()
    b.add_box((0.5, 0.5, 0.5), mass=1.0, q=q)
    b.add_box((0.5, 0.5, 0.5), mass=1.0, x=(5, 0, 0))
    s = b.build(device="cpu")
    aero = s.add_force(BodyAero(density=RHO, cd=cd, wind=(u, 0, 0)))
    s.solver.begin_step(s.model, s.state)
    aero.apply(s.model, s.state)
    f = s.state.body_f.numpy().astype(float)
    t = s.state.body_t.numpy().astype(float)
    # each face: 1/2 rho cd a0 |u| (u.n) along -n, u.n = u cos 45; the z parts cancel
    fx = 2 * 0.5 * RHO * cd * 1.0 * u * (u * math.cos(math.pi / 4)) * math.cos(math.pi / 4)
    np.testing.assert_allclose(f[0], [fx, 0, 0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(f[1], [0.5 * RHO * cd * u * u, 0, 0], rtol=1e-5)  # one face, head on
    np.testing.assert_allclose(t, 0.0, atol=1e-5)  # loads through the centre: no torque


def test_face_aero_damps_spin():
    b = RigidBodyBuilder()
    b.add_box((0.5, 0.05, 0.2), mass=0.5, w=(0, 4.0, 0))
    s = b.build(device="cpu")
    s.add_force(BodyAero(density=RHO, cd=1.0))
    w = [s.state.body_w.numpy()[0, 1]]
    for _ in range(4):
        s.advance(0.5, 100)
        w.append(s.state.body_w.numpy()[0, 1])
    assert np.all(np.diff(w) < 0) and w[-1] > 0  # slows, never reverses


def _hang(ks=200.0, kd=0.0, m=2.0, offset=(0.0, 0.0, 0.0)):
    p = wa.ParticleSystem([[0.0, 5.0, 0.0]], mass=1.0, pinned=[True], device="cpu")
    b = RigidBodyBuilder()
    b.add_sphere(0.1, mass=m, x=np.array([0.0, 4.0, 0.0]) - offset)
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    springs = BodyParticleSprings(s, p, [0], [offset], [0], ks=ks, kd=kd, rest_length=1.0)
    p.add_force(springs.on_particles)
    s.add_force(springs.on_bodies)
    return s, p


def test_body_on_a_spring_from_a_particle_oscillates_with_the_closed_form_period():
    ks, m = 200.0, 2.0
    s, p = _hang(ks=ks, m=m)
    ys, h = [], 1e-3
    for _ in range(3000):
        advance_together([p, s], h)
        ys.append(s.positions()[0, 1])
    ys = np.array(ys)
    # y(t) = 4 - (m g / k)(1 - cos wt): starts at rest at the unstretched length
    t = h * np.arange(1, 3001)
    w = math.sqrt(ks / m)
    np.testing.assert_allclose(ys, 4.0 - m * G / ks * (1 - np.cos(w * t)), atol=2e-3)
    np.testing.assert_allclose(p.positions()[0], [0, 5, 0])  # the pinned particle holds


def test_damped_spring_settles_at_the_static_stretch_and_offset_point_hangs_below():
    s, p = _hang(ks=500.0, kd=20.0, offset=(0.3, 0.0, 0.0))
    s.add_force(BodyDrag(cd=1.0, area=20.0, angular=0.5))  # settles the swing; no force at rest
    advance_together([p, s], 30.0, 15000)
    pt = s.positions()[0] + s.rotations()[0] @ np.array([0.3, 0.0, 0.0])
    # the attachment point hangs straight below the particle, stretched by m g / k
    np.testing.assert_allclose(pt, [0.0, 5.0 - 1.0 - 2.0 * G / 500.0, 0.0], atol=2e-3)
    assert s.positions()[0, 0] == pytest.approx(0.0, abs=2e-3)  # and the centre of mass below it


def test_free_body_and_particle_on_a_spring_keep_their_momentum():
    p = wa.ParticleSystem([[1.5, 0.0, 0.0]], [[0.0, 1.0, 0.0]], mass=0.5, device="cpu")
    b = RigidBodyBuilder()
    b.add_box((0.2, 0.2, 0.2), mass=1.0, v=(0.0, -0.5, 0.2))
    s = b.build(device="cpu")
    sp = BodyParticleSprings(s, p, [0], [[0.2, 0.1, 0.0]], [0], ks=50.0, kd=0.5)
    p.add_force(sp.on_particles)
    s.add_force(sp.on_bodies)
    P0 = 0.5 * p.velocities()[0] + s.state.body_P.numpy()[0]
    advance_together([p, s], 2.0, 2000)
    P1 = 0.5 * p.velocities()[0].astype(float) + s.state.body_P.numpy()[0]
    np.testing.assert_allclose(P1, P0, atol=1e-5)  # equal and opposite forces
    assert np.abs(s.state.body_w.numpy()[0]).max() > 0.01  # the offset point made it spin


def test_spring_sides_must_join_their_own_systems():
    s, p = _hang()
    sp = BodyParticleSprings(s, p, [0], [[0, 0, 0]], [0])
    with pytest.raises(ValidationError, match="on_bodies must be added to the bodies"):
        p.add_force(sp.on_bodies)
    with pytest.raises(ValidationError, match="particle"):
        BodyParticleSprings(s, p, [0], [[0, 0, 0]], [3])
