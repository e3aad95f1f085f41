"""The ``.anim`` writer: a clip written and read back has exactly its keys, rules and range,
and the file it writes evaluates like an independent float64 reader says (the course's
wasp-walk comparison, on a clip the test makes, so it runs in every clone)."""

import numpy as np
import pytest

from warpanim.anim import Channel, Clip
from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_anim, read_skel
from warpanim.io.cse169_anim import write_anim
from warpanim.rig.creatures import creature

from .test_anim_file import _reference

EXTRAPOLATIONS = ("constant", "linear", "cycle", "cycle_offset", "bounce")


def _random_clip(num_channels, seed):
    rng = np.random.default_rng(seed)
    chans = []
    for c in range(num_channels):
        n = int(rng.integers(1, 9))
        t = np.sort(rng.choice(np.arange(0, 41), n, replace=False)) / 10.0
        keys = []
        for k in range(n):
            rules = [str(rng.choice(["flat", "linear", "smooth"])) if rng.random() < 0.8 else float(rng.normal(0, 2))
                     for _ in range(2)]  # fmt: skip
            keys.append((float(t[k]), float(rng.normal(0, 1.5)), *rules))
        ex = tuple(str(e) for e in rng.choice(EXTRAPOLATIONS, 2))
        chans.append(Channel(keys, ex, name=f"c{c}"))
    return Clip(chans, time_range=(0.0, 4.0), device="cpu")


def test_a_written_clip_reads_back_with_exactly_its_keys_rules_and_range(tmp_path):
    clip = _random_clip(30, seed=1)
    back = read_anim(write_anim(tmp_path / "c.anim", clip), device="cpu")
    assert back.range == clip.range and back.num_channels == clip.num_channels
    for a, b in zip(clip.channels, back.channels):
        assert a.extrapolate == b.extrapolate and a.tin == b.tin and a.tout == b.tout
        np.testing.assert_array_equal(a.times, b.times)
        np.testing.assert_array_equal(a.values, b.values)
    t = np.linspace(-6.0, 14.0, 400)
    np.testing.assert_array_equal(back.evaluate(t), clip.evaluate(t))


def test_a_creature_clip_written_as_anim_matches_the_independent_float64_reference(tmp_path):
    # the wasp-walk check of test_anim_file on a clip for the built-in hexapod's DOFs
    c = creature("hexapod", device="cpu")
    skel_path, _ = c.write_course_files(tmp_path)
    skel = read_skel(skel_path)
    clip = _random_clip(skel.num_dofs, seed=2)
    path = write_anim(tmp_path / "hexapod_walk.anim", clip)
    got_clip = read_anim(path, device="cpu")
    assert got_clip.num_channels == skel.num_dofs and got_clip.range == (0.0, 4.0)
    # off the key grid: a cycled channel whose ends differ jumps where the cycles meet, and float32
    # time may land on either side of that jump
    times = np.linspace(-5.99317, 13.98713, 1000)
    ref = _reference(path, times)
    got = got_clip.evaluate(times)
    # float32 kernel: the same bound as the course file's test; the float64 channels agree to round-off
    np.testing.assert_allclose(got, ref, atol=2e-5 * max(1.0, np.abs(ref).max()))
    np.testing.assert_allclose(np.stack([ch.evaluate(times) for ch in got_clip.channels], 1), ref, atol=1e-9)
    assert skel.fk(got_clip.evaluate([1.3])).shape == (1, skel.num_joints, 4, 4)


def test_write_anim_refuses_a_clip_without_keyed_channels(tmp_path):
    with pytest.raises(ValidationError, match="no keyed channels"):
        write_anim(tmp_path / "x.anim", object())
