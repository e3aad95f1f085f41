"""Retargeting: name conventions, rest-frame compensation, and a Mixamo-style BVH walk on the
built-in biped (feet planted as well as the source's, scaled, and above the ground).

The walk is written here: a Mixamo hierarchy in centimetres, T-pose rest, hips travelling
at 1 m/s, each leg solved in closed form (two-bone IK in the sagittal plane) so its
ankle stays put through 60% of the cycle and lifts on an arc in the rest.
"""

import math
import re

import numpy as np
import pytest

import warpanim as wa
from warpanim.anim import BakedClip, match_joints, retarget
from warpanim.anim.retarget import fk64, split_name
from warpanim.errors import ValidationError
from warpanim.io.bvh import read_bvh
from warpanim.rig.skeleton import DOF, Joint, Skeleton

THIGH = SHIN = 46.0  # cm: the biped's 0.42 m : 0.42 m proportions
HIP_Y, FPS, SPEED, CYCLE, STANCE, LIFT = 92.0, 60.0, 100.0, 1.0, 0.6, 8.0


def _mixamo_bvh(frames: int) -> str:
    rot = "CHANNELS 3 Zrotation Xrotation Yrotation"

    def leg(side, x):
        return f"""    JOINT mixamorig:{side}UpLeg
    {{
      OFFSET {x} -5.0 0.0
      {rot}
      JOINT mixamorig:{side}Leg
      {{
        OFFSET 0.0 -{THIGH} 0.0
        {rot}
        JOINT mixamorig:{side}Foot
        {{
          OFFSET 0.0 -{SHIN} 0.0
          {rot}
          JOINT mixamorig:{side}ToeBase
          {{
            OFFSET 0.0 -3.0 12.0
            {rot}
            End Site
            {{
              OFFSET 0.0 0.0 5.0
            }}
          }}
        }}
      }}
    }}
"""

    def arm(side, x):
        return f"""          JOINT mixamorig:{side}Shoulder
          {{
            OFFSET {x * 6} 10.0 0.0
            {rot}
            JOINT mixamorig:{side}Arm
            {{
              OFFSET {x * 12} 0.0 0.0
              {rot}
              JOINT mixamorig:{side}ForeArm
              {{
                OFFSET {x * 26} 0.0 0.0
                {rot}
                JOINT mixamorig:{side}Hand
                {{
                  OFFSET {x * 24} 0.0 0.0
                  {rot}
                  End Site
                  {{
                    OFFSET {x * 8} 0.0 0.0
                  }}
                }}
              }}
            }}
          }}
"""

    return (
        f"""HIERARCHY
ROOT mixamorig:Hips
{{
  OFFSET 0.0 {HIP_Y + 5.0} 0.0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT mixamorig:Spine
  {{
    OFFSET 0.0 10.0 0.0
    {rot}
    JOINT mixamorig:Spine1
    {{
      OFFSET 0.0 12.0 0.0
      {rot}
      JOINT mixamorig:Spine2
      {{
        OFFSET 0.0 12.0 0.0
        {rot}
        JOINT mixamorig:Neck
        {{
          OFFSET 0.0 15.0 0.0
          {rot}
          JOINT mixamorig:Head
          {{
            OFFSET 0.0 10.0 0.0
            {rot}
            End Site
            {{
              OFFSET 0.0 18.0 0.0
            }}
          }}
        }}
"""
        + arm("Left", 1.0)
        + arm("Right", -1.0)
        + """      }
    }
  }
"""
        + leg("Left", 9.0)
        + leg("Right", -9.0)
        + f"""}}
MOTION
Frames: {frames}
Frame Time: {1.0 / FPS!r}
"""
    )


def _leg_angles(t, phase):
    """Hip, knee, ankle angles (deg about X) of one leg at times ``t`` and its ankle (y, z) (cm)."""
    hip_z = SPEED * t
    u = np.mod(t / CYCLE + phase, 1.0)
    cycle_start = t - u * CYCLE
    stride = SPEED * CYCLE
    plant = SPEED * (cycle_start + 0.5 * STANCE * CYCLE)  # under the hip at mid-stance
    swing = np.clip((u - STANCE) / (1 - STANCE), 0, 1)
    z = np.where(u < STANCE, plant, plant + stride * (0.5 - 0.5 * np.cos(math.pi * swing)))
    y = np.where(u < STANCE, 0.0, LIFT * np.sin(math.pi * swing))
    ankle_y = 8.0 + y  # the ankle 8 cm above the ground when planted
    hip_y = HIP_Y
    dy, dz = ankle_y - hip_y, z - hip_z
    d = np.hypot(dy, dz)
    cos_g = (THIGH**2 + SHIN**2 - d**2) / (2 * THIGH * SHIN)
    bend = math.pi - np.arccos(np.clip(cos_g, -1, 1))  # knee flexion, shin back
    phi = np.arctan2(-dz, -dy)  # +X rotation swings a hanging bone backward (-z)
    delta = np.arctan2(SHIN * np.sin(bend), THIGH + SHIN * np.cos(bend))
    hip = phi - delta
    return np.degrees(hip), np.degrees(bend), np.degrees(-(hip + bend)), ankle_y, z


