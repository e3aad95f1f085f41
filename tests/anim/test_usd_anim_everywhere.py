"""The .anim-through-USD checks of test_usd_anim.py on files the package writes itself (the
built-in hexapod's .skel/.skin and a walk-like .anim from write_anim), so they run in every
clone; test_usd_anim.py repeats them on the course's wasp walk when present."""

import numpy as np
import pytest
from pxr import Usd, UsdSkel

from warpanim.anim import Channel, Clip
from warpanim.cli import main
from warpanim.io.cse169 import read_anim, read_skel, read_skin
from warpanim.io.cse169_anim import write_anim
from warpanim.io.usd_anim import read_usd_anim
from warpanim.io.usd_skel import write_usd_skel
from warpanim.rig.creatures import creature


def _walk(skel):
    """4 s: the root walks -0.9 m/s along z (cycle_offset), the other DOFs swing smoothly."""
    t = np.linspace(0.0, 4.0, 9)
    chans = []
    for d in range(skel.num_dofs):
        if d == 2:
            chans.append(Channel([(0.0, 0.0, "linear", "linear"), (4.0, -3.6, "linear", "linear")],
                                 ("cycle_offset", "cycle_offset")))  # fmt: skip
            continue
        lo, hi = max(skel.dof_min[d], -0.6), min(skel.dof_max[d], 0.6)
        mid, amp = 0.5 * (lo + hi), 0.4 * (hi - lo)
        vals = mid + amp * np.sin(2 * np.pi * t / 4.0 + 0.7 * d)
        vals[-1] = vals[0]
        chans.append(Channel([(float(a), float(b), "smooth", "smooth") for a, b in zip(t, vals)], ("cycle", "cycle")))
    return Clip(chans, time_range=(0.0, 4.0), device="cpu")


@pytest.fixture(scope="module")
def walk_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hexapod_walk")
    skel_path, skin_path = creature("hexapod", device="cpu").write_course_files(folder)
    skel = read_skel(skel_path)
    anim_path = write_anim(folder / "hexapod_walk.anim", _walk(skel))
    return skel_path, skin_path, anim_path


def test_a_written_walk_exports_as_usdskel_animation_and_imports_back_as_a_baked_clip(walk_files, tmp_path):
    skel_path, skin_path, anim_path = walk_files
    skel = read_skel(skel_path)
    clip = read_anim(anim_path, device="cpu")
    path = write_usd_skel(tmp_path / "walk.usdc", skel, read_skin(skin_path, skel), animation=clip, fps=30)
    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Anim"))
    assert len(anim.GetRotationsAttr().GetTimeSamples()) == 121
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0, 120, 30)
    baked = read_usd_anim(path, skel)
    assert baked.frames.shape == (121, skel.num_dofs) and baked.range == (0.0, 4.0)
    t = np.arange(121) / 30
    fk_err = np.abs(skel.fk(baked.frames) - skel.fk(clip.evaluate(t))).max()
    assert fk_err < 2e-6, fk_err  # the course test's bound
    np.testing.assert_allclose(baked.frames[:, 2], clip.evaluate(t)[:, 2], atol=1e-6)


def test_convert_with_a_written_anim_clip_writes_the_walking_character(walk_files, tmp_path, capsys):
    skel_path, skin_path, anim_path = walk_files
    out = tmp_path / "hexapod_walk.usdc"
    rc = main(["convert", str(skel_path), str(skin_path), str(anim_path), "--out", str(out)])
    assert rc == 0 and "hexapod_walk 0..4 s at 24 fps" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    assert stage.GetEndTimeCode() == 96
    prims = [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)]
    assert len(prims) == 1
    anim = UsdSkel.Animation(prims[0])
    t0 = np.asarray(anim.GetTranslationsAttr().Get(0))
    t1 = np.asarray(anim.GetTranslationsAttr().Get(48))
    assert t1[0][2] - t0[0][2] == pytest.approx(-1.8, abs=1e-5)  # 2 s at -0.9 m/s


def test_a_written_walk_through_usd_plays_within_the_bake_error(walk_files, tmp_path):
    from .test_clip_protocol import _check_player_over_baked, _round_trip

    skel_path, skin_path, anim_path = walk_files
    skel = read_skel(skel_path, device="cpu")
    clip = read_anim(anim_path, device="cpu")
    baked = _round_trip(tmp_path, skel, clip, read_skin(skin_path, skel))
    assert baked.num_channels == clip.num_channels == skel.num_dofs and baked.duration == clip.duration == 4.0
    _check_player_over_baked(clip, baked, count=8)  # within the clip's own bake error at 30 fps
