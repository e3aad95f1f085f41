"""Cloth: springs from topology, aerodynamics, pins, colliders, stability, bad input."""

import math
import warnings

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.sim.cloth.cloth import BEND, SHEAR, STRUCTURAL, ClothMesh, stable_substeps

from .shaken_cloth import shaken_cloth

G = 9.81


def test_hanging_chain_reaches_total_extension_m_g_n_n_minus_1_over_2k():
    N, m, k, L0 = 10, 0.05, 200.0, 0.1
    x = np.array([[0.0, -i * L0, 0.0] for i in range(N)])
    s = wa.ParticleSystem(x, mass=m, radius=0.0, pinned=[True] + [False] * (N - 1), device="cpu")
    springs = s.add_force(wa.SpringDampers([[i, i + 1] for i in range(N - 1)], ks=k, kd=0.3, rest_length=L0))
    s.add_force(wa.Gravity())
    h = 0.8 * wa.stability_limit(s, springs)[0]
    for _ in range(300):
        s.advance(h * 50, substeps=50)
    extension = -(s.positions()[-1, 1] - s.positions()[0, 1]) - (N - 1) * L0
    assert extension == pytest.approx(m * G * N * (N - 1) / (2 * k), rel=0.005)
    assert np.abs(s.velocities()).max() < 1e-4  # at rest


def _triangle(normal_angle=0.0):
    """A unit right triangle in the xy plane (normal +z), tilted by angle about the y axis."""
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    c, s_ = math.cos(normal_angle), math.sin(normal_angle)
    R = np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    return p @ R.T, R @ [0, 0, 1.0]


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 90.0])
def test_aero_force_on_one_triangle_scales_with_cos_theta(theta_deg):
    rho, cd, wind = 1.2, 1.1, np.array([0.0, 0.0, -8.0])  # air blowing onto the +z face
    p, n = _triangle(math.radians(theta_deg))
    s = wa.ParticleSystem(p, radius=0.0, device="cpu")
    s.add_force(wa.AeroTriangles([[0, 1, 2]], density=rho, cd=cd, wind=wa.ConstantWind(wind)))
    s.step(1e-6)
    f = s.state.f.numpy().astype(np.float64).sum(0)
    v = -wind  # surface at rest: v = v_surface - v_air
    a0 = 0.5
    a = a0 * np.dot(v, n) / np.linalg.norm(v)
    expect = -0.5 * rho * np.dot(v, v) * cd * a * n
    np.testing.assert_allclose(f, expect, atol=1e-5)
    mag = 0.5 * rho * 64 * cd * a0
    assert np.linalg.norm(f) == pytest.approx(
        mag * abs(math.cos(math.radians(theta_deg))), abs=1e-4
    )  # a = a0 cos(theta)
    if theta_deg == 0:
        np.testing.assert_allclose(f, [0, 0, -mag], atol=1e-5)  # face-on: 1/2 rho |v|^2 c_d a0 along the normal
    each = s.state.f.numpy()
    np.testing.assert_allclose(each[0], each[1], atol=1e-7)  # split equally to the vertices


def test_no_wind_and_cloth_at_rest_gives_exactly_zero_aero_force():
    mesh = ClothMesh.grid_mesh(8, 8)
    s, _ = wa.make_cloth(mesh, device="cpu")
    s.forces.clear()
    s.add_force(wa.AeroTriangles(mesh.triangles))
    s.step(1e-3)
    assert np.count_nonzero(s.state.f.numpy()) == 0


def test_grid_springs_by_class_and_bending_across_opposite_vertices():
    nx, ny = 5, 4
    mesh = ClothMesh.grid_mesh(nx, ny)
    pairs, kind = mesh.springs()
    assert (kind == STRUCTURAL).sum() == (nx - 1) * ny + nx * (ny - 1)
    assert (kind == SHEAR).sum() == 2 * (nx - 1) * (ny - 1)
    interior = len(mesh.edges()) - (2 * (nx - 1) + 2 * (ny - 1))
    assert (kind == BEND).sum() == interior
    s, springs = wa.make_cloth(mesh, ks=(100.0, 20.0, 3.0), kd=(0.1, 0.05, 0.01), device="cpu")
    np.testing.assert_allclose(springs.ks.numpy(), np.array([100.0, 20.0, 3.0])[kind])
    rest = springs.rest_length.numpy()
    np.testing.assert_allclose(
        rest, np.linalg.norm(mesh.points[pairs[:, 1]] - mesh.points[pairs[:, 0]], axis=1), rtol=1e-6
    )


