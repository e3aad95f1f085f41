"""Root motion: the track and the in-place clip recompose the clip; played through a world
transform (and in a loop) the character walks on. A synthetic walk along a circle with
bobbing, pitch and swinging legs (a closed form), and the course's wasp walk when present."""

import math

import numpy as np
import pytest

import warpanim as wa
from warpanim.anim import BakedClip, RootMotionPlayer, extract_root_motion, root_motion_pose
from warpanim.errors import ValidationError
from warpanim.rig.skeleton import DOF, Joint, Skeleton

RADIUS, OMEGA, FPS, SECONDS = 3.0, 0.6, 30.0, 2.0


def _walker(order=("ry", "rx", "rz")):
    return Skeleton(
        [
            Joint("pelvis", -1, (0.0, 0.0, 0.0), [DOF("tx"), DOF("ty"), DOF("tz"), *[DOF(n) for n in order]]),
            Joint("hip_L", 0, (0.1, -0.05, 0.0), [DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("foot_L", 1, (0.0, -0.9, 0.05), []),
            Joint("hip_R", 0, (-0.1, -0.05, 0.0), [DOF("rx"), DOF("ry"), DOF("rz")]),
            Joint("foot_R", 3, (0.0, -0.9, 0.05), []),
        ],
        device="cpu",
    )


def _circle_walk(sk):
    """The pelvis walks a circle of RADIUS at OMEGA rad/s, facing along it, bobbing and pitching."""
    t = np.arange(int(SECONDS * FPS) + 1) / FPS
    f = np.zeros((len(t), sk.num_dofs))
    f[:, sk.dof_index("pelvis.tx")] = RADIUS * np.sin(OMEGA * t)
    f[:, sk.dof_index("pelvis.tz")] = -RADIUS * (1 - np.cos(OMEGA * t))  # turning left, as ry turns
    f[:, sk.dof_index("pelvis.ty")] = 0.95 + 0.03 * np.sin(4 * math.pi * t)
    f[:, sk.dof_index("pelvis.ry")] = 0.4 + OMEGA * t  # heading, offset from the path by 0.4 rad
    f[:, sk.dof_index("pelvis.rx")] = 0.1 * np.sin(2 * math.pi * t)
    f[:, sk.dof_index("hip_L.rx")] = 0.5 * np.sin(2 * math.pi * t)
    f[:, sk.dof_index("hip_R.rx")] = -0.5 * np.sin(2 * math.pi * t)
    return t, BakedClip(f, FPS, device="cpu")


def test_the_track_is_the_ground_path_and_the_heading():
    sk = _walker()
    t, clip = _circle_walk(sk)
    track, _ = extract_root_motion(sk, clip)
    np.testing.assert_allclose(track.times, t)
    np.testing.assert_allclose(track.position[:, 0], RADIUS * np.sin(OMEGA * t), atol=1e-12)
    np.testing.assert_allclose(track.position[:, 2], -RADIUS * (1 - np.cos(OMEGA * t)), atol=1e-12)
    assert np.all(track.position[:, 1] == 0.0)
    # R = Rz(rz) Rx(rx) Ry(ry) for DOFs ry, rx, rz: the twist about y is not exactly ry when
    # pitched, but within the pitch's second-order effect
    assert np.abs(track.yaw - (0.4 + OMEGA * t)).max() < 0.01


def test_the_in_place_clip_stays_at_the_origin_facing_forward_and_keeps_bob_and_pitch():
    sk = _walker()
    t, clip = _circle_walk(sk)
    track, in_place = extract_root_motion(sk, clip)
    w = sk.fk(in_place.evaluate(t)).astype(np.float64)
    pelvis = w[:, 0]
    assert np.abs(pelvis[:, [0, 2], 3]).max() < 1e-5
    np.testing.assert_allclose(pelvis[:, 1, 3], 0.95 + 0.03 * np.sin(4 * math.pi * t), atol=1e-5)
    from warpanim.rotations import matrix_to_quat

    q = matrix_to_quat(pelvis[:, :3, :3])
    assert np.abs(2 * np.arctan2(q[:, 1], q[:, 3])).max() < 1e-5  # no heading left
    # the legs are untouched
    hips = [sk.dof_index("hip_L.rx"), sk.dof_index("hip_R.rx")]
    np.testing.assert_array_equal(in_place.frames[:, hips], clip.frames[:, hips])


@pytest.mark.parametrize("order", [("ry", "rx", "rz"), ("rx", "ry", "rz"), ("rz", "ry", "rx")])
def test_track_times_in_place_is_the_original_motion(order):
    sk = _walker(order)
    t, clip = _circle_walk(sk)
    track, in_place = extract_root_motion(sk, clip)
    dense = np.linspace(0, SECONDS, 37)
    want = sk.fk(clip.evaluate(t)).astype(np.float64)
    got = root_motion_pose(sk, in_place, track, t)
    np.testing.assert_allclose(got, want, atol=2e-5)
    # between frames the track and clip interpolate linearly: close to the original
    between = root_motion_pose(sk, in_place, track, dense)
    assert np.abs(between[..., :3, 3] - sk.fk(clip.evaluate(dense))[..., :3, 3]).max() < 5e-3


def test_a_controller_following_the_deltas_walks_on_cycle_after_cycle():
    sk = _walker()
    t, clip = _circle_walk(sk)
    track, in_place = extract_root_motion(sk, clip)
    start = np.eye(4)
    start[:3, 3] = (10.0, 0.0, -4.0)  # the controller puts the character somewhere else
    player = RootMotionPlayer(sk, in_place, track, world=start, loop=True)
    for _ in range(int(3 * SECONDS * FPS)):
        player.step(1.0 / FPS)
    got = player.joint_matrices()
    # three plays of the circle walk: 3 * OMEGA * SECONDS radians around the same circle
    ang = 3 * OMEGA * SECONDS
    pelvis = got[0, :3, 3]
    np.testing.assert_allclose(
        pelvis[[0, 2]], [10 + RADIUS * math.sin(ang), -4 - RADIUS * (1 - math.cos(ang))], atol=1e-6
    )
    want = root_motion_pose(sk, in_place, track, [3 * SECONDS], world=start, loop=True)[0]
    np.testing.assert_allclose(got, want, atol=1e-6)
    # the feet move with the character (the pose is the in-place one carried by the world)
    assert np.linalg.norm(got[2, :3, 3] - pelvis) < 1.0


def test_a_root_without_free_dofs_is_refused():
    sk = Skeleton([Joint("root", -1, (0, 0, 0), [DOF("rx"), DOF("ry"), DOF("rz")])], device="cpu")
    clip = BakedClip(np.zeros((2, 3)), 30.0, device="cpu")
    with pytest.raises(ValidationError, match="translations along x, y, z"):
        extract_root_motion(sk, clip)
    with pytest.raises(ValidationError, match="up"):
        extract_root_motion(_walker(), _circle_walk(_walker())[1], up="w")


def test_the_wasp_walk_plays_in_place_and_travels_through_the_track(cse169):
    sk = wa.read_skel(cse169 / "wasp.skel")
    clip = wa.read_anim(cse169 / "wasp_walk.anim")
    track, in_place = extract_root_motion(sk, clip, fps=30)
    t = track.times
    want = sk.fk(clip.evaluate(t)).astype(np.float64)
    np.testing.assert_allclose(root_motion_pose(sk, in_place, track, t), want, atol=1e-4)
    root = sk.fk(in_place.evaluate(t))[:, 0, :3, 3]
    assert np.abs(root[:, [0, 2]]).max() < 1e-5
    travel = np.linalg.norm(track.position[-1] - track.position[0])
    assert travel > 1.0  # the wasp walks about 1.8 m over the clip
    # looping the in-place clip with the track: the second cycle continues where the first ended
    two = root_motion_pose(sk, in_place, track, [t[0] + 2 * (t[-1] - t[0])], loop=True)[0, 0, :3, 3]
    np.testing.assert_allclose(
        two[[0, 2]], (track.position[0] + 2 * (track.position[-1] - track.position[0]))[[0, 2]], atol=1e-4
    )


def test_a_bvh_walk_gives_its_travel_to_the_track(tmp_path):
    from tests.anim.test_retarget import _walk_file
    from warpanim.io.bvh import read_bvh

    sk, clip = read_bvh(_walk_file(tmp_path), scale=0.01)
    track, in_place = extract_root_motion(sk, clip)
    np.testing.assert_allclose(track.position[-1] - track.position[0], [0.0, 0.0, 2.0], atol=1e-9)
    t = track.times
    np.testing.assert_allclose(root_motion_pose(sk, in_place, track, t), sk.fk(clip.evaluate(t)), atol=2e-5)
    assert np.abs(sk.fk(in_place.evaluate(t))[:, 0][:, [0, 2], 3]).max() < 1e-6
