"""IK as a pose layer after the clip: planted feet on a played walk, a look-at on a
head, and the blend weight between the animation and the IK."""

import math

import numpy as np
import pytest
import warp as wp

import warpanim as wa
from warpanim.ik import FootPlant, Goal, IKLayer, look_at_goal
from warpanim.rig import Joint, Skeleton, ball_dofs, free_dofs, hinge_dof

from .reference import fk


def _walker():
    """A hip on a free root with one leg: ball hip, hinge knee, ankle point 1 m below the hip."""
    joints = [
        Joint("pelvis", -1, (0.0, 0.0, 0.0), free_dofs()),
        Joint("hip", 0, (0.1, 0.0, 0.0), ball_dofs()),
        Joint("knee", 1, (0.0, -0.5, 0.0), hinge_dof((1.0, 0.0, 0.0), 0.0, 0.0, 2.5)),
        Joint("ankle", 2, (0.0, -0.5, 0.0), []),
    ]
    return Skeleton(joints, device="cpu")


def _walk_clip(skel, fps=30.0, seconds=1.0):
    """A played walk: the pelvis moves forward at 0.8 m/s and bobs; the hip swings."""
    t = np.arange(int(seconds * fps) + 1) / fps
    f = np.zeros((len(t), skel.num_dofs))
    f[:, 2] = 0.8 * t  # tz
    f[:, 1] = 0.9 + 0.02 * np.sin(4 * math.pi * t)  # ty
    f[:, 6] = 0.4 * np.sin(2 * math.pi * t)  # hip.rx
    f[:, 9] = 0.3 + 0.2 * np.cos(2 * math.pi * t)  # knee
    return wa.BakedClip(f, fps, device="cpu")


def _ankle(skel, dofs):
    return np.array([fk(skel, q)[3, :3, 3] for q in np.atleast_2d(dofs)])


def test_a_planted_foot_stays_put_while_the_played_walk_moves_the_body():
    skel = _walker()
    player = wa.Player(_walk_clip(skel), count=1)
    player.play()
    # the clip blended 30% toward a crouch, then the IK layer on top: clip -> blend -> IK
    crouch = np.zeros((1, skel.num_dofs))
    crouch[0, 9] = 1.2
    crouch = wp.array(crouch, dtype=float, device="cpu")
    layer = IKLayer(skel, [Goal("ankle")], "dls", locked=range(6), tolerance=1e-4, max_iterations=200)
    plant = _ankle(skel, player.pose().numpy())[0]
    plant[1] = 0.05  # below the animated ankle: the knee must bend
    anim, layered = [], []
    for _ in range(10):
        player.update(1 / 30)
        pose = wa.lerp(player.pose(), crouch, 0.3)
        out = layer.apply(pose, plant[None])
        anim.append(_ankle(skel, pose.numpy())[0])
        layered.append(_ankle(skel, out.numpy())[0])
        np.testing.assert_array_equal(out.numpy()[:, :6], pose.numpy()[:, :6])  # the root is the clip's
        assert layer.report()["reason"][0] == "reached"
    anim, layered = np.array(anim), np.array(layered)
    assert np.ptp(anim[:, 2]) > 0.1  # the blended clip drags the foot 0.14 m ...
    np.testing.assert_allclose(layered, np.tile(plant, (10, 1)), atol=1e-4 + 1e-5)  # ... the layer holds it


def test_the_blend_weight_goes_from_the_clip_to_the_ik_linearly():
    skel = _walker()
    clip = _walk_clip(skel)
    pose = wp.array(clip.evaluate(np.array([0.2, 0.2, 0.2]))[:, : skel.num_dofs], dtype=float, device="cpu")
    layer = IKLayer(skel, [Goal("ankle")], "ccd", locked=range(6), tolerance=1e-5, max_iterations=200)
    target = _ankle(skel, pose.numpy()) + np.array([0.05, 0.08, -0.05])
    w = np.array([0.0, 0.5, 1.0])
    out = layer.apply(pose, target, weight=w).numpy()
    solved = layer.solved.numpy()
    np.testing.assert_array_equal(out[0], pose.numpy()[0])  # weight 0: the clip, untouched
    np.testing.assert_allclose(out[1], 0.5 * (pose.numpy()[1] + solved[1]), atol=1e-6)
    np.testing.assert_allclose(out[2], solved[2], atol=1e-7)
    np.testing.assert_allclose(_ankle(skel, out[2]), target[2:], atol=1e-5 + 1e-5)
    assert np.abs(solved[1] - pose.numpy()[1]).max() > 0.05  # the IK did move the leg
    with pytest.raises(wa.ValidationError, match="weight"):
        layer.apply(pose, target, weight=1.5)


