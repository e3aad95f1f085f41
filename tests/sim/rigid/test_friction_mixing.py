"""Contact friction: unequal coefficients mix as sqrt(mu_a mu_b), and friction acts on the
contact point's velocity v + w x r (a spinning ball rolls off)."""

import numpy as np
import pytest

from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity

G = 9.81


def _system(builder, **solver):
    sys = builder.build(device="cpu")
    sys.add_force(BodyGravity())
    sys.add_constraint(ContactSolver(**solver))
    return sys


@pytest.mark.parametrize("mu_box,mu_plane", [(0.16, 0.64), (0.64, 0.16)])
def test_a_box_sliding_on_unequal_friction_stops_at_v0_squared_over_2_sqrt_mu_a_mu_b_g(mu_box, mu_plane):
    v0, h = 3.0, 0.1
    b = RigidBodyBuilder()
    b.add_box((h, h, h), x=(0, h, 0), v=(v0, 0, 0), friction=mu_box)
    sys = _system(b, plane_friction=mu_plane)
    for _ in range(90):
        sys.advance(1 / 60, substeps=8)
    mu = np.sqrt(mu_box * mu_plane)  # 0.32; max would be 0.64, min 0.16, the mean 0.4
    want = v0**2 / (2 * mu * G)
    # measured -0.22% (the discrete stop); max/min/mean are off by 50-100%
    assert sys.positions()[0][0] == pytest.approx(want, rel=0.0065)


def test_box_on_box_friction_mixes_the_two_bodies_coefficients():
    # a heavy slab resting on a frictionless plane (it slides freely) under a light box
    v0, h = 2.0, 0.1
    b = RigidBodyBuilder()
    b.add_box((h, h, h), x=(0, 3 * h, 0), v=(v0, 0, 0), friction=0.09, density=1.0)
    b.add_box((4.0, h, 4.0), x=(0, h, 0), friction=1.0, density=1.0e5)
    sys = _system(b, plane_friction=0.0)
    for _ in range(90):
        sys.advance(1 / 60, substeps=8)
    x = sys.positions()
    mu = np.sqrt(0.09 * 1.0)
    want = v0**2 / (2 * mu * G)  # the slab barely moves (mass ratio 8000)
    rel = (x[0][0] - x[1][0]) / want - 1
    assert abs(rel) < 0.009, rel  # measured -0.30%


@pytest.mark.parametrize("axis", [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.6, 0.0, 0.8)])
def test_a_spinning_ball_set_down_rolls_off_at_two_sevenths_of_its_spin_speed(axis):
    # spin about z, x and between them: both tangent rows of the contact see the w x r term
    r, w0, mu = 0.1, 30.0, 0.5
    axis = np.asarray(axis)
    b = RigidBodyBuilder()
    b.add_sphere(r, x=(0, r, 0), w=-w0 * axis, friction=mu)
    sys = _system(b, plane_friction=mu)
    for _ in range(60):
        sys.advance(1 / 60, substeps=8)
    v = sys.state.body_v.numpy()[0].astype(np.float64)
    w = sys.state.body_w.numpy()[0].astype(np.float64)
    # solid sphere: m v = J, (2/5) m r^2 (w0 - w) = J r, rolling v = w x (r up)  ->  |v| = 2/7 w0 r
    want = 2.0 / 7.0 * w0 * r * np.cross(-axis, [0.0, 1.0, 0.0])
    roll = np.cross(w, [0.0, -r, 0.0])  # the contact point's velocity is v + w x (-r up) = 0
    # measured 1.2e-6 .. 1.6e-6 and 1.6e-7 .. 1.9e-7 relative (float32); without a row's w x r term
    # the ball spins in place along that row (v = 0)
    assert np.abs(v - want).max() < 3.5e-6 * np.abs(want).max()
    assert np.abs(v + roll).max() < 6e-7 * np.abs(want).max()  # rolling without slipping
