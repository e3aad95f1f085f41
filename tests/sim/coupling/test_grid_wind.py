"""Grid-fluid wind: point sampling is exact on linear fields, particle drag against the
grid air matches its closed form, and cloth is blown along by the grid's flow."""

import math

import numpy as np

import warpanim as wa
from warpanim.sim.cloth.cloth import stable_substeps
from warpanim.sim.coupling.grid_wind import GridDrag, GridWind, sample_velocity
from warpanim.sim.grid.system import make_grid_fluid


def test_sampled_velocity_is_exact_on_a_linear_field():
    n, dx = 12, 0.1
    sysm = make_grid_fluid((n, n, n), dx, origin=(1.0, -0.5, 2.0), boundary="open", device="cpu")
    m = sysm.model
    fu, fv, fw = (m.face_positions(a) for a in range(3))
    lin = lambda p, a: 0.3 + 0.7 * p[..., 1] - 0.2 * p[..., 2] + a * p[..., 0]
    for name, f, a in (("u", fu, 0.0), ("v", fv, 0.5), ("w", fw, -1.0)):
        getattr(sysm.state, name).assign(lin(f, a).astype(np.float32))
    rng = np.random.default_rng(3)
    lo, hi = m.origin + 0.6 * dx, m.origin + (n - 0.6) * dx  # inside every component's sample range
    pts = rng.uniform(lo, hi, (200, 3))
    got = sample_velocity(sysm, pts)
    want = np.stack([lin(pts, a) for a in (0.0, 0.5, -1.0)], -1)
    assert np.abs(got - want).max() < 1e-5


def test_particle_drag_against_grid_air_matches_the_closed_form():
    grid = make_grid_fluid((8, 8, 8), 0.25, boundary="open", velocity=(2.0, 0.0, 0.0), device="cpu")
    p = wa.ParticleSystem(np.full((5, 3), 1.0), np.zeros((5, 3)), mass=0.01, radius=0.05, device="cpu")
    p.add_force(GridDrag(grid, density=1.2, cd=0.5))
    dt = 1e-3
    p.advance(dt, 1)
    a = 0.5 * 1.2 * 0.5 * math.pi * 0.05**2 * 2.0 * 2.0 / 0.01  # 1/2 rho cd a |r| r / m
    assert np.allclose(p.velocities()[:, 0], a * dt, rtol=1e-4)
    for _ in range(400):
        p.advance(0.01, 1)
    # dv/dt = k (U - v)^2  =>  v(t) = U - 1 / (1/U + k t), k = 1/2 rho cd a / m
    k = 0.5 * 1.2 * 0.5 * math.pi * 0.05**2 / 0.01
    exact = 2.0 - 1.0 / (0.5 + k * (4.0 + dt))
    assert np.allclose(p.velocities()[:, 0], exact, rtol=2e-3), (p.velocities()[0], exact)


def test_cloth_in_the_grid_flow_is_blown_downstream():
    grid = make_grid_fluid((10, 10, 10), 0.2, boundary="open", velocity=(4.0, 0.0, 0.0), device="cpu")
    mesh = wa.ClothMesh.grid_mesh(6, 6, size=(0.5, 0.5), center=(1.0, 1.0, 1.0), axes="yz")  # facing the flow
    top = np.flatnonzero(np.isclose(mesh.points[:, 1], mesh.points[:, 1].max()))
    cloth, springs = wa.make_cloth(
        mesh, density=0.1, ks=(300.0, 80.0, 4.0), kd=(0.02, 0.01, 0.002), pinned=top, device="cpu"
    )
    cloth.add_force(wa.AeroTriangles(mesh.triangles, cd=1.2, wind=GridWind(grid)))
    substeps = stable_substeps(cloth, springs, 1 / 24)
    for _ in range(24):
        cloth.advance(1 / 24, substeps)
    free = np.setdiff1d(np.arange(len(mesh.points)), top)
    dx = cloth.positions()[free, 0] - mesh.points[free, 0]
    assert dx.mean() > 0.05  # the sheet swings downstream, +x
