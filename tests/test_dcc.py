"""DCC interchange: usd-core's validators on our exports (always), Blender's import (opt-in).

The Blender half runs scripts/dcc-check, which installs bpy 5.0.1 into
.venv-dcc (374 MB), so it runs only with WARPANIM_DCC=1 (``scripts/test --dcc``,
which CI uses).
"""

import importlib.util
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdShade

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("dcc_check", ROOT / "scripts" / "dcc" / "check.py")
check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check)


def test_validators_flag_a_known_error_so_a_clean_report_means_something(tmp_path):
    path = tmp_path / "bad.usda"
    stage = Usd.Stage.CreateNew(str(path))
    reader = UsdShade.Shader.Define(stage, "/M/st")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")  # the spec says string
    stage.Save()
    names = [e["name"] for e in check.validate(path) if e["type"] == "Error"]
    assert "MismatchedPropertyType" in names


def test_every_export_kind_passes_usd_validation(tmp_path):
    from tests.conftest import COURSE_DATA
    from warpanim.rig.creatures import creature

    blender = check.blender_python() is not None
    files = check.export(tmp_path)
    # wasp, head, crowd (skel, baked), ragdoll (course files: not in a user's clone), a
    # Blender-authored character (where bpy is installed), then particles, cloth, hair,
    # marching cubes, bodies (xforms, instancer)
    assert len(files) == (11 if COURSE_DATA is not None else 6) + blender
    # a skinned character with blend shapes in every clone: the hexapod with a target
    c = creature("hexapod", device="cpu")
    c.skin.add_morph(_lift_morph(c.skin))
    poses = np.tile(c.skeleton.pose_dofs(), (4, 1))
    poses[:, 4] = np.linspace(-0.5, 0.5, 4)
    files.append(c.write_usd(tmp_path / "hexapod.usdc", animation=poses))
    for f in files:
        assert [e for e in check.validate(f) if e["type"] == "Error"] == [], f


def _usd_skinned(path, root, times):
    """Points as USD itself skins them (UsdSkel.Cache + SkinningQuery), world space."""
    from pxr import UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(stage.GetPrimAtPath(root))
    cache.Populate(skel_root, Usd.PrimDefaultPredicate)
    mesh = stage.GetPrimAtPath(f"{root}/Mesh")
    skel_q = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root}/Skeleton")))
    skin_q = cache.GetSkinningQuery(mesh)
    out = {}
    for t in times:
        pts = UsdGeom.Mesh(mesh).GetPointsAttr().Get()
        assert skin_q.ComputeSkinnedPoints(skel_q.ComputeSkinningTransforms(t), pts, t)
        world = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(mesh))
        out[t] = np.asarray(pts, dtype=np.float64) @ world[:3, :3] + world[3, :3]
    return out


def _lift_morph(skin):
    """A blend-shape target lifting every vertex in front of z = 0 by 5 cm."""
    from warpanim.rig.morph import Morph

    idx = np.flatnonzero(skin.rest_points[:, 2] > 0)
    return Morph("lift", skin.num_vertices, idx, np.tile([0.0, 0.05, 0.0], (len(idx), 1)))


def test_expected_points_are_what_warpanim_simulated_and_what_usdskel_skins(tmp_path):
    """The points the Blender check compares with: a particle cache's are the simulator's
    particles of that frame; a skinned character's match USD's own skinning of the file."""
    from warpanim.rig.creatures import creature
    from warpanim.scene import load_scene_module, run_scene

    mod = load_scene_module("fountain")
    sc = mod.build(mod.Config(frames=6, device="cpu"))
    path = run_scene(sc, tmp_path / "p.usdc")
    alive = sc.system.alive_mask()
    sim = sc.system.positions()[alive].astype(np.float64)  # the state after frame 5
    got = check.expected(path, [5])["/World/Fountain"][5]
    assert len(sim) == len(got) > 400  # 2500/s for 5 frames
    np.testing.assert_array_equal(got, sim)
    # a skinned character (the built-in hexapod, walking its legs through random poses)
    c = creature("hexapod", device="cpu")
    sk = c.skeleton
    rng = np.random.default_rng(0)
    poses = sk.clamp(sk.pose_dofs() + rng.uniform(-0.5, 0.5, (6, sk.num_dofs)))
    poses[:, :3] = rng.uniform(-1, 1, (6, 3))  # and moving the body
    path = c.write_usd(tmp_path / "hexapod.usdc", animation=poses)
    exp = check.expected(path, [0, 2, 5])
    (name,) = [k for k in exp if k.endswith("/Mesh")]
    usd = _usd_skinned(path, name.rsplit("/", 1)[0], [0, 2, 5])
    size = np.linalg.norm(np.ptp(c.skin.rest_points, 0))
    for f in (0, 2, 5):
        assert np.abs(exp[name][f] - usd[f]).max() / size < 1e-5
    assert np.abs(usd[5] - usd[0]).max() > 0.3  # it moved


