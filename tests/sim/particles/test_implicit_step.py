"""One implicit (linearised backward Euler) step of a stretched, spinning spring against the
float64 solve of ``(M - h df/dv - h^2 df/dx) dv = h (f0 + h df/dx v0)`` (Baraff & Witkin 1998)
with the full stiffness ``K_x = k_s (e e^T + max(0, 1 - l0 / l) (I - e e^T))``."""

import numpy as np
import pytest

import warpanim as wa


@pytest.mark.parametrize("stretch", [1.5, 0.7])  # stretched: transverse stiffness; compressed: none
def test_one_implicit_step_of_a_two_particle_spring_matches_the_float64_linear_solve(stretch):
    m, ks, kd, l0, h = 0.2, 500.0, 0.8, 0.3, 0.05
    x0 = np.array([[0.0, 0.0, 0.0], [l0 * stretch, 0.0, 0.0]])
    v0 = np.array([[0.1, 1.5, -0.4], [-0.2, -1.0, 0.6]])  # mostly across the spring
    s = wa.ParticleSystem(x0, v0, mass=m, radius=0.0, device="cpu")
    springs = s.add_force(wa.SpringDampers([[0, 1]], ks=ks, kd=kd, rest_length=l0))
    s.set_integrator(wa.ImplicitEuler(springs, iterations=20))
    s.step(h)
    d = x0[1] - x0[0]
    l = np.linalg.norm(d)
    e = d / l
    ee = np.outer(e, e)
    f_a = (ks * (l - l0) + kd * (v0[1] - v0[0]) @ e) * e
    Kx = ks * (ee + max(0.0, 1.0 - l0 / l) * (np.eye(3) - ee))
    K = h * kd * ee + h * h * Kx
    A = np.block([[m * np.eye(3) + K, -K], [-K, m * np.eye(3) + K]])
    rhs = np.r_[h * f_a + h * h * Kx @ (v0[1] - v0[0]), -h * f_a + h * h * Kx @ (v0[0] - v0[1])]
    v = v0 + np.linalg.solve(A, rhs).reshape(2, 3)
    err_v = np.abs(s.velocities() - v).max() / np.abs(v).max()
    err_x = np.abs(s.positions() - (x0 + h * v)).max()
    # measured 2.1e-7 / 1.5e-8 (stretched) and 1.5e-7 / 1.1e-8 (compressed), float32 CG
    assert err_v < 6.3e-7 and err_x < 4.5e-8, (err_v, err_x)
