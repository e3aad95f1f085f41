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


def test_every_export_kind_passes_usd_validation(tmp_path, cse169):
    files = check.export(tmp_path)
    assert (
        len(files) == 10
    )  # wasp, head, crowd (skel, baked), particles, cloth, hair, marching cubes, bodies (xforms, instancer)
    for f in files:
        assert [e for e in check.validate(f) if e["type"] == "Error"] == [], f


def test_expected_points_for_a_particle_cache_are_its_time_samples(tmp_path):
    from warpanim.scene import load_scene_module, run_scene

    mod = load_scene_module("fountain")
    path = run_scene(mod.build(mod.Config(frames=6, device="cpu")), tmp_path / "p.usdc")
    exp = check.expected(path, [5])
    stage = Usd.Stage.Open(str(path))
    pts = stage.GetPrimAtPath("/World/Fountain").GetAttribute("points").Get(5)
    np.testing.assert_array_equal(exp["/World/Fountain"][5], np.asarray(pts, dtype=np.float64))


@pytest.mark.skipif(
    os.environ.get("WARPANIM_DCC") != "1",
    reason="Blender check is opt-in: WARPANIM_DCC=1 or scripts/test --dcc (installs bpy 5.0.1, 374 MB)",
)
def test_blender_imports_every_export_kind_within_1e5_of_warpanim():
    r = subprocess.run([str(ROOT / "scripts" / "dcc-check")], capture_output=True, text=True, timeout=1200)
    report = json.loads((ROOT / "out" / "dcc" / "report.json").read_text())
    assert r.returncode == 0, r.stdout + r.stderr
    assert report["pass"] and report["files"]
    for f in report["files"]:
        assert f["blender"] == "5.0.1" and f["validation_errors"] == []
        for p in f["prims"]:
            for fr in p["frames"].values():
                assert fr["max_error_relative"] <= 1e-5