def test_non_manifold_edge_gets_a_bending_spring_per_pair_of_opposite_vertices():
    p = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], dtype=float)
    mesh = ClothMesh.from_mesh(p, [[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three triangles share edge 0-1
    bend = {tuple(sorted(b)) for b in mesh.bending_pairs().tolist()}
    assert bend == {(2, 3), (2, 4), (3, 4)}


def test_pinned_vertices_never_move_and_moving_pins_track_their_targets_exactly():
    mesh = ClothMesh.grid_mesh(10, 6, size=(1.0, 0.6), axes="xy")
    top = np.flatnonzero(np.isclose(mesh.points[:, 1], mesh.points[:, 1].max()))
    left = np.flatnonzero(np.isclose(mesh.points[:, 0], mesh.points[:, 0].min()))
    s, springs = wa.make_cloth(mesh, pinned=np.union1d(top, left), device="cpu")
    s.add_force(wa.Gravity())
    s.add_force(wa.AeroTriangles(mesh.triangles, wind=wa.GustWind()))
    pins = wa.PinTargets(s, left)
    fixed = np.setdiff1d(top, left)
    x0 = s.positions()[fixed].copy()
    dt = 1 / 24
    sub = stable_substeps(s, springs, dt)
    for frame in range(24):
        t = frame * dt
        target = lambda t: mesh.points[left] + [0.0, 0.0, 0.2 * math.sin(3 * t)]  # noqa: E731
        pins.set(target(t), target(t + dt), dt)
        s.advance(dt, sub)
        np.testing.assert_allclose(s.positions()[left], target(t + dt), atol=2e-6)
        np.testing.assert_array_equal(s.positions()[fixed], x0)
    assert np.abs(s.positions()[:, 2]).max() > 0.05  # the cloth moved


def test_damping_makes_the_energy_of_an_unforced_cloth_non_increasing():
    s, springs, energy = shaken_cloth(kd=(0.05, 0.02, 0.005))
    h = 0.5 * wa.stability_limit(s, springs)[0]
    e = [energy()]
    for _ in range(60):
        s.advance(h * 10, substeps=10)
        e.append(energy())
    e = np.array(e)
    assert np.all(np.diff(e) <= 1e-3 * e[0])  # non-increasing (to the integrator's O(h) energy wobble)
    assert e[-1] < 0.5 * e[0]


@pytest.mark.parametrize("collider", ["sphere", "mesh"])
def test_no_vertex_ends_a_step_below_the_ground_or_inside_the_sphere(collider):
    import trimesh

    c, R = np.array([0.0, 0.5, 0.0]), 0.4
    mesh = ClothMesh.grid_mesh(16, 16, size=(1.6, 1.6), center=(0, 1.2, 0))
    s, springs = wa.make_cloth(mesh, radius=0.01, device="cpu")
    s.add_force(wa.Gravity())
    if collider == "sphere":
        s.add_constraint(wa.Sphere(c, R, friction=0.3))
    else:
        ball = trimesh.creation.icosphere(subdivisions=4, radius=R)
        s.add_constraint(wa.MeshCollider(ball.vertices + c, ball.faces, thickness=0.0, friction=0.3))
    s.add_constraint(wa.Ground(friction=0.5))
    h = 0.8 * wa.stability_limit(s, springs)[0]
    for _ in range(40):
        s.advance(h * 20, substeps=20)
        x = s.positions()
        assert x[:, 1].min() >= 0.01 - 1e-5
        # the icosphere's faces lie inside the true sphere by up to 0.3%
        assert np.linalg.norm(x - c, axis=1).min() >= (R + 0.01) * (0.996 if collider == "mesh" else 1.0) - 1e-5
    assert s.positions()[:, 1].max() < 1.0  # it fell and draped


def test_self_collision_repels_particles_closer_than_the_thickness():
    s = wa.ParticleSystem([[0, 0, 0], [0.01, 0, 0], [1, 0, 0]], radius=0.0, device="cpu")
    s.add_force(wa.SelfCollision(thickness=0.05, stiffness=100.0, damping=0.0))
    s.step(1e-4)
    f = s.state.f.numpy()
    np.testing.assert_allclose(f[0], [-100 * 0.04, 0, 0], rtol=1e-5)
    np.testing.assert_allclose(f[1], [100 * 0.04, 0, 0], rtol=1e-5)
    np.testing.assert_array_equal(f[2], [0, 0, 0])


def test_stability_warning_fires_above_the_limit_and_not_below():
    mesh = ClothMesh.grid_mesh(10, 10)
    s, springs = wa.make_cloth(mesh, device="cpu")
    limit, spring = wa.stability_limit(s, springs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert wa.check_step(s, springs, 0.99 * limit)
    with pytest.warns(UserWarning, match=rf"exceeds the explicit stability limit .* set by spring {spring} "):
        assert not wa.check_step(s, springs, 1.01 * limit)


def test_the_limit_is_a_real_bound_a_chain_is_stable_below_and_blows_up_well_above():
    def run(factor):
        N = 12
        x = np.array([[0.0, -0.1 * i, 0.0] for i in range(N)])
        s = wa.ParticleSystem(x, mass=0.01, radius=0.0, pinned=[True] + [False] * (N - 1), device="cpu")
        sp = s.add_force(wa.SpringDampers([[i, i + 1] for i in range(N - 1)], ks=500.0, kd=0.0, rest_length=0.09))
        h = factor * wa.stability_limit(s, sp)[0]
        try:
            for _ in range(200):
                s.advance(h * 10, substeps=10)
        except wa.SimulationError:
            return np.inf
        return float(np.abs(s.velocities()).max())

    assert run(0.95) < 10.0
    assert run(1.3) > 1e3


def test_bad_cloth_input_gives_clear_errors():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], dtype=float)
    with pytest.warns(UserWarning, match="skipped 1 degenerate"):
        mesh = ClothMesh.from_mesh(p, [[0, 1, 2], [0, 1, 3]])  # 0, 1, 3 are collinear
    assert len(mesh.triangles) == 1 and mesh.skipped_triangles == 1
    with pytest.raises(ValidationError, match=r"ks: \[100.0, -1.0, 1.0\] must be finite and >= 0"):
        wa.make_cloth(ClothMesh.grid_mesh(3, 3), ks=(100.0, -1.0, 1.0), device="cpu")
    with pytest.raises(ValidationError, match=r"pinned\[1\]: index 99 out of range \[0, 9\)"):
        wa.make_cloth(ClothMesh.grid_mesh(3, 3), pinned=[0, 99], device="cpu")
    with pytest.raises(ValidationError, match="grid: needs at least 2 x 2"):
        ClothMesh.grid_mesh(1, 5)
    s, _ = wa.make_cloth(ClothMesh.grid_mesh(3, 3), pinned=[0], device="cpu")
    with pytest.raises(ValidationError, match="particle 4 is not pinned"):
        wa.PinTargets(s, [0, 4])


def test_cloth_from_an_obj_file_and_from_usd_have_the_grid_topology(tmp_path):
    import trimesh

    from warpanim.io.usd_cache import UsdCache

    grid = ClothMesh.grid_mesh(6, 5)
    trimesh.Trimesh(grid.points, grid.triangles, process=False).export(tmp_path / "c.obj")
    obj = ClothMesh.from_file(tmp_path / "c.obj")
    np.testing.assert_allclose(obj.points, grid.points, atol=1e-6)
    assert len(obj.bending_pairs()) == len(grid.bending_pairs())
    with UsdCache(tmp_path / "c.usda") as cache:
        cache.static_mesh("/World/Cloth", grid.points, [3] * len(grid.triangles), grid.triangles.reshape(-1))
    usd = ClothMesh.from_usd(tmp_path / "c.usda", "/World/Cloth")
    np.testing.assert_array_equal(usd.triangles, grid.triangles)
