"""Clips through UsdSkelAnimation and `warpanim convert ... .anim`."""

import numpy as np
from pxr import Usd, UsdSkel

from warpanim.cli import main
from warpanim.io.cse169 import read_anim, read_skel, read_skin
from warpanim.io.usd_anim import dofs_from_locals, read_usd_anim
from warpanim.io.usd_skel import local_matrices, write_usd_skel
from warpanim.rig import DOF, Joint, Skeleton, free_dofs, hinge_dof


def test_wasp_walk_exports_as_usdskel_animation_and_imports_back_as_a_baked_clip(cse169, tmp_path):
    skel = read_skel(cse169 / "wasp.skel")
    clip = read_anim(cse169 / "wasp_walk.anim", device="cpu")
    path = write_usd_skel(tmp_path / "walk.usdc", skel, read_skin(cse169 / "wasp.skin", skel), animation=clip, fps=30)
    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Anim"))
    assert len(anim.GetRotationsAttr().GetTimeSamples()) == 121  # 4 s at 30 fps, both ends
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0, 120, 30)
    baked = read_usd_anim(path, skel)
    assert baked.frames.shape == (121, 72) and baked.range == (0.0, 4.0)
    t = np.arange(121) / 30
    np.testing.assert_allclose(skel.fk(baked.frames), skel.fk(clip.evaluate(t)), atol=2e-6)
    # the root's forward travel survives (translations are DOFs, not wrapped)
    np.testing.assert_allclose(baked.frames[:, 2], clip.evaluate(t)[:, 2], atol=1e-6)


def test_dof_recovery_inverts_fk_for_ball_hinge_and_translation_joints():
    joints = [
        Joint("root", -1, (0, 1, 0), free_dofs()),
        Joint("knee", 0, (0, -0.5, 0), hinge_dof((0.6, 0.0, 0.8))),
        Joint("slide", 1, (0, -0.5, 0), [DOF("ty", 0.0)]),
    ]
    skel = Skeleton(joints, device="cpu")
    rng = np.random.default_rng(0)
    d = rng.uniform(-1.2, 1.2, (50, skel.num_dofs))
    d = np.cumsum(d * 0.05, axis=0)  # a smooth path
    back = dofs_from_locals(skel, local_matrices(skel, d))
    np.testing.assert_allclose(back, d, atol=1e-5)


def test_convert_with_an_anim_clip_writes_the_walking_character(cse169, tmp_path, capsys):
    out = tmp_path / "wasp_walk.usdc"
    rc = main(
        [
            "convert",
            str(cse169 / "wasp.skel"),
            str(cse169 / "wasp.skin"),
            str(cse169 / "wasp_walk.anim"),
            "--out",
            str(out),
        ]
    )
    assert rc == 0 and "wasp_walk 0..4 s at 24 fps" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    assert stage.GetEndTimeCode() == 96
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/wasp/Anim"))
    t0 = np.asarray(anim.GetTranslationsAttr().Get(0))
    t1 = np.asarray(anim.GetTranslationsAttr().Get(48))
    assert abs(t1[0][2] - t0[0][2]) > 0.5  # the root walked
    rc = main(["convert", str(cse169 / "tube.skel"), str(cse169 / "wasp_walk.anim"), "--out", str(tmp_path / "x.usdc")])
    assert rc == 2 and "72 channels but" in capsys.readouterr().err
