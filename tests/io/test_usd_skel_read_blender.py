"""Blender 5.0.1's own USD export of a skinned armature, read and played by warpanim (opt-in).

Blender writes a Z-up stage, a SkelRoot with time-sampled object transforms
(the armature moved, turned and scaled by 0.5), bones with rest rotations and
rolls, a quad tube with n-gon caps and faceVarying normals, a
``geomBindTransform`` and keyed bone rotations, location and scale. Each
case is compared with UsdSkel's ``ComputeSkinnedPoints`` at several times.
Needs bpy (``scripts/dcc-check`` installs it into ``.venv-dcc``), so it runs
only with ``WARPANIM_DCC=1``; ``WARPANIM_DCC_PYTHON`` names another bpy Python.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pxr")

ROOT = Path(__file__).resolve().parents[2]
BPY = Path(os.environ.get("WARPANIM_DCC_PYTHON", ROOT / ".venv-dcc" / "bin" / "python"))

pytestmark = [
    pytest.mark.skipif(os.environ.get("WARPANIM_DCC") != "1", reason="Blender check is opt-in: WARPANIM_DCC=1"),
    pytest.mark.skipif(not BPY.exists(), reason=f"no bpy Python at {BPY} (run scripts/dcc-check once)"),
]

EXPORT = (ROOT / "scripts" / "dcc" / "blender_armature.py").read_text()


def _export(tmp_path, scale_key=False) -> str:
    script = tmp_path / "export.py"
    script.write_text(EXPORT)
    out = tmp_path / "blender.usda"
    r = subprocess.run(
        [str(BPY), str(script), "--", str(out), "1" if scale_key else "0"], capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0 and out.exists(), r.stdout + r.stderr
    return str(out)


def test_blender_export_plays_as_usdskel_skins_it(tmp_path):
    from warpanim.io.usd_anim import read_usd_anim
    from warpanim.io.usd_skel_read import read_usd_skins

    from .test_usd_skel_read import usdskel_points

    path = _export(tmp_path)
    (b,) = read_usd_skins(path, device="cpu")
    assert b.mesh_path.endswith("/Body/Cylinder") and b.skeleton.num_joints == 3
    clip = read_usd_anim(path, b.skeleton)
    times = (1.0, 3.5, 6.0, 9.0, 12.0)
    pts, _ = b.skin.deform(b.skeleton.fk(clip.evaluate(np.asarray(times) / 24.0)))
    for n, tc in enumerate(times):
        ref = usdskel_points(path, b.mesh_path, tc)
        size = float(np.ptp(ref, axis=0).max())
        assert np.abs(pts[n] - ref[b.point_index]).max() < 1e-5 * size, tc


def test_blender_keyed_bone_scale_warns_and_world_matrices_keep_it(tmp_path):
    from warpanim.io.usd_anim import read_usd_anim
    from warpanim.io.usd_skel_read import read_usd_skins

    path = _export(tmp_path, scale_key=True)
    (b,) = read_usd_skins(path, device="cpu")
    with pytest.warns(UserWarning, match="joint scales are not supported"):
        clip = read_usd_anim(path, b.skeleton)
    from .test_usd_skel_read import usdskel_points

    times = (1.0, 4.0, 6.0, 10.0)
    pts, _ = b.skin.deform(clip.world_matrices(np.asarray(times) / 24.0))  # scales kept
    for n, tc in enumerate(times):
        ref = usdskel_points(path, b.mesh_path, tc)
        assert np.abs(pts[n] - ref[b.point_index]).max() < 1e-5 * float(np.ptp(ref, axis=0).max()), tc


def test_blender_export_through_warpanim_back_into_blender_gives_the_same_meshes(tmp_path):
    """Blender export -> warpanim read -> warpanim export -> Blender import: Blender's evaluated
    mesh equals warpanim's skinned points (and so UsdSkel's on the original file)."""
    import json

    from warpanim.io.usd_anim import read_usd_anim
    from warpanim.io.usd_skel import write_usd_skel
    from warpanim.io.usd_skel_read import read_usd_skins

    path = _export(tmp_path)
    (b,) = read_usd_skins(path, device="cpu")
    clip = read_usd_anim(path, b.skeleton)
    frames = list(range(1, 13))
    dofs = clip.evaluate(np.asarray(frames) / 24.0)
    out = write_usd_skel(tmp_path / "warpanim.usda", b.skeleton, b.skin, animation=dofs, fps=24.0, start=1)
    ours, _ = b.skin.deform(b.skeleton.fk(dofs))
    dump = tmp_path / "dump.npz"
    check = [1, 6, 9, 12]
    r = subprocess.run(
        [str(BPY), str(ROOT / "scripts" / "dcc" / "blender_dump.py"), str(dump), json.dumps(check), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    got = np.load(dump)
    from_blender = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Blender Z-up -> warpanim Y-up
    keys = [k for k in got.files if k.endswith(f"@{check[0]}") and got[k].shape == ours[0].shape]
    assert keys, got.files
    obj = keys[0].rsplit("@", 1)[0]
    size = float(np.ptp(ours[0], axis=0).max())
    for f in check:
        err = np.abs(got[f"{obj}@{f}"] @ from_blender.T - ours[frames.index(f)]).max()
        assert err < 1e-5 * size, (f, err, size)
