"""A particle hitting a plane with restitution and friction together: the closed-form impulse."""

import numpy as np
import pytest
import warp as wp

from warpanim.kernels.sim.particles.constraints import plane_contact


def _hit(v, e, mu_s, mu_d, dt=1e-3):
    arr = lambda a, t: wp.array(np.asarray(a), dtype=t, device="cpu")  # noqa: E731
    x = arr([[0.3, 0.049, -0.2]], wp.vec3)  # 1 mm into the plane y = 0 for radius 0.05
    vel = arr([v], wp.vec3)
    wp.launch(
        plane_contact,
        1,
        inputs=[
            x,
            vel,
            arr([0.05], float),
            arr([1], wp.int32),
            arr([1.0], float),
            wp.vec3(0, 1, 0),
            0.0,
            e,
            mu_s,
            mu_d,
            0.01,
            dt,
        ],  # fmt: skip
        device="cpu",
    )
    return x.numpy()[0].astype(np.float64), vel.numpy()[0].astype(np.float64)


@pytest.mark.parametrize("e", [0.0, 0.5, 0.9])
def test_restitution_and_dynamic_friction_together_follow_the_impulse_j_n_equal_minus_1_plus_e_v_n(e):
    v = np.array([3.0, -2.0, 1.0])
    mu_s, mu_d = 0.1, 0.3
    x, out = _hit(v, e, mu_s, mu_d)
    jn = (1 + e) * 2.0
    vt = np.array([3.0, 0.0, 1.0])
    want_t = vt * (1 - mu_d * jn / np.linalg.norm(vt))
    want = want_t + [0.0, e * 2.0, 0.0]
    # measured 1.1e-7 and 2.0e-8 (float32); -v_n instead of -(1+e) v_n leaves 0.3 e m/s more slip
    np.testing.assert_allclose(out, want, atol=3e-7)
    np.testing.assert_allclose(x, [0.3 + (want_t[0] - 3.0) * 1e-3, 0.05, -0.2 + (want_t[2] - 1.0) * 1e-3], atol=6e-8)


def test_static_friction_holds_when_the_slip_is_within_mu_s_times_the_bounce_impulse():
    v = np.array([0.5, -2.0, 0.0])
    _, out = _hit(v, 0.5, 0.2, 0.1)  # |v_t| = 0.5 <= 0.2 * 3.0 but > 0.2 * 2.0
    np.testing.assert_allclose(out, [0.0, 1.0, 0.0], atol=1e-7)  # measured exact (0.0)