def test_foot_plant_holds_touchdown_points_and_releases_on_lift():
    plant = FootPlant(count=2, feet=1, contact_height=0.01)
    frames = [
        [[[0.0, 0.5, 0.0]], [[1.0, 0.0, 0.0]]],
        [[[0.1, 0.0, 0.0]], [[1.1, 0.0, 0.0]]],
        [[[0.2, 0.005, 0.0]], [[1.2, 0.3, 0.0]]],
        [[[0.3, 0.2, 0.0]], [[1.3, 0.0, 0.0]]],
    ]
    got = [plant.update(np.array(f)) for f in frames]
    np.testing.assert_allclose(got[0][:, 0], [[0.0, 0.5, 0.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(got[1][:, 0], [[0.1, 0.0, 0.0], [1.0, 0.0, 0.0]])  # held since frame 0
    np.testing.assert_allclose(got[2][:, 0], [[0.1, 0.0, 0.0], [1.2, 0.3, 0.0]])  # lifted: animated
    np.testing.assert_allclose(got[3][:, 0], [[0.3, 0.2, 0.0], [1.3, 0.0, 0.0]])  # new touchdown


def test_a_look_at_layer_turns_the_head_toward_a_moving_point():
    joints = [
        Joint("chest", -1, (0.0, 1.2, 0.0), free_dofs()),
        Joint("neck", 0, (0.0, 0.3, 0.0), ball_dofs(limits=[(-0.8, 0.8)] * 3)),
        Joint("head", 1, (0.0, 0.15, 0.0), ball_dofs(limits=[(-0.8, 0.8)] * 3)),
    ]
    skel = Skeleton(joints, device="cpu")
    n = 6
    pose = np.zeros((n, skel.num_dofs))
    pose[:, 4] = np.linspace(-0.5, 0.5, n)  # the clip turns the chest
    layer = IKLayer(skel, [look_at_goal("head", forward=(0, 0, 1))], "dls", locked=range(6), max_iterations=200)
    ang = np.linspace(0, 1.2, n)
    targets = np.stack([2 * np.sin(ang), 1.8 + 0.3 * np.cos(3 * ang), 2 * np.cos(ang)], axis=1)
    out = layer.apply(wp.array(pose, dtype=float, device="cpu"), targets).numpy()
    for i in range(n):
        W = fk(skel, out[i])[2]
        to = targets[i] - W[:3, 3]
        cos = W[:3, 2] @ to / np.linalg.norm(to)
        assert math.acos(min(1.0, cos)) < 1e-2 + 1e-3
    assert (layer.report()["reason"] == "reached").all()
    np.testing.assert_array_equal(out[:, :6], pose[:, :6].astype(np.float32))


def test_the_course_wasp_walk_keeps_its_stance_feet_planted(cse169):
    skel = wa.read_skel(cse169 / "wasp.skel", device="cpu")
    clip = wa.read_anim(cse169 / "wasp_walk.anim", device="cpu")
    knees = [i for i, n in enumerate(skel.joint_names) if n.startswith("knee")]
    feet = []
    for j in knees:
        lo, hi = skel.boxes[j]
        k = int(np.argmax(hi - lo))
        off = (lo + hi) / 2
        off[k] = hi[k] if abs(hi[k]) > abs(lo[k]) else lo[k]
        feet.append(Goal(j, offset=tuple(off)))
    layer = IKLayer(skel, feet, "dls", locked=range(6), tolerance=1e-4, max_iterations=100)
    player = wa.Player(clip, count=1)
    player.play()
    times = np.arange(0, 1.0, 1 / 60)
    heights = []
    poses = []
    for _ in times:
        poses.append(player.pose().numpy().copy())
        player.update(1 / 60)
    poses = np.concatenate(poses)

    def foot_points(q):
        return np.array([[(fk(skel, x)[g.joint] @ np.append(g.offset, 1))[:3] for g in feet] for x in q])

    anim = foot_points(poses)  # [T, 6, 3]
    heights = anim[..., 1]
    plant = FootPlant(1, len(feet), contact_height=np.quantile(heights, 0.12, axis=0))  # each foot's lowest 12%
    layered, reached = [], []
    for t in range(len(times)):
        tg = plant.update(anim[t][None])
        out = layer.apply(wp.array(poses[t : t + 1], dtype=float, device="cpu"), tg)
        layered.append((out.numpy(), plant.planted.copy(), tg.copy()))
        reached.append(layer.report()["reason"][0] == "reached")
    reached = np.array(reached)
    assert reached.mean() >= 0.85  # the rest: a held foot the moving body has left out of reach
    drift_anim, drift_ik = [], []
    for f in range(len(feet)):
        down = np.array([p[0, f] for _, p, _ in layered]) & reached
        pts = foot_points(np.concatenate([o for o, _, _ in layered]))[:, f]
        tgs = np.array([tg[0, f] for _, _, tg in layered])
        if down.any():
            drift_ik.append(np.linalg.norm(pts[down] - tgs[down], axis=1).max())
            drift_anim.append(np.linalg.norm(anim[down, f] - tgs[down], axis=1).max())
    assert len(drift_ik) >= 3
    assert max(drift_ik) < 2e-3, drift_ik
    assert max(drift_anim) > 5 * max(drift_ik)