def _blender_dump(path, exp, frames, z_up=True):
    """A fake Blender dump of ``exp`` as blender_dump.py writes it: Blender's importer turns
    USD's Y-up (X, Y, Z) into its Z-up (X, -Z, Y) (a +90 degree turn about X)."""
    data = {}
    for prim, per in exp.items():
        for f in frames:
            p = per[f]
            data[f"{prim.rsplit('/', 1)[-1]}@{f}"] = np.stack([p[:, 0], -p[:, 2], p[:, 1]], 1) if z_up else p
    np.savez(str(path) + ".blender.npz", **data)
    Path(str(path) + ".blender.npz.json").write_text(json.dumps({"blender": "5.0.1"}))


def test_the_blender_comparison_passes_a_faithful_dump_and_fails_an_error_of_twice_the_tolerance(tmp_path):
    """The comparison the Blender test relies on: a dump equal to the USD source passes, one
    point off by 2e-5 of the model size, or a dump left in Y-up, fails."""
    from warpanim.scene import load_scene_module, run_scene

    mod = load_scene_module("flag")
    path = run_scene(mod.build(mod.Config(frames=6, nx=10, ny=6, device="cpu")), tmp_path / "cloth.usdc")
    frames = check.frames_of(path)
    assert frames == [0, 1, 3, 5]
    exp = check.expected(path, frames)
    assert {"/World/Flag", "/World/Pole", "/World/Ground"} <= set(exp)
    _blender_dump(path, exp, frames)
    assert check.compare(tmp_path / "ok.json", [path])
    report = json.loads((tmp_path / "ok.json").read_text())
    rows = {p["prim"]: p for p in report["files"][0]["prims"]}
    assert rows["/World/Flag"]["blender_object"] == "Flag"
    assert all(fr["max_error_relative"] == 0 for fr in rows["/World/Flag"]["frames"].values())
    flag = exp["/World/Flag"]
    size = np.linalg.norm(np.ptp(np.concatenate(list(flag.values())), 0))
    flag[3] = flag[3].copy()
    flag[3][7, 1] += 2e-5 * size
    _blender_dump(path, exp, frames)
    assert not check.compare(tmp_path / "off.json", [path])
    err = json.loads((tmp_path / "off.json").read_text())["files"][0]["prims"]
    err = {p["prim"]: p for p in err}["/World/Flag"]["frames"]["3"]["max_error_relative"]
    assert err == pytest.approx(2e-5, rel=1e-3)
    _blender_dump(path, check.expected(path, frames), frames, z_up=False)  # Y-up: no turn
    assert not check.compare(tmp_path / "zup.json", [path])


@pytest.mark.skipif(
    os.environ.get("WARPANIM_DCC") != "1",
    reason="Blender check is opt-in: WARPANIM_DCC=1 or scripts/test --dcc (installs bpy 5.0.1, 374 MB)",
)
def test_blender_imports_every_export_kind_within_1e5_of_warpanim():
    report_path = ROOT / "out" / "dcc" / "report.json"
    report_path.unlink(missing_ok=True)  # a report left by an earlier run must not pass this one
    r = subprocess.run([str(ROOT / "scripts" / "dcc-check")], capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads(report_path.read_text())
    assert report["pass"] and report["files"]
    for f in report["files"]:
        assert f["blender"] == "5.0.1" and f["validation_errors"] == []
        assert f["prims"], f["file"]  # Blender's import was compared with the file's prims
        for p in f["prims"]:
            assert p["blender_object"] is not None and p["frames"], (f["file"], p["prim"])
            for fr in p["frames"].values():
                assert fr["max_error_relative"] <= 1e-5
        assert any(fr["points"] > 0 for p in f["prims"] for fr in p["frames"].values()), f["file"]
