"""The rigid-body step: torque-free motion (L exact, energy drift per variant as the
solver's docstring documents), the Dzhanibekov flip against a float64 reference's
timings, free fall, static bodies, rewinding and the non-finite stop."""

import numpy as np
import pytest
import warp as wp

from warpanim.errors import SimulationError, ValidationError
from warpanim.sim.core import Force
from warpanim.sim.rigid.bodies import RigidBodyBuilder, RigidBodySolver, VelocityStage
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.mass import MassProperties

I123 = np.diag([1.0, 2.0, 3.0])
FLIP_PERIOD = 19.55  # s between w_y sign changes (scipy float64 reference: 19.5529)
FIRST_FLIP = 10.92  # s (reference: 10.9169)


def _spinner(w0=(0.01, 1.0, 0.01), variant="split"):
    b = RigidBodyBuilder()
    b.add_body(MassProperties(1.0, np.zeros(3), I123), "box", (1.2, 0.9, 0.05), w=w0)
    return b.build(solver=RigidBodySolver(variant), device="cpu")


def _run(s, seconds, h, frame=0.1):
    """Advance in frames of ``frame`` s at step ``h``; returns times, body-frame w, energy ratio."""
    sub = int(round(frame / h))
    E0 = s.kinetic_energy()[0]
    t, wb, e = [], [], []
    for _ in range(int(round(seconds / frame))):
        s.advance(frame, sub)
        t.append(s.time)
        wb.append(s.angular_velocity_body()[0])
        e.append(s.kinetic_energy()[0] / E0 - 1.0)
    return np.array(t), np.array(wb), np.array(e)


@pytest.mark.parametrize("variant", ["explicit", "split"])
def test_torque_free_motion_conserves_angular_and_linear_momentum_exactly(variant):
    b = RigidBodyBuilder()
    rng = np.random.default_rng(1)
    for _ in range(6):
        q = rng.normal(size=4)
        b.add_box(rng.uniform(0.1, 1, 3), density=500.0, q=q / np.linalg.norm(q), v=rng.normal(size=3),
                  w=rng.normal(size=3) * 3)  # fmt: skip
    s = b.build(solver=RigidBodySolver(variant), device="cpu")
    L0, P0 = s.state.body_L.numpy().copy(), s.state.body_P.numpy().copy()
    x0, v0 = s.positions(), s.state.body_v.numpy().astype(float)
    s.advance(2.0, 2000)
    np.testing.assert_array_equal(s.state.body_L.numpy(), L0)  # no torque: L is never changed
    np.testing.assert_array_equal(s.state.body_P.numpy(), P0)
    # the angular velocity the step wrote from L through the turned inertia gives L back:
    # L = R I0 R^T w in float64 from the integrated orientation (the body really turned)
    m = s.model
    R = s.rotations()
    w = s.state.body_w.numpy().astype(np.float64)
    L = np.einsum("nij,nj->ni", R, m.inertia_host * np.einsum("nji,nj->ni", R, w))
    err = np.abs(L - L0).max() / np.abs(L0).max()
    # measured 1.4e-7 (split) and 1.0e-3 (explicit: its w is from the orientation one step back, ~|w| dt)
    assert err < {"split": 4.2e-7, "explicit": 3e-3}[variant], err
    assert np.abs(s.angular_velocity_body() - np.einsum("nji,nj->ni", R, w)).max() < 1e-12
    np.testing.assert_allclose(s.positions(), x0 + 2.0 * v0, atol=1e-4)  # float32 sums of 2000 steps
    q = s.orientations()
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)


@pytest.mark.parametrize("variant", ["explicit", "split"])
def test_momentum_under_gravity_grows_as_m_g_t(variant):
    b = RigidBodyBuilder()
    rng = np.random.default_rng(2)
    for _ in range(4):
        b.add_box(rng.uniform(0.1, 1, 3), density=500.0, v=rng.normal(size=3), w=rng.normal(size=3))
    s = b.build(solver=RigidBodySolver(variant), device="cpu")
    s.add_force(BodyGravity())
    P0 = s.state.body_P.numpy().astype(np.float64)
    s.advance(2.0, 2000)
    want = P0 + s.model.mass_host[:, None] * np.array([0.0, -9.81, 0.0]) * 2.0
    err = np.abs(s.state.body_P.numpy() - want).max() / np.abs(want).max()
    assert err < 9e-5, err  # measured 3.0e-5 (float32 sums of 2000 steps)


def _explicit_drift_f64(h, seconds=20.0, w0=(0.01, 1.0, 0.01)):
    """The explicit variant's relative energy error after ``seconds``, by an independent float64
    loop: ``w = R I0^-1 R^T L``, then ``R <- exp([w h]x) R`` (Rodrigues), L fixed."""
    inertia = np.diag(I123)
    L, R = inertia * np.asarray(w0), np.eye(3)
    E0 = 0.5 * np.sum((R.T @ L) ** 2 / inertia)
    for _ in range(int(round(seconds / h))):
        a = R @ ((R.T @ L) / inertia) * h
        th = np.linalg.norm(a)
        k = a / th
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = (np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K) @ R
    return 0.5 * np.sum((R.T @ L) ** 2 / inertia) / E0 - 1.0


