"""Marching cubes: closed, welded meshes with the right topology, area and volume; scikit-image agrees."""

import math

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.errors import ValidationError
from warpanim.io.usd_cache import UsdCache
from warpanim.sim.geometry.surface import MarchingCubes, marching_cubes


def _grid(n, half=1.25):
    x = np.linspace(-half, half, n)
    return x, np.meshgrid(x, x, x, indexing="ij")


def _sphere(cells_across_diameter):
    n = int(round(cells_across_diameter * 1.25)) + 1  # 2.5 units for a diameter of 2
    x, (X, Y, Z) = _grid(n)
    c = (0.013, -0.007, 0.011)  # off the grid: no node exactly on the surface
    f = (np.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2 + (Z - c[2]) ** 2) - 1.0).astype(np.float32)
    p, n_, t = marching_cubes(f, 0.0, x[1] - x[0], (x[0],) * 3, device="cpu")
    return (p - np.array(c, dtype=np.float32), n_, t), f


def _edges(t):
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), 1)
    return np.unique(e, axis=0, return_counts=True)


def _area_volume(p, t):
    a = 0.5 * np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1).sum()
    v = np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum() / 6
    return a, v


def test_sphere_is_closed_welded_with_euler_characteristic_two_and_outward_normals():
    (p, n, t), _ = _sphere(40)
    edges, counts = _edges(t)
    assert np.all(counts == 2)  # every edge shared by exactly two triangles
    assert len(p) - len(edges) + len(t) == 2
    assert len(np.unique(p.round(6), axis=0)) == len(p)  # welded: no duplicated vertices
    radial = p / np.linalg.norm(p, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", n, radial).min() > 0.99  # gradient normals, outward
    _, vol = _area_volume(p, t)
    assert vol > 0  # counter-clockwise seen from outside


def test_torus_has_euler_characteristic_zero():
    x, (X, Y, Z) = _grid(64, 1.5)
    f = (np.sqrt((np.sqrt(X**2 + Z**2) - 0.9) ** 2 + Y**2) - 0.35).astype(np.float32)
    p, _, t = marching_cubes(f, 0.0, x[1] - x[0], (x[0],) * 3, device="cpu")
    edges, counts = _edges(t)
    assert np.all(counts == 2)
    assert len(p) - len(edges) + len(t) == 0


def test_area_and_volume_errors_fall_with_resolution():
    errs = []
    for cells in (16, 32, 64):
        (p, _, t), _ = _sphere(cells)
        a, v = _area_volume(p, t)
        errs.append((abs(a / (4 * math.pi) - 1), abs(v / (4 / 3 * math.pi) - 1)))
    assert errs[0][0] > errs[1][0] > errs[2][0] and errs[0][1] > errs[1][1] > errs[2][1]
    assert errs[2][0] < 0.005  # 64 cells across the diameter: area within 0.5% of 4 pi r^2


def test_vertices_match_scikit_image_on_the_same_field():
    from scipy.spatial import cKDTree
    from skimage import measure

    cells = 48
    (p, _, t), f = _sphere(cells)
    v, faces, _, _ = measure.marching_cubes(f, 0.0)  # grid units, origin at node (0, 0, 0)
    assert (len(p), len(t)) == (len(v), len(faces))
    x, _ = _grid(f.shape[0])
    ours = (p.astype(np.float64) + (0.013, -0.007, 0.011) - x[0]) / (x[1] - x[0])  # back to grid units
    dist, match = cKDTree(v).query(ours)
    assert len(np.unique(match)) == len(v)  # one to one: every edge crossing once, welded alike
    assert dist.max() * (x[1] - x[0]) < 1e-5  # world units (measured 3e-7: float32 interpolation)
    # the triangulations of a cell may differ (their case tables), the surface may not
    a, vol = _area_volume(p.astype(np.float64), t)
    a2, vol2 = _area_volume((v - ours.mean(0)) * (x[1] - x[0]), faces)
    assert abs(a / a2 - 1) < 1e-5 and abs(abs(vol) / abs(vol2) - 1) < 1e-5  # measured 5e-8, 1e-7


def test_ambiguous_cells_of_a_noise_field_still_give_a_closed_surface():
    rng = np.random.default_rng(0)
    f = rng.normal(size=(30, 30, 30)).astype(np.float32)
    f[0] = f[-1] = f[:, 0] = f[:, -1] = f[:, :, 0] = f[:, :, -1] = 1.0
    p, _, t = marching_cubes(f, 0.0, device="cpu")
    _, counts = _edges(t)
    assert len(t) > 10000 and np.all(counts == 2)


def test_reused_extractor_handles_an_empty_field_and_changing_fields():
    mc = MarchingCubes(spacing=0.1, shape=(8, 8, 8), device="cpu")
    p, _, t = mc.extract(np.ones((8, 8, 8), np.float32), 0.0)
    assert len(p) == 0 and len(t) == 0
    f = np.ones((8, 8, 8), np.float32)
    f[3:5, 3:5, 3:5] = -1.0
    p, _, t = mc.extract(f, 0.0)
    assert len(t) > 0 and np.all(_edges(t)[1] == 2)


def test_bad_grids_and_fields_are_refused():
    with pytest.raises(ValidationError, match="at least 2 nodes per axis"):
        MarchingCubes(shape=(1, 5, 5))
    with pytest.raises(ValidationError, match="spacing"):
        MarchingCubes(shape=(4, 4, 4), spacing=0.0)
    f = np.zeros((4, 4, 4), np.float32)
    f[1, 2, 3] = np.nan
    with pytest.raises(ValidationError, match=r"field\[\(1, 2, 3\)\]: not finite"):
        marching_cubes(f, device="cpu")


def test_time_varying_topology_is_time_sampled_in_usd(tmp_path):
    with UsdCache(tmp_path / "s.usdc") as cache:
        track = cache.dynamic_mesh("/World/Surface")
        for frame, cells in enumerate((12, 20, 28)):
            (p, n, t), _ = _sphere(cells)
            track.write(frame, p, t, n)
            cache.end_frame(frame)
    stage = Usd.Stage.Open(str(tmp_path / "s.usdc"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Surface"))
    counts = [len(mesh.GetFaceVertexCountsAttr().Get(f)) for f in range(3)]
    assert counts[0] < counts[1] < counts[2] and mesh.GetFaceVertexIndicesAttr().GetNumTimeSamples() == 3
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none"
