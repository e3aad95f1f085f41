"""`warpanim convert`, UsdSkel evaluation in the renderer, and the wasp_pose scene."""

import numpy as np
import pytest
from pxr import Usd, UsdSkel

from warpanim.cli import main
from warpanim.io.cse169 import read_morph, read_skel, read_skin
from warpanim.io.usd_skel import write_usd_skel
from warpanim.render.stage_geometry import MeshGeom, frame_geometry
from warpanim.scene import load_scene_module, run_scene


def _files(request, kind):
    """``(skel, skin, [morphs])`` paths: the hexapod's, written by the tests (every clone), or
    the course's head / wasp (skipped without ../shared)."""
    if kind == "hexapod":
        f = request.getfixturevalue("course_format")
        return f["skel"], f["skin"], [f["morph_a"], f["morph_b"]]
    d = request.getfixturevalue("cse169")
    if kind == "head":
        return d / "head.skel", d / "head_tex.skin", [d / "head1.morph", d / "head2.morph"]
    return d / "wasp.skel", d / "wasp.skin", []


def _rig(request, kind, morphs=0):
    skel_path, skin_path, morph_paths = _files(request, kind)
    skel = read_skel(skel_path)
    skin = read_skin(skin_path, skel)
    for m in morph_paths[:morphs]:
        skin.add_morph(read_morph(m, skin))
    return skel, skin


@pytest.mark.parametrize(
    "kind, summary",
    [
        ("hexapod", "21 joints, 48 DOFs, 4998 vertices, 7104 triangles, 2 blend shapes"),
        ("head", "1 joints, 6 DOFs, 3078 vertices, 1458 triangles, 2 blend shapes"),
    ],
)
def test_convert_writes_usdskel_from_course_files(request, tmp_path, capsys, kind, summary):
    skel_path, skin_path, morphs = _files(request, kind)
    out = tmp_path / f"{kind}.usda"
    rc = main(["convert", str(skel_path), str(skin_path), *map(str, morphs), "--out", str(out)])
    assert rc == 0
    assert summary in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    mesh = stage.GetPrimAtPath(f"/World/{skel_path.stem}/Mesh")
    assert list(UsdSkel.BindingAPI(mesh).GetBlendShapesAttr().Get()) == [m.stem for m in morphs]


@pytest.mark.parametrize(
    "files,needle",
    [
        (["skin"], "expected SKEL [SKIN]"),
        (["skel", "morph_a"], "a .morph needs the .skin"),
        (["skel", "missing.skin"], "missing.skin:0: no such file"),
    ],
)
def test_convert_bad_arguments_exit_2(course_format, tmp_path, capsys, files, needle):
    paths = [str(course_format.get(f, course_format["skel"].parent / f)) for f in files]
    rc = main(["convert", *paths, "--out", str(tmp_path / "x.usdc")])
    assert rc == 2 and needle in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["hexapod", "head"])
def test_renderer_skins_with_usdskel_and_matches_warpanim(request, tmp_path, kind):
    skel, skin = _rig(request, kind, morphs=1)
    pose = skel.pose_dofs()
    pose[3:6] = (0.3, -0.5, 0.2)
    path = write_usd_skel(tmp_path / "h.usdc", skel, skin, animation=pose[None], morph_animation=[[0.7]])
    stage = Usd.Stage.Open(str(path))
    meshes = [g for g in frame_geometry(stage, 0) if isinstance(g, MeshGeom)]
    assert len(meshes) == 1 and meshes[0].animated
    ours, _ = skin.deform(skel.fk(pose), [[0.7]])
    np.testing.assert_allclose(meshes[0].points, ours[0], atol=1e-5)
    assert np.abs(ours[0] - skin.rest_points).max() > 0.05  # posed and morphed, not the rest mesh


@pytest.mark.parametrize("kind", ["hexapod", "wasp"])
def test_renderer_prefers_the_baked_mesh_when_present(request, tmp_path, kind):
    skel, skin = _rig(request, kind)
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
