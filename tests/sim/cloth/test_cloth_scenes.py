"""Cloth and hair scenes: USD output as the issue specifies, and rendering."""

import imageio.v3 as iio
import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.render import render_image
from warpanim.scene import load_scene_module, run_scene


def _run(name, tmp_path, **cfg):
    mod = load_scene_module(name)
    sc = mod.build(mod.Config(device="cpu", **cfg))
    return sc, Usd.Stage.Open(str(run_scene(sc, tmp_path / f"{name}.usdc")))


def test_flag_writes_a_mesh_with_topology_once_and_time_sampled_points_normals(tmp_path):
    sc, stage = _run("flag", tmp_path, frames=24, nx=12, ny=8)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Flag"))
    assert mesh.GetFaceVertexIndicesAttr().GetNumTimeSamples() == 0  # topology once
    assert mesh.GetPointsAttr().GetNumTimeSamples() == 24
    assert mesh.GetNormalsAttr().GetNumTimeSamples() == 24
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none"
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.HasValue() and len(st.Get()) == 12 * 8
    n = np.asarray(mesh.GetNormalsAttr().Get(23))
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    # the pole side follows the swaying pole
    p0, p = np.asarray(mesh.GetPointsAttr().Get(0)), np.asarray(mesh.GetPointsAttr().Get(23))
    pole = sc.pole_side
    np.testing.assert_allclose(p[pole], sc._targets(23 * sc.frame_dt), atol=1e-5)
    # the free edge flies downwind: after 1 s it is still held out near its rest x (without
    # wind it swings back past the pole, to x = -0.83) and pushed along the wind's +z
    free = np.isclose(sc.mesh.points[:, 0], 0.7)
    np.testing.assert_allclose(p0[free], sc.mesh.points[free], atol=1e-6)  # frame 0 is the rest grid
    assert p[free, 0].mean() > p0[free, 0].mean() - 0.2  # measured 0.62 (rest 0.70)
    assert p[free, 2].mean() > p0[free, 2].mean() + 0.2  # measured +0.43


def test_without_wind_the_flag_falls_back_to_the_pole(tmp_path):
    sc, stage = _run("flag", tmp_path, frames=24, nx=12, ny=8, wind=0.0, gust=0.0)
    p = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Flag")).GetPointsAttr().Get(23))
    free = np.isclose(sc.mesh.points[:, 0], 0.7)
    assert p[free, 0].mean() < 0.0  # measured -0.83: the free edge swung back past the pole


@pytest.mark.parametrize("integrator, stiffness", [("symplectic", 800.0), ("implicit", 20000.0)])
def test_drape_rests_on_the_sphere_and_ground(tmp_path, integrator, stiffness):
    # implicit: 25x stiffer cloth at 4 steps a frame (explicitly it would need ~160)
    sc, stage = _run("drape", tmp_path, frames=48, n=20, integrator=integrator, stiffness=stiffness)
    p = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth")).GetPointsAttr().Get(47))
    d = np.linalg.norm(p - np.array([0.0, 0.55, 0.0]), axis=1)
    assert d.min() >= 0.5 + 0.01 - 1e-4  # outside the ball by the particle radius
    assert p[:, 1].min() >= 0.01 - 1e-4
    top = p[np.argmin(np.abs(p[:, 0]) + np.abs(p[:, 2]))]
    assert abs(top[1] - (0.55 + 0.51)) < 0.03  # the middle lies on top of the ball


def test_hair_scene_writes_basis_curves_whose_roots_follow_the_head(tmp_path):
    sc, stage = _run("hair", tmp_path, frames=10, strands=40, segments=8)
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Hair"))
    assert curves.GetTypeAttr().Get() == "linear"
    counts = np.asarray(curves.GetCurveVertexCountsAttr().Get())
    assert len(counts) == 40 and set(counts) == {9}
    assert curves.GetPointsAttr().GetNumTimeSamples() == 10 and curves.GetWidthsAttr().GetNumTimeSamples() == 10
    p = np.asarray(curves.GetPointsAttr().Get(9))
    c = sc.head_center(9 * sc.frame_dt)
    np.testing.assert_allclose(p[::9], c + 0.12 * sc.dirs, atol=1e-5)  # roots on the moving scalp
    free = np.ones(len(p), bool)
    free[::9] = False  # roots sit on the scalp by construction
    assert np.linalg.norm(p[free] - c, axis=1).min() >= 0.12 + 0.004 - 1e-4  # strands stay out of the moving head


def test_render_draws_two_sided_cloth_and_curves(tmp_path):
    for name, cfg in (("hair", dict(frames=4, strands=60, segments=6)), ("flag", dict(frames=4, nx=10, ny=6))):
        _run(name, tmp_path, **cfg)
        out = render_image(tmp_path / f"{name}.usdc", tmp_path / f"{name}.png", frame=3, size=(240, 160))
        img = iio.imread(out).astype(float)
        bg = np.array([0.05, 0.06, 0.09]) * 255
        assert (np.abs(img - bg).sum(-1) > 40).mean() > 0.01, name


def test_dam_break_writes_particles_and_a_closed_changing_surface(tmp_path):
    sc, stage = _run("dam_break", tmp_path, frames=4, spacing=0.08)
    pts = stage.GetPrimAtPath("/World/Water").GetAttribute("points")
    assert pts.GetNumTimeSamples() == 4 and len(pts.Get(3)) == sc.system.count
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/WaterSurface"))
    assert mesh.GetFaceVertexIndicesAttr().GetNumTimeSamples() == 4
    t = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(3)).reshape(-1, 3)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), 1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert len(t) > 100 and np.all(counts == 2)  # the water's surface is closed
    p = np.asarray(pts.Get(3))
    assert p.min() >= -1e-5 and p[:, 0].max() <= 1.6 + 1e-5  # inside the box


def test_pour_fills_the_container_around_the_obstacle_without_leaks(tmp_path):
    sc, stage = _run("pour", tmp_path, frames=16, spacing=0.05, capacity=2000, surface=False)
    pts = np.asarray(stage.GetPrimAtPath("/World/Water").GetAttribute("points").Get(15))
    assert sc.emitted >= 15 and len(pts) == sc.emitted * len(sc.layer)  # whole layers, one per d / speed, none lost
    inside = pts[pts[:, 1] < 0.45]
    assert inside[:, [0, 2]].min() >= 0.0 - 1e-5 and inside[:, [0, 2]].max() <= 0.6 + 1e-5  # within the walls
    assert pts[:, 1].min() >= -1e-5
    c = np.array([0.3, 0.12, 0.3])
    assert np.linalg.norm(pts - c, axis=1).min() > 0.12 * 0.99  # not inside the ball
