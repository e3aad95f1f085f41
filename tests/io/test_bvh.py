"""BVH in and out: every rotation order against an independent float64 reader, position
channels on any joint, End Sites, CRLF/BOM, scale, round trips, file:line errors, convert.

The fixtures are written here (no downloads). The reference reader below knows
nothing of warpanim: it multiplies ``T(p) R_1 R_2 R_3`` (channels in listed
order, degrees; position channels replacing the OFFSET's components, as
Blender's importer reads them) down the hierarchy in float64.
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import ParseError
from warpanim.io.bvh import read_bvh, write_bvh

ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


def _bvh_text(order: str, frames: int = 6, seed: int = 0, root_name="mixamorig:Hips", pos_first=True) -> str:
    """A small character: a 6-channel root, a spine and arm chain in ``order``, a joint with
    position channels of its own, two End Sites; angles up to +-180 degrees."""
    rng = np.random.default_rng(seed)
    rot = " ".join(f"{a}rotation" for a in order)
    root_ch = f"Xposition Yposition Zposition {rot}" if pos_first else f"{rot} Xposition Yposition Zposition"
    text = f"""HIERARCHY
ROOT {root_name}
{{
  OFFSET 1.5 90.0 -2.0
  CHANNELS 6 {root_ch}
  JOINT Spine
  {{
    OFFSET 0.0 10.0 0.5
    CHANNELS 3 {rot}
    JOINT LeftArm
    {{
      OFFSET 15.0 5.0 0.0
      CHANNELS 3 {rot}
      End Site
      {{
        OFFSET 20.0 0.0 0.0
      }}
    }}
    JOINT Slider
    {{
      OFFSET -4.0 3.0 1.0
      CHANNELS 4 Yposition {rot}
      JOINT Tip
      {{
        OFFSET 0.0 8.0 0.0
        CHANNELS 6 Zposition Xposition Yposition {rot}
        End Site
        {{
          OFFSET 0.0 5.0 0.0
        }}
      }}
    }}
  }}
}}
MOTION
Frames: {frames}
Frame Time: 0.0333333
"""
    width = 6 + 3 + 3 + 4 + 6
    rows = []
    for _ in range(frames):
        v = rng.uniform(-180.0, 180.0, width)
        v[[0, 1, 2]] = rng.uniform(-50, 50, 3) + [0, 90, 0]
        # position channel values: the root's x y z (or after the rotations), the slider's y, the tip's z x y
        if not pos_first:
            v[[0, 1, 2, 3, 4, 5]] = np.concatenate([v[3:6], v[0:3]])
        v[12] = rng.uniform(-5, 5)
        v[16:19] = rng.uniform(-5, 5, 3)
        rows.append(" ".join(f"{x:.6f}" for x in v))
    return text + "\n".join(rows) + "\n"


def _ref_positions(text: str) -> tuple[list[str], np.ndarray, float]:
    """Independent float64 BVH reader: joint names (End Sites as ``<parent>_end``) and world
    positions ``[F, J, 3]`` in file units, depth first in file order."""
    toks = text.replace("{", " { ").replace("}", " } ").split()
    i = 0
    joints = []  # (name, parent, offset, channels)
    stack = []
    while toks[i] != "MOTION":
        t = toks[i]
        if t in ("ROOT", "JOINT"):
            joints.append([toks[i + 1], stack[-1] if stack else -1, None, []])
            i += 2
        elif t == "End":
            joints.append([joints[stack[-1]][0] + "_end", stack[-1], None, []])
            i += 2
        elif t == "{":
            stack.append(len(joints) - 1)
            i += 1
        elif t == "}":
            stack.pop()
            i += 1
        elif t == "OFFSET":
            joints[stack[-1]][2] = np.array([float(x) for x in toks[i + 1 : i + 4]])
            i += 4
        elif t == "CHANNELS":
            n = int(toks[i + 1])
            joints[stack[-1]][3] = toks[i + 2 : i + 2 + n]
            i += 2 + n
        else:
            i += 1
    nf = int(toks[i + 2])
    dt = float(toks[i + 5])
    data = np.array([float(x) for x in toks[i + 6 :]]).reshape(nf, -1)

    def rot(axis, deg):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        k = "XYZ".index(axis)
        m = np.eye(3)
        a, b = [x for x in range(3) if x != k]
        m[a, a], m[a, b], m[b, a], m[b, b] = c, -s, s, c
        if k == 1:  # about y: [[c, 0, s], [0, 1, 0], [-s, 0, c]]
            m[a, b], m[b, a] = s, -s
        return m

    out = np.zeros((nf, len(joints), 3))
    for f in range(nf):
        col = 0
        world = []
        for _name, parent, offset, chans in joints:
            p = offset.copy()
            r = np.eye(3)
            for c in chans:
                v = data[f, col]
                col += 1
                if c.endswith("position"):
                    p["XYZ".index(c[0])] = v
                else:
                    r = r @ rot(c[0], v)
            m = np.eye(4)
            m[:3, :3], m[:3, 3] = r, p
            w = world[parent] @ m if parent >= 0 else m
            world.append(w)
            out[f, len(world) - 1] = w[:3, 3]
    return [j[0] for j in joints], out, dt


@pytest.mark.parametrize("order", ORDERS)
def test_joint_positions_match_an_independent_reader_in_every_rotation_order(tmp_path, order):
    text = _bvh_text(order, seed=ORDERS.index(order))
    path = tmp_path / f"walk_{order}.bvh"
    path.write_text(text)
    sk, clip = read_bvh(path, scale=0.01)
    names, want, dt = _ref_positions(text)
    assert sk.original_names == names
    k = np.arange(clip.num_frames)
    got = sk.joint_positions(clip.evaluate(k * dt))
    np.testing.assert_allclose(got, 0.01 * want, atol=2e-6)


def test_rotation_channels_after_positions_and_position_channels_on_inner_joints(tmp_path):
    text = _bvh_text("YXZ", seed=7, pos_first=False)
    path = tmp_path / "mixed.bvh"
    path.write_text(text)
    sk, clip = read_bvh(path)
    names, want, dt = _ref_positions(text)
    got = sk.joint_positions(clip.evaluate(np.arange(clip.num_frames) * dt))
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-4)  # file units (cm): float32 of ~100
    slider = sk.original_names.index("Slider")
    assert [d.name for d in sk.joints[slider].dofs] == ["ty", "rz", "rx", "ry"]
    assert sk.offsets[slider].tolist() == [-4.0, 0.0, 1.0]  # y comes from the channel
    assert sk.pose_dofs()[sk.dof_index("Slider.ty")] == 3.0  # the rest value is the OFFSET's


def test_names_end_sites_and_frames(tmp_path):
    path = tmp_path / "names.bvh"
    path.write_text(_bvh_text("ZXY"))
    sk, clip = read_bvh(path)
    assert sk.original_names[0] == "mixamorig:Hips" and sk.joint_names[0] == "mixamorig_Hips"
    assert "LeftArm_end" in sk.original_names and "Tip_end" in sk.original_names
    end = sk.original_names.index("LeftArm_end")
    assert sk.joints[end].dofs == [] and sk.original_names[sk.parents[end]] == "LeftArm"
    assert sk.bvh_channels[0][:3] == ["Xposition", "Yposition", "Zposition"] and sk.bvh_channels[end] is None
    assert clip.frame_time == 0.0333333 and clip.num_frames == 6
    rows = np.array([[float(x) for x in line.split()] for line in path.read_text().splitlines()[-6:]])
    # frame k at k * frame_time: the root's X position and the spine's first listed rotation (Z, applied last)
    f = clip.evaluate(np.arange(6) * clip.frame_time)
    np.testing.assert_allclose(f[:, sk.dof_index("mixamorig_Hips.tx")], rows[:, 0], rtol=1e-6)
    np.testing.assert_allclose(f[:, sk.dof_index("Spine.rz")], np.radians(rows[:, 6]), rtol=1e-5, atol=1e-6)
    assert wa.read_bvh is read_bvh and wa.write_bvh is write_bvh


def test_crlf_bom_and_tabs_read_the_same(tmp_path):
    text = _bvh_text("XZY", seed=3)
    a, b = tmp_path / "lf.bvh", tmp_path / "crlf.bvh"
    a.write_text(text)
    b.write_bytes(b"\xef\xbb\xbf" + text.replace("  ", "\t").replace("\n", "\r\n").encode())
    (sa, ca), (sb, cb) = read_bvh(a), read_bvh(b)
    assert sa.original_names == sb.original_names
    np.testing.assert_array_equal(ca.frames, cb.frames)


def test_scale_multiplies_every_length(tmp_path):
    path = tmp_path / "s.bvh"
    path.write_text(_bvh_text("XYZ", seed=4))
    s1, c1 = read_bvh(path)
    s2, c2 = read_bvh(path, scale=0.0254)
    t = np.arange(6) * c1.frame_time
    np.testing.assert_allclose(
        s2.joint_positions(c2.evaluate(t)), 0.0254 * s1.joint_positions(c1.evaluate(t)), atol=1e-5
    )


def test_a_written_file_reads_back_identically(tmp_path):
    src = tmp_path / "src.bvh"
    src.write_text(_bvh_text("YZX", seed=5, pos_first=False))
    sk, clip = read_bvh(src)
    out = write_bvh(tmp_path / "out" / "copy.bvh", sk, clip)
    sk2, clip2 = read_bvh(out)
    assert sk2.original_names == sk.original_names and sk2.parents.tolist() == sk.parents.tolist()
    assert sk2.bvh_channels == sk.bvh_channels and sk2.dof_names == sk.dof_names
    np.testing.assert_array_equal(sk2.offsets, sk.offsets)
    np.testing.assert_array_equal(sk2.pose_dofs(), sk.pose_dofs())
    assert clip2.frame_time == clip.frame_time
    np.testing.assert_allclose(clip2.frames, clip.frames, rtol=1e-14, atol=1e-14)
    t = np.arange(clip.num_frames) * clip.frame_time
    np.testing.assert_array_equal(clip2.evaluate(t), clip.evaluate(t))
    # writing what was read back gives the same text
    again = write_bvh(tmp_path / "again.bvh", sk2, clip2)
    assert again.read_text() == out.read_text()
    assert not list((tmp_path / "out").glob(".*tmp*"))


def test_a_course_style_skeleton_writes_as_bvh_and_plays_the_same(tmp_path):
    from warpanim.anim import BakedClip
    from warpanim.rig.skeleton import DOF, Joint, Skeleton

    sk = Skeleton(
        [
            Joint("root", -1, (0.0, 1.0, 0.0), [DOF(n) for n in ("tx", "ty", "tz", "rx", "ry", "rz")]),
            Joint("knee_l", 0, (0.1, -0.5, 0.0), [DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("foot_l", 1, (0.0, -0.4, 0.1), []),
        ],
        device="cpu",
    )
    frames = np.random.default_rng(0).uniform(-2, 2, (4, sk.num_dofs))
    clip = BakedClip(frames, 30.0, device="cpu")
    path = write_bvh(tmp_path / "course.bvh", sk, clip)
    assert "CHANNELS 3 Zrotation Yrotation Xrotation" in path.read_text()
    sk2, clip2 = read_bvh(path)
    t = np.arange(4) / 30.0
    np.testing.assert_allclose(sk2.joint_positions(clip2.evaluate(t)), sk.joint_positions(clip.evaluate(t)), atol=1e-5)


@pytest.mark.parametrize(
    "edit, line, needle",
    [
        (lambda s: s.replace("HIERARCHY", "HIERARCHIE"), 1, "expected 'HIERARCHY'"),
        (lambda s: s.replace("Xrotation", "Xrotashun", 1), 5, "unknown channel 'Xrotashun'"),
        (lambda s: s.replace("OFFSET 0.0 10.0 0.5", "OFFSET 0.0 ten 0.5"), 8, "expected a number after OFFSET"),
        (lambda s: s.replace("OFFSET 0.0 10.0 0.5", ""), 6, "JOINT Spine: no OFFSET"),
        (lambda s: s.replace("End Site", "End Sight", 1), 14, "expected 'End Site'"),
        (lambda s: s.replace("MOTION", "MOVEMENT"), 35, "expected 'MOTION'"),
        (lambda s: s.replace("Frames: 6", "Frames: 7"), 43, "Frames: says 7 but the file ends after 6 frames"),
        (lambda s: s.replace("Frames: 6", "Frames: 5"), 43, "more data than Frames: 5"),
        (lambda s: s.replace("Frame Time: 0.0333333", "Frame Time: -1"), 37, "Frame Time: must be > 0"),
        (lambda s: s.rsplit(" ", 1)[0] + "\n", 43, "the hierarchy has 22 channels"),
        (lambda s: s.rstrip("\n") + " 1.0\n", 43, "more than the hierarchy's 22 channel values"),
        (lambda s: s.replace(s.splitlines()[37].split()[0], "nan", 1), 38, "not finite"),
        (lambda s: s[: s.index("MOTION") - 2], 33, "missing its '}'"),
        (lambda s: s.replace("CHANNELS 3", "CHANNELS 9", 1), 9, "at most 6 channels"),
        (lambda s: s.replace("ROOT mixamorig:Hips", "ROOT"), 3, "expected a joint name"),
    ],
)
def test_malformed_files_give_file_line_errors(tmp_path, edit, line, needle):
    path = tmp_path / "bad.bvh"
    path.write_text(edit(_bvh_text("XYZ")))
    with pytest.raises(ParseError) as exc:
        read_bvh(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}:"), msg
    assert exc.value.line == line, msg
    if needle:
        assert needle in msg, msg


def test_truncations_never_crash_or_pass_silently(tmp_path):
    """Every prefix of a file (cut at a token) either reads or raises a ParseError with a line."""
    text = _bvh_text("ZYX", frames=2)
    cuts = sorted({m.start() for m in re.finditer(r"\s", text)})
    path = tmp_path / "cut.bvh"
    for c in cuts[::3]:
        path.write_text(text[:c])
        try:
            read_bvh(path)
        except ParseError as exc:
            assert 1 <= exc.line <= text[:c].count("\n") + 1


def test_convert_writes_a_usdskel_character_with_a_capsule_skin(tmp_path, capsys):
    from pxr import Usd, UsdSkel

    from warpanim.cli import main

    src = tmp_path / "walk.bvh"
    src.write_text(_bvh_text("ZXY"))
    out = tmp_path / "walk.usdc"
    assert main(["convert", str(src), "--out", str(out), "--scale", "0.01"]) == 0
    said = capsys.readouterr().out
    assert "7 joints" in said and "6 frames at 30" in said and "capsule skin" in said
    stage = Usd.Stage.Open(str(out))
    skels = [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    meshes = [p for p in stage.Traverse() if p.GetTypeName() == "Mesh"]
    assert len(skels) == 1 and meshes
    assert UsdSkel.BindingAPI(meshes[0]).GetJointIndicesAttr().Get() is not None
    sk, clip = read_bvh(src, scale=0.01)
    back, _ = wa.read_usd_skel(out, device="cpu")
    assert back.num_joints == sk.num_joints
    anim = wa.read_usd_anim(out, back)
    t = np.arange(clip.num_frames) * clip.frame_time
    np.testing.assert_allclose(
        back.joint_positions(anim.evaluate(anim.range[0] + np.arange(clip.num_frames) / anim.fps)),
        sk.joint_positions(clip.evaluate(t)),
        atol=1e-4,
    )
    assert main(["convert", str(src), str(src), "--out", str(out)]) == 2
