"""One clip protocol: keyframe clips and baked clips (read back from USD) play alike.

A ``BakedClip`` from ``read_usd_anim`` plays in a ``Player``, a ``ClipSet``
(mixed with keyframe clips) and a ``StateMachine``, bit for bit as its own
``evaluate`` and within the bake error of the clip it was written from.
"""

import math

import numpy as np
import pytest
import warp as wp

from warpanim.anim import BakedClip, BlendState, Channel, Clip, ClipSet, Player, StateMachine
from warpanim.anim.clip import Animation
from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_anim, read_skel, read_skin
from warpanim.io.usd_anim import read_usd_anim
from warpanim.io.usd_skel import write_usd_skel
from warpanim.rig import Joint, Skeleton, ball_dofs, free_dofs, hinge_dof

DEVICE = "cpu"
FPS = 30


def _skeleton():
    joints = [
        Joint("root", -1, (0, 1, 0), free_dofs()),
        Joint("knee", 0, (0, -0.5, 0), hinge_dof((0.6, 0.0, 0.8))),
        Joint("neck", 0, (0, 0.4, 0), ball_dofs()),
    ]
    return Skeleton(joints, device=DEVICE)


def _walk(num_dofs, phase=0.0, name="walk"):
    """Smooth keys off the 30 fps grid (so baking really interpolates), angles well inside +-pi/2."""
    times = [0.0, 0.35, 0.8, 1.3, 1.65, 2.0]
    chans = []
    for d in range(num_dofs):
        keys = [(t, 0.5 * math.sin(2.1 * t + 0.7 * d + phase) + (0.8 * t if d == 2 else 0.0)) for t in times]
        chans.append(
            Channel(keys, ("cycle_offset", "cycle_offset") if d == 2 else ("cycle", "cycle"), name=f"{name}[{d}]")
        )
    return Clip(chans, name=name, device=DEVICE)


def _round_trip(tmp_path, skel, clip, skin=None):
    path = write_usd_skel(tmp_path / f"{clip.name}.usdc", skel, skin, animation=clip, fps=FPS)
    baked = read_usd_anim(path, skel)
    baked.device = wp.get_device(DEVICE)  # read_usd_anim picks the default device; tests pin the CPU
    return baked


@pytest.fixture
def small(tmp_path):
    skel = _skeleton()
    clip = _walk(skel.num_dofs)
    return skel, clip, _round_trip(tmp_path, skel, clip)


def _play(player, frames=40, dt=1 / 24):
    """``(times, poses)`` per frame."""
    out = []
    for _ in range(frames):
        player.update(dt)
        out.append((player.times().copy(), player.pose().numpy().copy()))
    return out


def _check_player_over_baked(clip, baked, count=6, seed=0):
    assert isinstance(baked, Animation) and baked.range == clip.range
    bound = 1.05 * clip.bake(FPS, samples_per_frame=64).max_error + 2e-5
    rng = np.random.default_rng(seed)
    p = Player(baked, count=count, loop=True)
    p.seek(rng.uniform(*baked.range, count))
    p.set_speed(rng.choice([1.0, -1.0, 0.5, 2.3], count))
    p.play()
    worst = 0.0
    for times, pose in _play(p):
        np.testing.assert_array_equal(pose, baked.evaluate(times))  # the same kernel, bit for bit
        np.testing.assert_allclose(pose, baked.interpolate(times), atol=1e-5)  # the float64 reference
        worst = max(worst, float(np.abs(pose - clip.evaluate(times)).max()))
    assert 1e-4 < worst <= bound  # the bake error (frames interpolate), and no more
    return worst


def test_a_clip_read_back_from_usd_is_a_baked_clip_of_its_frames(small):
    skel, clip, baked = small
    assert isinstance(baked, BakedClip) and baked.frames.shape == (61, skel.num_dofs) and baked.fps == FPS
    t = np.arange(61) / FPS
    np.testing.assert_allclose(baked.frames, clip.evaluate(t), atol=2e-6)
    np.testing.assert_allclose(baked.evaluate(t), clip.evaluate(t), atol=2e-6)


def test_a_player_over_a_baked_clip_gives_its_poses_within_the_bake_error(small):
    _, clip, baked = small
    _check_player_over_baked(clip, baked)


def test_the_wasp_walk_through_usd_plays_within_the_bake_error(cse169, tmp_path):
    skel = read_skel(cse169 / "wasp.skel", device=DEVICE)
    clip = read_anim(cse169 / "wasp_walk.anim", device=DEVICE)
    baked = _round_trip(tmp_path, skel, clip, read_skin(cse169 / "wasp.skin", skel))
    assert baked.num_channels == clip.num_channels == 72 and baked.duration == clip.duration == 4.0
    worst = _check_player_over_baked(clip, baked, count=8)
    assert worst < 6e-3  # 30 fps samples of the walk: 5.5e-3 rad at worst


