"""`warpanim convert`, UsdSkel evaluation in the renderer, and the wasp_pose scene."""

import numpy as np
import pytest
from pxr import Usd, UsdSkel

from warpanim.cli import main
from warpanim.io.cse169 import read_morph, read_skel, read_skin
from warpanim.io.usd_skel import write_usd_skel
from warpanim.render.stage_geometry import MeshGeom, frame_geometry
from warpanim.scene import load_scene_module, run_scene


def test_convert_writes_usdskel_from_course_files(cse169, tmp_path, capsys):
    out = tmp_path / "head.usda"
    rc = main(
        [
            "convert",
            str(cse169 / "head.skel"),
            str(cse169 / "head_tex.skin"),
            str(cse169 / "head1.morph"),
            str(cse169 / "head2.morph"),
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    assert "1 joints, 6 DOFs, 3078 vertices, 1458 triangles, 2 blend shapes" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    mesh = stage.GetPrimAtPath("/World/head/Mesh")
    assert list(UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Get()) == ["head1", "head2"]


@pytest.mark.parametrize(
    "files,needle",
    [
        (["wasp.skin"], "expected SKEL [SKIN]"),
        (["wasp.skel", "head1.morph"], "a .morph needs the .skin"),
        (["wasp.skel", "missing.skin"], "missing.skin:0: no such file"),
    ],
)
def test_convert_bad_arguments_exit_2(cse169, tmp_path, capsys, files, needle):
    rc = main(["convert", *[str(cse169 / f) for f in files], "--out", str(tmp_path / "x.usdc")])
    assert rc == 2 and needle in capsys.readouterr().err


def test_renderer_skins_with_usdskel_and_matches_warpanim(cse169, tmp_path):
    skel = read_skel(cse169 / "head.skel")
    skin = read_skin(cse169 / "head_tex.skin", skel)
    skin.add_morph(read_morph(cse169 / "head1.morph", skin))
    pose = skel.pose_dofs()
    pose[3:6] = (0.3, -0.5, 0.2)
    path = write_usd_skel(tmp_path / "h.usdc", skel, skin, animation=pose[None], morph_animation=[[0.7]])
    stage = Usd.Stage.Open(str(path))
    meshes = [g for g in frame_geometry(stage, 0) if isinstance(g, MeshGeom)]
    assert len(meshes) == 1 and meshes[0].animated
    ours, _ = skin.deform(skel.fk(pose), [[0.7]])
    np.testing.assert_allclose(meshes[0].points, ours[0], atol=1e-5)


def test_renderer_prefers_the_baked_mesh_when_present(cse169, tmp_path):
    skel = read_skel(cse169 / "wasp.skel")
    skin = read_skin(cse169 / "wasp.skin", skel)
    stage = Usd.Stage.Open(str(write_usd_skel(tmp_path / "w.usdc", skel, skin, baked=True)))
    meshes = [g for g in frame_geometry(stage, 0) if isinstance(g, MeshGeom)]
    assert [m.path for m in meshes] == ["/World/CharacterBaked"]
    ours, _ = skin.deform(skel.fk(skel.pose_dofs()))
    np.testing.assert_allclose(meshes[0].points, ours[0], atol=1e-6)


def test_wasp_pose_scene_writes_both_characters_and_mixes_expressions(cse169, tmp_path):
    mod = load_scene_module("wasp_pose")
    sc = mod.build(mod.Config(frames=30, data_dir=str(cse169), device="cpu"))
    path = run_scene(sc, tmp_path / "wp.usdc")
    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Head/Anim"))
    w = np.array([anim.GetBlendShapeWeightsAttr().Get(f) for f in range(30)])
    assert w.shape == (30, 2) and w.min() >= 0 and w.max() <= 1
    assert np.ptp(w[:, 0]) > 0.3 and np.ptp(w[:, 1]) > 0.3  # both expressions move over time
    wasp = UsdSkel.Animation(stage.GetPrimAtPath("/World/Wasp/Anim"))
    r0 = np.asarray(wasp.GetRotationsAttr().Get(5))
    r1 = np.asarray(wasp.GetRotationsAttr().Get(6))
    assert np.abs(r0 - r1).max() > 1e-3  # wings flap


def test_wasp_pose_without_course_data_says_where_to_point(tmp_path, monkeypatch):
    from warpanim.errors import ConfigError

    monkeypatch.delenv("WARPANIM_CSE169_DATA", raising=False)
    mod = load_scene_module("wasp_pose")
    with pytest.raises(ConfigError, match="--set data_dir=FOLDER or set WARPANIM_CSE169_DATA"):
        mod.build(mod.Config(data_dir=str(tmp_path)))
