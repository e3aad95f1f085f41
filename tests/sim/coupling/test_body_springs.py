"""A body-particle spring's force against the float64 spring-damper formula, the damping on the
relative velocity of the particle and the body point ``v + w x r``."""

import numpy as np
from scipy.spatial.transform import Rotation

import warpanim as wa
from warpanim.sim.coupling.body_springs import BodyParticleSprings
from warpanim.sim.rigid.bodies import RigidBodyBuilder


def test_the_spring_force_on_a_particle_tied_to_a_spinning_body_is_the_course_formula():
    q = Rotation.from_euler("xyz", [0.3, -0.5, 1.1]).as_quat()  # xyzw
    b = RigidBodyBuilder()
    b.add_box((0.2, 0.1, 0.15), density=500.0, x=(0.1, 1.0, -0.2), q=q, v=(0.5, -0.3, 0.2), w=(3.0, -2.0, 5.0))
    bodies = b.build(device="cpu")
    xp, vp = np.array([[0.6, 1.4, 0.1]]), np.array([[-0.4, 0.7, 0.3]])
    particles = wa.ParticleSystem(xp, vp, device="cpu")
    ks, kd, l0, point = 300.0, 4.0, 0.25, np.array([0.15, 0.05, -0.1])
    tie = BodyParticleSprings(bodies, particles, [0], [point], [0], ks=ks, kd=kd, rest_length=l0)
    particles.state.f.zero_()
    tie.on_particles.apply(particles.model, particles.state)
    got = particles.state.f.numpy()[0].astype(np.float64)
    X, V, W = (getattr(bodies.state, k).numpy()[0].astype(np.float64) for k in ("body_x", "body_v", "body_w"))
    r = Rotation.from_quat(bodies.orientations()[0]).apply(point)
    d = xp[0] - (X + r)
    l = np.linalg.norm(d)
    e = d / l
    rel = vp[0] - (V + np.cross(W, r))
    want = (-ks * (l - l0) - kd * rel @ e) * e  # CSE169 spring-damper on the particle
    err = np.abs(got - want).max() / np.abs(want).max()
    # measured 8.1e-8 (float32); damping on v_p - v_body alone (no w x r) is 1.7% off here
    assert err < 2.4e-7, err