def test_a_baked_clip_is_linear_channels_and_matches_them_with_derivatives():
    rng = np.random.default_rng(3)
    frames = np.cumsum(rng.normal(size=(25, 4)), axis=0)
    fps, start = 12.0, 0.5
    baked = BakedClip(frames, fps, start, device=DEVICE)
    t_keys = start + np.arange(25) / fps
    linear = Clip(
        [Channel([(t, v, "linear", "linear") for t, v in zip(t_keys, frames[:, c])]) for c in range(4)], device=DEVICE
    )
    t = rng.uniform(*baked.range, 400)
    np.testing.assert_allclose(baked.evaluate(t), linear.evaluate(t), atol=1e-5)
    np.testing.assert_allclose(baked.evaluate(t, derivative=True), linear.evaluate(t, derivative=True), atol=1e-4)
    span = np.clip(np.floor((t - start) * fps).astype(int), 0, 23)
    np.testing.assert_allclose(
        baked.evaluate(t, derivative=True), (frames[span + 1] - frames[span]) * fps, rtol=1e-4, atol=1e-4
    )
    at_keys = baked.evaluate(t_keys)
    np.testing.assert_array_equal(
        at_keys[:-1], frames[:-1].astype(np.float32)
    )  # each frame exactly (u = 0 in its span)
    np.testing.assert_allclose(at_keys[-1], frames[-1], atol=2e-6)  # the last one is the end of the last span


def test_baked_extrapolation_holds_the_ends_by_default_and_follows_every_rule():
    rng = np.random.default_rng(4)
    frames = np.cumsum(rng.normal(size=(13, 3)), axis=0)
    hold = BakedClip(frames, 6.0, 1.0, device=DEVICE)
    t0, t1 = hold.range
    assert (t0, t1) == (1.0, 3.0)
    np.testing.assert_allclose(
        hold.evaluate([t0 - 5.0, t0 - 0.1, t1 + 0.1, t1 + 7.0]), frames[[0, 0, -1, -1]], atol=1e-6
    )
    np.testing.assert_array_equal(hold.evaluate([t1 + 1.0], derivative=True), 0.0)
    t = rng.uniform(t0, t1, 50)
    L = t1 - t0
    for rule in ("constant", "linear", "cycle", "cycle_offset", "bounce"):
        b = BakedClip(frames, 6.0, 1.0, extrapolate=(rule, rule), device=DEVICE)
        outside = rng.uniform(t0 - 3 * L, t1 + 3 * L, 300)
        for der in (False, True):
            np.testing.assert_allclose(b.evaluate(outside, der), b.interpolate(outside, der), atol=5e-5, err_msg=rule)
    cyc = BakedClip(frames, 6.0, 1.0, extrapolate=("cycle", "cycle"), device=DEVICE)
    np.testing.assert_allclose(cyc.evaluate(t + 2 * L), cyc.evaluate(t), atol=1e-5)
    off = BakedClip(frames, 6.0, 1.0, extrapolate=("cycle_offset", "cycle_offset"), device=DEVICE)
    np.testing.assert_allclose(
        off.evaluate(t + L) - off.evaluate(t), np.broadcast_to(frames[-1] - frames[0], (50, 3)), atol=1e-5
    )
    bounce = BakedClip(frames, 6.0, 1.0, extrapolate=("bounce", "bounce"), device=DEVICE)
    np.testing.assert_allclose(bounce.evaluate(t1 + (t1 - t)), bounce.evaluate(t), atol=1e-5)
    lin = BakedClip(frames, 6.0, 1.0, extrapolate=("linear", "linear"), device=DEVICE)
    np.testing.assert_allclose(
        lin.evaluate([t1 + 0.5])[0], frames[-1] + 0.5 * 6.0 * (frames[-1] - frames[-2]), atol=1e-5
    )


def test_a_looping_player_cycles_a_baked_clip_and_a_free_clock_holds_its_end():
    frames = np.linspace(0.0, 2.0, 21)[:, None] * [1.0, -1.0]  # value = time on [0, 2] s at 10 fps
    baked = BakedClip(frames, 10.0, device=DEVICE)
    loop = Player(baked, count=2, loop=True)
    loop.seek([1.5, 0.5])
    loop.set_speed([1.0, -1.0])
    loop.play()
    loop.update(0.75)
    np.testing.assert_allclose(loop.times(), [0.25, 1.75], atol=1e-6)
    np.testing.assert_allclose(loop.pose().numpy()[:, 0], [0.25, 1.75], atol=1e-5)
    free = Player(baked, loop="extrapolate")
    free.play()
    free.update(3.0)
    assert free.times()[0] == pytest.approx(3.0)
    np.testing.assert_allclose(free.pose().numpy()[0], [2.0, -2.0], atol=1e-6)