def _walk_file(tmp_path, seconds=2.0):
    t = np.arange(int(seconds * FPS) + 1) / FPS
    text = _mixamo_bvh(len(t))
    sk_probe, _ = _probe(text, tmp_path)
    rows = []
    for tk in t:
        vals = {}
        vals["mixamorig:Hips"] = [0.0, HIP_Y + 5.0, SPEED * tk, 0.0, 0.0, 0.0]
        for side, phase in (("Left", 0.0), ("Right", 0.5)):
            h, kn, a, _, _ = _leg_angles(np.array([tk]), phase)
            vals[f"mixamorig:{side}UpLeg"] = [0.0, h[0], 0.0]
            vals[f"mixamorig:{side}Leg"] = [0.0, kn[0], 0.0]
            vals[f"mixamorig:{side}Foot"] = [0.0, a[0], 0.0]
            sign = 1.0 if side == "Left" else -1.0
            vals[f"mixamorig:{side}Arm"] = [
                -sign * 70.0,
                20.0 * math.sin(2 * math.pi * tk + (side == "Left") * math.pi),
                0.0,
            ]
        vals["mixamorig:Spine1"] = [0.0, 3.0, 5.0 * math.sin(2 * math.pi * tk)]
        row = []
        for name, chans in zip(sk_probe.original_names, sk_probe.bvh_channels):
            if chans is None:
                continue
            row += vals.get(name, [0.0] * len(chans))
        rows.append(" ".join(f"{v:.9f}" for v in row))
    path = tmp_path / "mixamo_walk.bvh"
    path.write_text(text + "\n".join(rows) + "\n")
    return path


def _probe(text, tmp_path):
    """The hierarchy alone (one zero frame), to learn the channel order."""
    p = tmp_path / "probe.bvh"
    sk_text = text.split("MOTION")[0] + "MOTION\nFrames: 1\nFrame Time: 0.1\n"
    width = sum(int(m) for m in re.findall(r"CHANNELS (\d)", sk_text))
    p.write_text(sk_text + " ".join(["0"] * width) + "\n")
    return read_bvh(p)


def _planted_slide(feet_xz, planted):
    """Largest horizontal travel of a foot over a run of planted frames (m)."""
    worst = 0.0
    for f in range(feet_xz.shape[1]):
        run = []
        for k in range(len(planted)):
            if planted[k, f]:
                run.append(feet_xz[k, f])
            elif run:
                worst = max(worst, float(np.linalg.norm(np.ptp(np.array(run), axis=0))))
                run = []
        if run:
            worst = max(worst, float(np.linalg.norm(np.ptp(np.array(run), axis=0))))
    return worst


def test_names_follow_the_common_conventions():
    assert split_name("mixamorig:LeftUpLeg") == ("L", "upleg")
    assert split_name("thigh.R") == ("R", "thigh")
    assert split_name("hip_L") == ("L", "hip")
    assert split_name("upperarm_l") == ("L", "upperarm")
    assert split_name("RightHand") == ("R", "hand")
    assert split_name("l_foot") == ("L", "foot")
    assert split_name("Head") == ("", "head")


