"""The animation scenes: the walking wasp, the crowd (both output modes) and the jump."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.render.stage_geometry import MeshGeom, PointsGeom, frame_geometry
from warpanim.scene import load_scene_module, run_scene


def test_wasp_walk_scene_walks_the_skinned_wasp_forward_beside_the_fountain(cse169, tmp_path):
    mod = load_scene_module("wasp_walk")
    sc = mod.build(mod.Config(frames=49, data_dir=str(cse169), device="cpu"))
    stage = Usd.Stage.Open(str(run_scene(sc, tmp_path / "ww.usdc")))
    wasp = lambda f: next(g for g in frame_geometry(stage, f) if g.path == "/World/WaspBaked")  # noqa: E731  (world space)
    x0, x2 = wasp(0).points[:, 0].mean(), wasp(48).points[:, 0].mean()
    assert 0.6 < x2 - x0 < 1.2  # 2 s of walking at 0.45 m/s, turned to walk along +x
    geo = frame_geometry(stage, 48)
    assert any(isinstance(g, PointsGeom) and len(g.points) > 100 for g in geo)  # the fountain sprays


@pytest.mark.parametrize("instanced", [False, True])
def test_crowd_characters_are_skinned_by_usdskel_exactly_as_warpanim_skins_them(cse169, tmp_path, instanced):
    mod = load_scene_module("crowd")
    sc = mod.build(mod.Config(count=6, frames=6, instanced=instanced, data_dir=str(cse169), device="cpu"))
    stage = Usd.Stage.Open(str(run_scene(sc, tmp_path / "c.usdc")))
    assert stage.GetPrimAtPath("/World/Crowd/wasp_0003").IsInstance() == instanced
    assert stage.GetPrimAtPath("/World/Crowd").IsA(UsdGeom.Xform)  # typed parent: DCCs keep the hierarchy
    ours, _ = sc.rig.evaluate(sc.pose)
    meshes = [g for g in frame_geometry(stage, 5) if isinstance(g, MeshGeom)]
    assert len(meshes) == 6
    for g in meshes:
        i = int(g.path.split("wasp_")[1][:4])
        np.testing.assert_allclose(g.points, ours[i], atol=1e-5)
    # characters differ: their own times, speeds and blends
    assert np.ptp(sc.player.times()) > 0.1 and np.ptp(sc.weights(0.2)) > 0.05


def test_crowd_baked_mode_writes_one_mesh_of_every_character(cse169, tmp_path):
    mod = load_scene_module("crowd")
    sc = mod.build(mod.Config(count=4, frames=3, mode="baked", data_dir=str(cse169), device="cpu"))
    stage = Usd.Stage.Open(str(run_scene(sc, tmp_path / "b.usdc")))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Crowd"))
    pts = np.asarray(mesh.GetPointsAttr().Get(2))
    ours, _ = sc.rig.evaluate(sc.pose)
    np.testing.assert_allclose(pts, ours.reshape(-1, 3), atol=1e-6)


def test_jump_scene_follows_its_scripted_events(cse169, tmp_path):
    mod = load_scene_module("jump")
    sc = mod.build(mod.Config(data_dir=str(cse169), device="cpu"))
    stage = Usd.Stage.Open(str(run_scene(sc, tmp_path / "j.usdc")))
    seq = [s for k, s in enumerate(sc.states) if k == 0 or s != sc.states[k - 1]]
    full = ["stand2crouch", "crouch", "takeoff", "float", "land", "stand"]
    assert seq == ["stand", *full, "stand2crouch", "hop", "stand", *full]
    attr = stage.GetPrimAtPath("/World/Wasp").GetAttribute("warpanim:state")
    assert attr.Get(60) == sc.states[60]
    # the root rises while floating
    baked = UsdGeom.Mesh(stage.GetPrimAtPath("/World/WaspBaked"))
    hy = lambda f: np.asarray(baked.GetPointsAttr().Get(f))[:, 1].mean()  # noqa: E731
    f_float = sc.states.index("float")
    assert hy(f_float + 5) > hy(0) + 0.5


def test_the_cape_follows_the_walking_wasps_root_joint_and_stays_off_its_abdomen(cse169, tmp_path):
    mod = load_scene_module("wasp_walk")
    sc = mod.build(mod.Config(frames=25, data_dir=str(cse169), device="cpu", fountain=False))
    stage = Usd.Stage.Open(str(run_scene(sc, tmp_path / "cape.usdc")))
    cape = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cape"))
    for f in (0, 12, 24):
        p = np.asarray(cape.GetPointsAttr().Get(f))
        np.testing.assert_allclose(
            p[: len(sc.CAPE_TOP)], sc._cape_targets(f * sc.frame_dt), atol=2e-5
        )  # pinned to the joint
        a, b = sc._abdomen(f * sc.frame_dt)
        ab = b - a
        s_ = np.clip((p - a) @ ab / (ab @ ab), 0, 1)
        d = np.linalg.norm(p - (a + s_[:, None] * ab), axis=1)
        assert d.min() >= sc.ABDOMEN[2] + 0.01 - 2e-3  # draped over, not through, the abdomen
    assert np.ptp(np.asarray(cape.GetPointsAttr().Get(24))[:, 1]) > 0.1  # it hangs
