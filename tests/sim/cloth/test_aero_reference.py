"""Aerodynamic triangles on a moving, crumpled cloth against a float64 per-triangle reference:
the relative velocity is the triangle's mean vertex velocity minus the wind."""

import numpy as np

import warpanim as wa
from warpanim.sim.cloth.cloth import ClothMesh


def _reference(x, v, tris, wind, rho, cd):
    f = np.zeros_like(x)
    for i, j, k in tris:
        rel = (v[i] + v[j] + v[k]) / 3.0 - wind
        c = np.cross(x[j] - x[i], x[k] - x[i])
        a0 = 0.5 * np.linalg.norm(c)
        n = c / (2 * a0)
        a = a0 * (rel @ n) / np.linalg.norm(rel)
        fa = -0.5 * rho * (rel @ rel) * cd * a * n  # CSE169: f = -1/2 rho |v|^2 c_d a n
        f[[i, j, k]] += fa / 3.0
    return f


def test_aero_forces_on_a_moving_crumpled_cloth_match_the_float64_triangle_formula():
    rng = np.random.default_rng(7)
    mesh = ClothMesh.grid_mesh(6, 5)
    x = np.asarray(mesh.points, np.float64) + rng.normal(0, 0.02, np.shape(mesh.points))
    v = rng.normal(0, 2.0, x.shape)  # vertices moving apart: one vertex's velocity is not the mean
    wind, rho, cd = np.array([1.0, -0.5, 4.0]), 1.2, 1.1
    s = wa.ParticleSystem(x, v, radius=0.0, device="cpu")
    s.add_force(wa.AeroTriangles(mesh.triangles, density=rho, cd=cd, wind=wa.ConstantWind(wind)))
    s.step(1e-9)
    got = s.state.f.numpy().astype(np.float64)
    want = _reference(x.astype(np.float32).astype(np.float64), v.astype(np.float32).astype(np.float64),
                      np.asarray(mesh.triangles), wind, rho, cd)  # fmt: skip
    err = np.abs(got - want).max() / np.abs(want).max()
    # measured 7.8e-8 of the largest force (float32); one vertex's velocity is off by ~100%
    assert err < 2.3e-7, err
