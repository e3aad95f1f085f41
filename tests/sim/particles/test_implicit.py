"""Semi-implicit backward Euler (Baraff & Witkin 1998) for stiff springs."""

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import SimulationError, ValidationError

from ..cloth.shaken_cloth import shaken_cloth

G = 9.81


def _chain(N=10, m=0.05, k=200.0, L0=0.1):
    x = np.array([[0.0, -i * L0, 0.0] for i in range(N)])
    s = wa.ParticleSystem(x, mass=m, radius=0.0, pinned=[True] + [False] * (N - 1), device="cpu")
    springs = s.add_force(wa.SpringDampers([[i, i + 1] for i in range(N - 1)], ks=k, kd=0.3, rest_length=L0))
    s.add_force(wa.Gravity())
    return s, springs


@pytest.mark.parametrize("multiple", [1, 50, 200])
def test_implicit_chain_rests_at_m_g_n_n_minus_1_over_2k_at_steps_far_past_the_explicit_limit(multiple):
    N, m, k, L0 = 10, 0.05, 200.0, 0.1
    s, springs = _chain(N, m, k, L0)
    s.set_integrator(wa.ImplicitEuler(springs, iterations=20))
    limit = wa.stability_limit(s, springs)[0]
    h = 0.8 * limit * multiple
    steps = int(60.0 / h) + 10  # 60 s of simulated time
    for _ in range(steps):
        s.step(h)
    extension = -(s.positions()[-1, 1] - s.positions()[0, 1]) - (N - 1) * L0
    assert extension == pytest.approx(m * G * N * (N - 1) / (2 * k), rel=1e-4)
    assert np.abs(s.velocities()).max() < 1e-3
    assert s.integrator.residual() < 1e-3  # CG converged


def _stiff_cloth(integrator):
    mesh = wa.ClothMesh.grid_mesh(16, 16, size=(1.0, 1.0), center=(0.0, 1.0, 0.0), axes="xy")
    s, springs = wa.make_cloth(
        mesh,
        ks=(2.0e4, 5.0e3, 500.0),
        kd=(0.5, 0.2, 0.05),
        pinned=[16 * 16 - 16, 16 * 16 - 1],
        integrator=integrator,
        device="cpu",
    )
    s.add_force(wa.Gravity())
    s.add_force(wa.AeroTriangles(mesh.triangles, wind=wa.ConstantWind((3.0, 0.0, 1.0))))
    return s, springs


def test_stiff_cloth_is_stable_implicitly_at_twenty_times_the_step_that_blows_up_explicitly():
    s, springs = _stiff_cloth("symplectic")
    limit = wa.stability_limit(s, springs)[0]
    h = 20 * limit
    with pytest.warns(UserWarning, match="exceeds the explicit stability limit"):
        wa.check_step(s, springs, h)
    with pytest.raises(SimulationError, match="step"):
        for _ in range(200):
            s.advance(h * 10, 10)
    s, springs = _stiff_cloth("implicit")
    x0 = s.positions().copy()
    for _ in range(60):  # 1.2 s at h
        s.advance(h * 10, 10)
    p = s.positions()
    assert np.all(np.isfinite(p))
    assert np.abs(s.velocities()).max() < 5.0  # swinging, not exploding
    # stiff: edges stay near their rest lengths (within 2%)
    pairs = springs.pairs.numpy()[springs.kind == 0]
    rest = np.linalg.norm(x0[pairs[:, 1]] - x0[pairs[:, 0]], axis=1)
    now = np.linalg.norm(p[pairs[:, 1]] - p[pairs[:, 0]], axis=1)
    assert np.abs(now / rest - 1).max() < 0.02
    assert np.abs(p - x0).max() > 0.05  # the wind did move it
    np.testing.assert_allclose(p[[240, 255]], x0[[240, 255]], atol=1e-6)  # pins hold


def test_implicit_and_symplectic_agree_at_small_steps():
    a, sa = _stiff_cloth("symplectic")
    b, sb = _stiff_cloth("implicit")
    x0 = a.positions().astype(np.float64)
    np.testing.assert_array_equal(b.positions(), x0)
    h = 0.5 * wa.stability_limit(a, sa)[0]
    n = int(0.2 / h)
    for _ in range(n // 20):
        a.advance(20 * h, 20)
        b.advance(20 * h, 20)
    pa, pb = a.positions().astype(np.float64), b.positions().astype(np.float64)
    travel = np.linalg.norm(pa - x0, axis=1).max()  # how far the cloth moved from its start
    assert travel > 0.05  # measured 0.11 m in 0.2 s: a real motion to compare
    assert np.abs(pa - pb).max() < 0.02 * travel  # first-order schemes: O(h) apart (measured 1%)
    ca, cb = pa.mean(0) - x0.mean(0), pb.mean(0) - x0.mean(0)  # the centroids' motion
    assert np.linalg.norm(ca) > 0.05 and np.linalg.norm(ca - cb) < 1e-3 * np.linalg.norm(ca)  # measured 2e-4


def test_implicit_integrator_refuses_bad_input():
    s, springs = _chain()
    with pytest.raises(ValidationError, match="iterations must be >= 1"):
        wa.ImplicitEuler(springs, iterations=0)
    with pytest.raises(ValidationError, match="SpringDampers force already added"):
        wa.ImplicitEuler(object())
    mesh = wa.ClothMesh.grid_mesh(4, 4)
    with pytest.raises(ValidationError, match="integrator must be"):
        wa.make_cloth(mesh, integrator="rk4", device="cpu")


def test_a_non_finite_implicit_step_stops_naming_the_step_and_particle():
    s, springs = _chain()
    s.set_integrator(wa.ImplicitEuler(springs, iterations=5))
    s.step(0.01)
    v = s.velocities()
    v[4] = np.nan
    s.state.v.assign(v)
    # the NaN spreads through the global CG solve, so the named particle is the first of all
    with pytest.raises(SimulationError, match=r"non-finite at step 1: particle"):
        s.step(0.01)


def test_an_implicit_frame_replayed_from_a_captured_graph_equals_step_by_step_launches():
    def make():
        mesh = wa.ClothMesh.grid_mesh(12, 12, size=(1.0, 1.0), center=(0.0, 1.0, 0.0), axes="xy")
        s, _ = wa.make_cloth(
            mesh, ks=(2.0e4, 5.0e3, 500.0), kd=(0.5, 0.2, 0.05), pinned=[132, 143], integrator="implicit", device="cpu"
        )
        s.add_force(wa.Gravity())
        return s

    a, b = make(), make()
    for _ in range(10):  # the CG scalars and blocks are re-zeroed inside the graph every step
        a.advance(1 / 60, 2, graph=True)
        b.advance(1 / 60, 2, graph=False)
    np.testing.assert_array_equal(a.positions(), b.positions())
    assert np.abs(a.positions() - make().positions()).max() > 5e-5  # it sagged under gravity (stiff springs: a little)


def test_implicit_steps_never_increase_the_energy_of_an_unforced_cloth_even_at_huge_steps():
    s, springs, energy = shaken_cloth(kd=(0.0, 0.0, 0.0), integrator="implicit", cg_iterations=40)
    h = 10 * wa.stability_limit(s, springs)[0]  # explicit Euler would explode here
    e = [energy()]
    for _ in range(30):
        s.step(h)
        e.append(energy())
    e = np.array(e)
    # no damping at all: backward Euler's own dissipation is all that removes energy
    assert np.all(np.diff(e) <= 1e-3 * e[0])
    assert e[-1] < 0.5 * e[0]
