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
import textwrap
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

EXPORT = textwrap.dedent(
    """
    import sys
    import bpy

    out, scale_key = sys.argv[-2], sys.argv[-1] == "1"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 24
    scene.frame_start, scene.frame_end = 1, 12
    arm_data = bpy.data.armatures.new("Rig")
    arm = bpy.data.objects.new("Rig", arm_data)
    scene.collection.objects.link(arm)
    arm.location = (0.5, -1.0, 0.25)
    arm.rotation_euler = (0.3, 0.0, 0.6)
    arm.scale = (0.5, 0.5, 0.5)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    names = ["Root", "Mid", "Tip"]
    heads = [(0, 0, 0), (0.1, 0.2, 1.0), (0.0, -0.2, 2.0)]
    tails = [(0.1, 0.2, 1.0), (0.0, -0.2, 2.0), (0.2, 0.0, 3.0)]
    prev = None
    for k in range(3):
        b = arm_data.edit_bones.new(names[k])
        b.head, b.tail, b.roll = heads[k], tails[k], 0.4 * (k + 1)
        if prev is not None:
            b.parent, b.use_connect = prev, True
        prev = b
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.mesh.primitive_cylinder_add(vertices=8, radius=0.3, depth=3.0, location=(0, 0, 1.5), end_fill_type="NGON")
    body = bpy.context.active_object
    body.name = "Body"
    groups = [body.vertex_groups.new(name=n) for n in names]
    for v in body.data.vertices:
        f = min(max((body.matrix_world @ v.co).z, 0.0), 2.0 - 1e-6)
        a = int(f)
        groups[a].add([v.index], 1.0 - (f - a), "REPLACE")
        groups[a + 1].add([v.index], f - a, "REPLACE")
    body.parent = arm
    body.matrix_parent_inverse = arm.matrix_world.inverted()
    body.modifiers.new("Armature", "ARMATURE").object = arm
    keys = ((1, (0, 0, 0), (0, 0, 0), (1, 1, 1)), (6, (0.6, 0.2, 0.4), (0.1, 0.2, 0.0), (1, 1.5, 0.8)),
            (12, (-0.4, 0.9, 0.1), (0.0, 0.3, -0.1), (1, 1, 1)))
    for frame, rot, loc, sc in keys:
        for k, n in enumerate(names):
            p = arm.pose.bones[n]
            p.rotation_mode = "XYZ"
            p.rotation_euler = tuple(r * (k + 1) * 0.7 for r in rot)
            p.keyframe_insert("rotation_euler", frame=frame)
            if k == 0:
                p.location = loc
                p.keyframe_insert("location", frame=frame)
            if k == 1 and scale_key:
                p.scale = sc
                p.keyframe_insert("scale", frame=frame)
    bpy.ops.wm.usd_export(filepath=out, export_animation=True, export_armatures=True, export_normals=True)
    """
)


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