def test_a_mixamo_skeleton_maps_onto_the_biped(tmp_path):
    src, _ = read_bvh(_walk_file(tmp_path, seconds=0.1), scale=0.01)
    biped = wa.creature("biped").skeleton
    m = match_joints(src, biped)
    want = {
        "pelvis": "mixamorig_Hips",
        "spine": "mixamorig_Spine",
        "chest": "mixamorig_Spine2",
        "neck": "mixamorig_Neck",
        "head": "mixamorig_Head",
        "shoulder_L": "mixamorig_LeftArm",  # Mixamo's Shoulder is the clavicle
        "elbow_L": "mixamorig_LeftForeArm",
        "hand_L": "mixamorig_LeftHand",
        "hip_R": "mixamorig_RightUpLeg",
        "knee_R": "mixamorig_RightLeg",
        "ankle_R": "mixamorig_RightFoot",
    }
    for k, v in want.items():
        assert m[k] == v, (k, m.get(k))
    # other conventions: Blender's .L/.R and lower-case _l/_r
    other = Skeleton(
        [
            Joint("pelvis", -1, (0, 0, 0), [DOF("tx"), DOF("ty"), DOF("tz"), DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("thigh.L", 0, (0.1, 0, 0), [DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("calf_l", 1, (0, -0.4, 0), [DOF("rx")]),
            Joint("upperarm_r", 0, (0, 0.5, 0), [DOF("rx")]),
        ],
        device="cpu",
    )
    m2 = match_joints(other, biped)
    assert m2["hip_L"] == "thigh_L" and m2["knee_L"] == "calf_l" and m2["shoulder_R"] == "upperarm_r"


def test_different_joint_frames_and_dof_orders_reproduce_the_world_motion():
    """Same rest geometry, the source's DOFs in another order and one joint's frame turned by a
    fixed DOF: the retargeted target's joints follow the source's exactly."""
    fixed = DOF("rest", math.pi / 2, math.pi / 2, math.pi / 2, axis=(0, 0, 1), kind="rotate")
    src = Skeleton(
        [
            Joint("Hips", -1, (0, 1, 0), [DOF("tx"), DOF("ty"), DOF("tz"), DOF("rz"), DOF("rx"), DOF("ry")]),
            # the upper arm's frame is turned 90 degrees about z; its child offset is expressed in it
            Joint("LeftArm", 0, (0.2, 0.4, 0), [fixed, DOF("ry"), DOF("rz"), DOF("rx")]),
            Joint("LeftForeArm", 1, (0.0, -0.3, 0), [DOF("rz"), DOF("ry"), DOF("rx")]),
            Joint("LeftHand", 2, (0.0, -0.25, 0), []),
        ],
        device="cpu",
    )
    tgt = Skeleton(
        [
            Joint("pelvis", -1, (0, 1, 0), [DOF("tx"), DOF("ty"), DOF("tz"), DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("upperarm_l", 0, (0.2, 0.4, 0), [DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("forearm_l", 1, (0.3, 0, 0), [DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("hand_l", 2, (0.25, 0, 0), []),
        ],
        device="cpu",
    )
    np.testing.assert_allclose(src.joint_positions(src.pose_dofs()), tgt.joint_positions(np.zeros(12)), atol=1e-6)
    rng = np.random.default_rng(0)
    frames = rng.uniform(-1.2, 1.2, (20, src.num_dofs))
    frames[:, 6] = math.pi / 2
    frames[:, :3] = rng.uniform(-1, 1, (20, 3))
    clip = BakedClip(frames, 30.0, device="cpu")
    rest = np.zeros(src.num_dofs)
    rest[6] = math.pi / 2
    rest[1] = 0.0
    out = retarget(clip, src, tgt, source_rest=rest)
    assert out.joint_map == {
        "pelvis": "Hips",
        "upperarm_l": "LeftArm",
        "forearm_l": "LeftForeArm",
        "hand_l": "LeftHand",
    }
    assert out.travel_scale == 1.0  # no legs: travel unscaled
    # the joint frames differ (the arm's is turned), the joints' positions agree
    np.testing.assert_allclose(tgt.joint_positions(out.frames), src.joint_positions(frames), atol=2e-5)


def test_a_mixamo_walk_on_the_biped_keeps_its_feet_planted_and_above_the_ground(tmp_path):
    src, clip = read_bvh(_walk_file(tmp_path), scale=0.01)
    biped = wa.creature("biped")
    tgt = biped.skeleton
    out = retarget(clip, src, tgt)
    ratio = 0.84 / 0.92
    assert out.travel_scale == pytest.approx(ratio, rel=1e-9)
    t = np.arange(clip.num_frames) / clip.fps
    ws = src.fk(clip.evaluate(t)).astype(np.float64)
    wt = tgt.fk(out.evaluate(t)).astype(np.float64)
    s_feet = [src.joint_names.index(f"mixamorig_{s}Foot") for s in ("Left", "Right")]
    t_feet = [tgt.joint_names.index(f"ankle_{s}") for s in ("L", "R")]
    planted = ws[:, s_feet, 1, 3] < 0.08 + 1e-4
    assert planted.mean() > 0.5
    slide_s = _planted_slide(ws[:, s_feet][..., [0, 2], 3], planted)
    slide_t = _planted_slide(wt[:, t_feet][..., [0, 2], 3], planted)
    assert slide_s < 1e-4
    assert slide_t <= ratio * slide_s + 2e-4
    # the ground: where the source's y = 0 lands under the root mapping
    pelvis_rest = fk64(tgt, np.zeros(tgt.num_dofs))[0, 0, 1, 3]
    ground = pelvis_rest - ratio * (HIP_Y + 5.0) / 100.0
    assert wt[:, t_feet, 1, 3].min() > ground + 0.02
    # the root travels the scaled distance: 2 m of source walk
    travel = wt[-1, 0, 2, 3] - wt[0, 0, 2, 3]
    assert travel == pytest.approx(ratio * 2.0, abs=1e-4)
    # the knees bend the right way (inside the biped's hinge limits, not pinned at them)
    knee = out.frames[:, tgt.dof_index("knee_L.rx")]
    assert knee.max() > 0.3 and knee.min() >= 0.0


def test_joint_map_by_hand_overrides_and_checks_names(tmp_path):
    src, clip = read_bvh(_walk_file(tmp_path, seconds=0.1), scale=0.01)
    tgt = wa.creature("biped").skeleton
    out = retarget(clip, src, tgt, joint_map={"head": None, "neck": "mixamorig:Head"})
    assert "head" not in out.joint_map and out.joint_map["neck"] == "mixamorig_Head"
    with pytest.raises(ValidationError, match="no joint 'tail'"):
        retarget(clip, src, tgt, joint_map={"tail": "mixamorig:Hips"})
    with pytest.raises(ValidationError, match="source has no joint"):
        retarget(clip, src, tgt, joint_map={"head": "Kopf"})
