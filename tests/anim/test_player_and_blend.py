"""Player semantics and pose-blend identities."""

import math

import numpy as np
import pytest
import warp as wp

from warpanim.anim import (
    Channel,
    Clip,
    CrossDissolve,
    MirrorMap,
    Player,
    add,
    additive,
    clamp,
    combine,
    lerp,
    mirror,
    scale,
    subtract,
)
from warpanim.anim.blend import rotation_mask
from warpanim.io.cse169 import read_skel


def _ramp_clip():
    # value = time on [0, 2]: the pose shows the clock directly
    return Clip([Channel([(0.0, 0.0, "linear", "linear"), (2.0, 2.0, "linear", "linear")])], device="cpu")


def test_play_advances_pause_holds_and_stop_rewinds():
    p = Player(_ramp_clip(), count=3, loop=False)
    p.play()
    p.update(0.5)
    np.testing.assert_allclose(p.pose().numpy()[:, 0], 0.5)
    p.pause([1])
    p.update(0.25)
    np.testing.assert_allclose(p.times(), [0.75, 0.5, 0.75])
    p.stop([0])
    p.update(0.25)
    np.testing.assert_allclose(p.times(), [0.0, 0.5, 1.0])


def test_speed_gives_slow_motion_fast_and_reverse_per_instance():
    p = Player(_ramp_clip(), count=3, loop=True)
    p.seek(1.0)
    p.set_speed([0.25, 2.0, -1.0])
    p.play()
    for _ in range(4):
        p.update(0.1)
    np.testing.assert_allclose(p.times(), [1.1, 1.8, 0.6], atol=1e-6)
    np.testing.assert_allclose(p.pose().numpy()[:, 0], [1.1, 1.8, 0.6], atol=1e-6)


def test_a_loop_wraps_and_a_one_shot_stops_at_the_end():
    loop = Player(_ramp_clip(), count=2, loop=True)
    loop.set_speed([1.0, -1.0])
    loop.seek([1.9, 0.1])
    loop.play()
    loop.update(0.3)
    np.testing.assert_allclose(loop.times(), [0.2, 1.8], atol=1e-6)
    once = Player(_ramp_clip(), loop=False)
    once.play()
    once.update(5.0)
    assert once.times()[0] == 2.0 and once.playing.numpy()[0] == 0


def test_extrapolating_player_runs_past_the_range_into_the_channels_extrapolation():
    clip = Clip(
        [Channel([(0.0, 0.0, "linear", "linear"), (2.0, 2.0, "linear", "linear")], ("linear", "linear"))], device="cpu"
    )
    p = Player(clip, loop="extrapolate")
    p.play()
    for _ in range(30):
        p.update(0.1)
    assert p.times()[0] == pytest.approx(3.0, abs=1e-5)
    assert p.pose().numpy()[0, 0] == pytest.approx(3.0, abs=1e-5)


def _poses(n=5, d=7, seed=0):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, d)), rng.normal(size=(n, d))
    return a, b, wp.array(a, dtype=float, device="cpu"), wp.array(b, dtype=float, device="cpu")


def test_lerp_at_zero_and_one_returns_its_inputs_and_halfway_is_the_mean():
    a, b, A, B = _poses()
    np.testing.assert_array_equal(lerp(A, B, 0.0).numpy(), A.numpy())
    np.testing.assert_allclose(lerp(A, B, 1.0).numpy(), b, atol=1e-6)
    np.testing.assert_allclose(lerp(A, B, [0.5] * 5).numpy(), 0.5 * (a + b), atol=1e-6)


def test_add_then_subtract_is_the_identity_and_scale_scales():
    a, b, A, B = _poses()
    np.testing.assert_allclose(subtract(add(A, B), B).numpy(), a, atol=1e-6)
    np.testing.assert_allclose(scale(A, -2.5).numpy(), -2.5 * a, atol=1e-6)


def test_combine_with_an_all_ones_mask_is_the_first_pose_and_masks_pick_per_dof():
    a, b, A, B = _poses()
    np.testing.assert_array_equal(combine(A, B, np.ones(7)).numpy(), A.numpy())
    mask = np.array([1, 1, 1, 0, 0, 0, 0.5])
    np.testing.assert_allclose(combine(A, B, mask).numpy(), mask * a + (1 - mask) * b, atol=1e-6)


def test_clamp_uses_the_skeletons_limits(cse169):
    skel = read_skel(cse169 / "test.skel")
    x = np.full((2, skel.num_dofs), 5.0)
    out = clamp(wp.array(x, dtype=float, device="cpu"), skel).numpy()
    np.testing.assert_allclose(out, skel.clamp(x), atol=1e-6)


def test_mirroring_twice_is_the_identity_and_swaps_left_and_right(cse169):
    skel = read_skel(cse169 / "wasp.skel")
    m = MirrorMap(skel)
    assert m.partner[skel.joint_names.index("hip_01_l")] == skel.joint_names.index("hip_01_r")
    x = np.random.default_rng(1).uniform(-1, 1, (4, skel.num_dofs))
    X = wp.array(x, dtype=float, device="cpu")
    np.testing.assert_array_equal(mirror(mirror(X, m), m).numpy(), X.numpy())
    # mirrored pose's FK is the original's reflected through x = 0 (joint by joint, left <-> right)
    w = skel.fk(x)
    wm = skel.fk(mirror(X, m).numpy())
    S = np.diag([-1.0, 1.0, 1.0])
    for j, pj in enumerate(m.partner):
        np.testing.assert_allclose(wm[:, pj, :3, 3], w[:, j, :3, 3] @ S, atol=1e-5)


def test_cross_dissolve_weights_and_shortest_arc_blending():
    cd = CrossDissolve(2.0, "smoothstep")
    np.testing.assert_allclose(cd.weight([0, 0.5, 1, 2, 3]), [0, 0.15625, 0.5, 1, 1])
    assert CrossDissolve(2.0, "linear").weight(0.5) == 0.25
    A = wp.array([[3.1, 0.0]], dtype=float, device="cpu")
    B = wp.array([[-3.1, 0.0]], dtype=float, device="cpu")
    naive = lerp(A, B, 0.5).numpy()[0, 0]
    short = lerp(A, B, 0.5, wrap=[1, 0]).numpy()[0, 0]
    assert abs(naive) < 1e-6  # the long way round, through 0
    assert abs(abs(short) - math.pi) < 1e-3  # the short way, through pi


def test_body_turn_is_walk_plus_f_times_look_minus_default():
    walk, look, A, B = _poses(seed=2)
    default = np.zeros_like(walk)
    D = wp.array(default, dtype=float, device="cpu")
    f = np.linspace(0, 1, 5)
    out = additive(A, B, D, f).numpy()
    np.testing.assert_allclose(out, walk + f[:, None] * (look - default), atol=1e-6)


def test_rotation_mask_marks_rotation_dofs(cse169):
    skel = read_skel(cse169 / "wasp.skel")
    m = rotation_mask(skel)
    assert m[:3].sum() == 0 and m[3:].all()