def test_explicit_variant_energy_drift_is_first_order_and_upward():
    # documented: about +5.7e-2 dt (relative, per second) for this body; the float64
    # reference gives 0.0579, 0.0585, 0.0606 at h = 1, 2, 4 ms
    drifts = []
    for h in (0.001, 0.002, 0.004):
        _, _, e = _run(_spinner(variant="explicit"), 20.0, h, frame=1.0)
        assert np.all(np.diff(e) > 0)  # secular, monotone growth
        drifts.append(e[-1])
        ref = _explicit_drift_f64(h)
        # measured -1.06%, -0.28%, +0.015%: float32 round-off over 20000, 10000, 5000 steps
        assert e[-1] == pytest.approx(ref, rel={0.001: 0.032, 0.002: 0.0085, 0.004: 0.0005}[h])
        assert ref / (20.0 * h) == pytest.approx(0.058, rel=0.05)
    assert drifts[1] / drifts[0] == pytest.approx(2.0, rel=0.06)  # first order in dt
    assert drifts[2] / drifts[1] == pytest.approx(2.0, rel=0.06)


@pytest.mark.parametrize("w0", [(0.01, 1.0, 0.01), (1.0, 2.0, 3.0)])
def test_split_variant_energy_error_is_bounded_without_drift(w0):
    # documented: |dE|/E below ~4e-6 (float32 level) for dt 1 to 10 ms, no growth
    for h in (0.001, 0.01):
        _, _, e = _run(_spinner(w0), 20.0, h, frame=0.5)
        assert np.abs(e).max() < 4e-6
        half = len(e) // 2
        assert np.abs(e[half:]).max() < 4e-6 and abs(e[half:].mean()) < 2e-6
    # the explicit variant on the same body and step drifts orders of magnitude further
    _, _, ex = _run(_spinner(w0, "explicit"), 20.0, 0.01, frame=0.5)
    assert ex[-1] > 100 * np.abs(e).max()


def _flips(t, wy, frame):
    z = np.flatnonzero(np.sign(wy[1:]) != np.sign(wy[:-1]))
    return t[z] - frame * wy[z + 1] / (wy[z + 1] - wy[z])  # linear interpolation of the sign change


@pytest.mark.parametrize("h", [0.01, 0.005])
def test_dzhanibekov_flip_timings_match_the_reference(h):
    frame = 0.02
    t, wb, _ = _run(_spinner(), 52.0, h, frame=frame)
    flips = _flips(t, wb[:, 1], frame)
    assert len(flips) == 3  # 10.9, 30.5, 50.0
    assert flips[0] == pytest.approx(FIRST_FLIP, rel=0.02)
    np.testing.assert_allclose(np.diff(flips), FLIP_PERIOD, rtol=0.02)
    # the flip turns the body over: w_y goes from +1 to about -1 in body axes
    assert wb[:, 1].min() < -0.99 and wb[:, 1].max() > 0.99


def test_spin_about_a_stable_axis_stays_there():
    t, wb, _ = _run(_spinner((0.01, 0.0, 1.0)), 30.0, 0.01, frame=0.5)
    assert np.abs(wb[:, 2] - 1.0).max() < 1e-3  # the major axis is stable
    assert np.abs(wb[:, :2]).max() < 0.02


def test_free_fall_with_gravity_is_symplectic_euler():
    b = RigidBodyBuilder()
    b.add_sphere(0.1, mass=2.0, x=(0, 10, 0), v=(1, 2, 0))
    b.add_box((1, 1, 1), static=True, x=(5, 0, 0))
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    assert s.solver.g[1] == pytest.approx(-9.81)  # fused into the clear
    n, h = 100, 0.01
    s.advance(1.0, n)
    y = s.positions()[0, 1]
    # symplectic Euler: y_n = y0 + v0 t - g h^2 n (n + 1) / 2
    assert y == pytest.approx(10 + 2.0 - 9.81 * h * h * n * (n + 1) / 2, abs=1e-4)
    assert s.positions()[0, 0] == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_array_equal(s.positions()[1], [5, 0, 0])  # the static body never moves
    np.testing.assert_array_equal(s.state.body_P.numpy()[1], 0)


def test_state_copy_and_assign_replays_bit_identically():
    s = _spinner((0.3, 1.0, -0.5))
    s.add_force(BodyGravity())
    saved = s.state.copy()
    s.advance(0.5, 50)
    first = (s.state.body_q.numpy().copy(), s.state.body_x.numpy().copy())
    s.state.assign(saved)
    s.advance(0.5, 50)
    np.testing.assert_array_equal(s.state.body_q.numpy(), first[0])
    np.testing.assert_array_equal(s.state.body_x.numpy(), first[1])


class _Blowup(Force):
    def apply(self, model, state):
        state.body_t.fill_(wp.vec3(np.inf, 0.0, 0.0))


def test_a_blowup_stops_naming_the_step_and_body():
    s = _spinner()
    s.add_force(_Blowup())
    with pytest.raises(SimulationError, match=r"step 0: body 0 \(body0\)"):
        s.advance(0.05, 5, graph=False)


class _Damp(VelocityStage):
    """A stage that halves the angular velocity (tests the stage slot)."""

    def solve(self, model, state, dt):
        w = state.body_w.numpy() * 0.5
        state.body_w.assign(w)


def test_velocity_stage_changes_momenta_through_velocities():
    s = _spinner((0.0, 1.0, 0.0))
    s.add_constraint(_Damp())
    s.advance(0.01, 1, graph=False)
    # w halved by the stage, so L = I w halved: 2 * 0.5 = 1
    np.testing.assert_allclose(s.state.body_L.numpy()[0], [0.0, 1.0, 0.0], atol=1e-6)
    with pytest.raises(ValidationError, match="not a Constraint or a VelocityStage"):
        s.add_constraint(object())
    with pytest.raises(ValidationError, match="unknown variant"):
        RigidBodySolver("rk4")
