"""Offset-point kinematics and the inverse mass matrix, device functions against float64
numpy and against the impulse they stand for."""

import numpy as np
import pytest
import warp as wp

from warpanim.kernels.sim.rigid import bodies as K
from warpanim.sim.rigid.bodies import (
    RigidBodyBuilder,
    inv_mass_matrix,
    point_acceleration,
    point_velocity,
    quat_to_matrix,
)
from warpanim.sim.rigid.mass import MassProperties

RNG = np.random.default_rng(7)


def _random_bodies(n=5):
    b = RigidBodyBuilder()
    for _ in range(n):
        q = RNG.normal(size=4)
        b.add_box(RNG.uniform(0.1, 1.0, 3), density=RNG.uniform(100, 2000), q=q / np.linalg.norm(q),
                  v=RNG.normal(size=3), w=RNG.normal(size=3))  # fmt: skip
    return b.build(device="cpu")


def test_point_velocity_matches_the_derivative_of_the_moving_point():
    s = _random_bodies(4)
    n = s.count
    r_body = RNG.normal(size=(n, 3))
    idx = wp.array(np.arange(n), dtype=int, device="cpu")
    rb = wp.array(r_body, dtype=wp.vec3, device="cpu")
    out = wp.zeros(n, dtype=wp.vec3, device="cpu")
    st = s.state
    wp.launch(K.body_point_velocities, n, inputs=[idx, rb, st.body_q, st.body_v, st.body_w, out], device="cpu")
    R = s.rotations()
    r = np.einsum("nij,nj->ni", R, r_body)
    v, w = st.body_v.numpy().astype(float), st.body_w.numpy().astype(float)
    np.testing.assert_allclose(out.numpy(), point_velocity(v, w, r), atol=1e-5)
    # central difference of the world point over a tiny free step (no forces, no torque)
    h = 1e-3
    x0 = s.positions() + r
    s.advance(h)
    x1 = s.positions() + np.einsum("nij,nj->ni", s.rotations(), r_body)
    np.testing.assert_allclose((x1 - x0) / h, point_velocity(v, w, r), atol=2e-2 * (1 + np.abs(w).max()))


def test_point_acceleration_is_centripetal_for_steady_spin_and_matches_the_device():
    w = np.array([0.0, 3.0, 0.0])
    r = np.array([2.0, 0.0, 0.0])
    a = point_acceleration(np.zeros(3), w, np.zeros(3), r)
    np.testing.assert_allclose(a, [-9.0 * 2.0, 0.0, 0.0])  # -w^2 r
    # device version with a torque: compare with numpy a = f/m + wdot x r + w x (w x r)
    b = RigidBodyBuilder()
    b.add_body(MassProperties(2.0, np.zeros(3), np.diag([1.0, 2.0, 3.0])), "box", (1, 1, 1), w=(0.3, -0.2, 0.5))
    s = b.build(device="cpu")
    st = s.state
    st.body_f.assign(np.array([[1.0, 2.0, 3.0]], np.float32))
    st.body_t.assign(np.array([[0.5, -1.0, 0.25]], np.float32))
    rb = np.array([[0.3, 0.4, -0.2]])
    out = wp.zeros(1, dtype=wp.vec3, device="cpu")
    wp.launch(
        K.body_point_accelerations, 1,
        inputs=[wp.array([0], dtype=int, device="cpu"), wp.array(rb, dtype=wp.vec3, device="cpu"), st.body_q,
                st.body_w, st.body_f, st.body_t, s.model.body_inv_mass, s.model.body_inertia,
                s.model.body_inv_inertia, out],
        device="cpu",
    )  # fmt: skip
    I = np.diag([1.0, 2.0, 3.0])
    wv = np.array([0.3, -0.2, 0.5])
    wdot = np.linalg.solve(I, np.array([0.5, -1.0, 0.25]) - np.cross(wv, I @ wv))
    ref = point_acceleration(np.array([1.0, 2.0, 3.0]) / 2.0, wv, wdot, rb[0])
    np.testing.assert_allclose(out.numpy()[0], ref, rtol=1e-5, atol=1e-6)


def test_inverse_mass_matrix_gives_the_velocity_change_of_an_impulse():
    s = _random_bodies(6)
    n = s.count
    m = s.model
    inv_m = 1.0 / m.mass_host
    R = s.rotations()
    Iinv = np.einsum("nij,nj,nkj->nik", R, 1.0 / m.inertia_host, R)
    r1, r2 = RNG.normal(size=(n, 3)), RNG.normal(size=(n, 3))
    pairs = np.array([[i, (i + 1) % n] for i in range(n)])
    pairs[-1, 1] = -1  # last against the world
    out = wp.zeros(n, dtype=wp.mat33, device="cpu")
    arr = lambda a, t: wp.array(a, dtype=t, device="cpu")  # noqa: E731
    wp.launch(
        K.pair_inv_mass_matrix, n,
        inputs=[arr(pairs[:, 0], int), arr(pairs[:, 1], int), arr(r1, wp.vec3), arr(r2, wp.vec3), s.state.body_q,
                m.body_inv_mass, m.body_inv_inertia, out],
        device="cpu",
    )  # fmt: skip
    Kd = out.numpy()
    for k, (i, j) in enumerate(pairs):
        jimp = RNG.normal(size=3)
        # impulse +j on body i at r1, -j on body j at r2: relative point velocity change
        dv_i = inv_m[i] * jimp + np.cross(Iinv[i] @ np.cross(r1[k], jimp), r1[k])
        dv_j = 0.0 if j < 0 else -inv_m[j] * jimp + np.cross(Iinv[j] @ np.cross(r2[k], -jimp), r2[k])
        if j < 0:
            Kh = inv_mass_matrix(inv_m[i], Iinv[i], r1[k])
        else:
            Kh = inv_mass_matrix(inv_m[i], Iinv[i], r1[k], inv_m[j], Iinv[j], r2[k])
        np.testing.assert_allclose(Kh @ jimp, dv_i - dv_j, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(Kd[k], Kh, rtol=2e-4, atol=2e-5)
        assert np.all(np.linalg.eigvalsh(0.5 * (Kh + Kh.T)) > 0)  # symmetric positive definite
        np.testing.assert_allclose(Kh, Kh.T, atol=1e-12)


def test_world_inverse_inertia_is_r_i0inv_rt():
    q = RNG.normal(size=(8, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    inv_I0 = np.stack([np.diag(RNG.uniform(0.5, 3.0, 3)) for _ in range(8)])

    @wp.kernel
    def k(q: wp.array(dtype=wp.quat), i0: wp.array(dtype=wp.mat33), out: wp.array(dtype=wp.mat33)):
        t = wp.tid()
        out[t] = K.world_inv_inertia(q[t], i0[t])

    out = wp.zeros(8, dtype=wp.mat33, device="cpu")
    wp.launch(
        k,
        8,
        inputs=[wp.array(q, dtype=wp.quat, device="cpu"), wp.array(inv_I0, dtype=wp.mat33, device="cpu"), out],
        device="cpu",
    )
    R = quat_to_matrix(q)
    np.testing.assert_allclose(out.numpy(), R @ inv_I0 @ np.transpose(R, (0, 2, 1)), atol=1e-5)


@pytest.mark.parametrize("bad", [(0, 0, 0, 0), (float("nan"), 0, 0, 1)])
def test_builder_refuses_a_bad_orientation(bad):
    from warpanim.errors import ValidationError

    b = RigidBodyBuilder()
    with pytest.raises(ValidationError, match="q"):
        b.add_sphere(0.5, q=bad)