def test_a_clip_set_mixing_a_clip_and_a_baked_clip_evaluates_each_instance_like_its_own_clip(small):
    _, clip, baked = small
    other = BakedClip(
        np.random.default_rng(5).normal(size=(7, clip.num_channels)),
        4.0,
        0.25,
        extrapolate=("cycle", "bounce"),
        device=DEVICE,
    )
    cs = ClipSet([clip, baked, other], device=DEVICE)
    rng = np.random.default_rng(6)
    n = 60
    which = rng.integers(0, 3, n)
    t = rng.uniform(-1.0, 4.0, n).astype(np.float32)  # inside and outside the ranges
    out = wp.zeros((n, clip.num_channels), dtype=float, device=DEVICE)
    der = wp.zeros((n, clip.num_channels), dtype=float, device=DEVICE)
    cs.evaluate_device(
        wp.array(t, dtype=float, device=DEVICE), wp.array(which, dtype=wp.int32, device=DEVICE), out, der
    )
    for k, c in enumerate(cs.clips):
        rows = which == k
        assert rows.any()
        np.testing.assert_array_equal(out.numpy()[rows], c.evaluate(t[rows]))
        np.testing.assert_array_equal(der.numpy()[rows], c.evaluate(t[rows], derivative=True))


def _smoothstep(u):
    u = min(max(u, 0.0), 1.0)
    return u * u * (3 - 2 * u)


def _direct_pose(motion, loop, t, param):
    """A state's pose at state time ``t``, from the clips' own evaluation."""
    if isinstance(motion, BlendState):
        a, b = motion.a, motion.b
        length, start = max(a.duration, b.duration), a.start
        w = min(max(param, 0.0), 1.0) if motion.weight == "param" else motion.weight
    else:
        a = b = motion
        length, start, w = motion.duration, motion.start, 0.0
    t = t - math.floor(t / length) * length if loop and length > 0 else min(max(t, 0.0), length)
    pa, pb = a.evaluate([start + t])[0], b.evaluate([start + t])[0]
    return pa + w * (pb - pa)


def test_a_state_machine_of_baked_and_keyframe_clips_poses_like_direct_evaluation(small):
    _, idle, walk = small  # idle: keyframes; walk: baked, read back from USD
    wave = BakedClip(walk.frames[:20] * 0.5, FPS, device=DEVICE)  # a one-shot baked clip (19 frames, 0.633 s)
    stroll = BlendState(walk, idle, "param")
    m = StateMachine(["GO", "WAVE", "STROLL"])
    m.add_state("idle", idle, start=True).add_state("walk", walk).add_state("wave", wave, loop=False).add_state(
        "stroll", stroll
    )
    m.add_transition("idle", "walk", "GO", 0.2).add_transition("walk", "wave", "WAVE", 0.1)
    m.add_transition("wave", "stroll", None, 0.15).add_transition("stroll", "idle", "GO", 0.25)
    motions = {n: (st.motion, st.loop) for n, st in m.states.items()}
    sm = m.instantiate(3, device=DEVICE)
    sm.set_param([0.0, 0.4, 1.0])
    script = {3: ("GO", None), 20: ("WAVE", [0, 1]), 30: ("WAVE", [2]), 60: ("GO", [1])}
    seen, worst, blending = set(), 0.0, 0
    for f in range(80):
        if f in script:
            sm.send(*script[f])
        sm.update(1 / 30 if f else 0.0)
        pose = sm.pose().numpy()
        names, st, prev, pt = sm.current(), sm.state_time.numpy(), sm.prev.numpy(), sm.prev_time.numpy()
        el, du, par = sm.blend_elapsed.numpy(), sm.blend_duration.numpy(), sm.param.numpy()
        for n, name in enumerate(names):
            seen.add(name)
            expect = _direct_pose(*motions[name], float(st[n]), float(par[n]))
            if prev[n] >= 0:
                blending += 1
                before = _direct_pose(*motions[sm.state_names[prev[n]]], float(pt[n]), float(par[n]))
                w = _smoothstep(float(el[n]) / float(du[n])) if du[n] > 0 else 1.0
                expect = before + w * (expect - before)
            worst = max(worst, float(np.abs(pose[n] - expect).max()))
    assert seen == {"idle", "walk", "wave", "stroll"} and blending > 20
    assert worst < 1e-6  # float32 rounding only (3e-8 seen)


def test_things_that_are_not_clips_are_refused_where_a_clip_is_needed():
    frames = np.zeros((3, 2))
    with pytest.raises(ValidationError, match="clip 1 is a ndarray"):
        ClipSet([BakedClip(frames, 30, device=DEVICE), frames])
    with pytest.raises(ValidationError, match="clip 1 .* has 3 channels, clip 0 has 2"):
        ClipSet([BakedClip(frames, 30, device=DEVICE), BakedClip(np.zeros((3, 3)), 30, name="wide", device=DEVICE)])
    with pytest.raises(ValidationError, match="not a Clip or BakedClip"):
        Player(frames)
    with pytest.raises(ValidationError, match="state 'a': motion is a ndarray"):
        StateMachine().add_state("a", frames)
    with pytest.raises(ValidationError, match="unknown extrapolation 'wrap'"):
        BakedClip(frames, 30, extrapolate=("wrap", "constant"))
    with pytest.raises(ValidationError, match="fps must be > 0"):
        BakedClip(frames, 0.0)
