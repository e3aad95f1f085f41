"""Rewind: a player's and a state machine's state copy and assign back, and replay bit for bit."""

import numpy as np
import pytest

from warpanim.anim import BakedClip, Channel, Clip, Player
from warpanim.anim.jump import jump_clips, jump_machine
from warpanim.anim.player import PlayerState
from warpanim.anim.statemachine import StateMachineState
from warpanim.errors import ValidationError

DEVICE = "cpu"


def _clip():
    keys = [(0.0, 0.0), (0.4, 1.0), (1.1, -0.5), (2.0, 0.3)]
    return Clip([Channel([(t, v * (c + 1)) for t, v in keys], ("cycle", "linear")) for c in range(3)], device=DEVICE)


def _player_frames(p, frames=10):
    """Ten frames of VCR calls, the same every time they run from the same state."""
    out = []
    for f in range(frames):
        if f == 2:
            p.pause([1])
        if f == 4:
            p.set_speed([-1.0, 2.0, -4.0, 1.5])
        if f == 6:
            p.play([1])
            p.set_loop("extrapolate", [3])
        if f == 8:
            p.seek(0.3, [0])
        p.update(1 / 24)
        out.append((p.times().copy(), p.playing.numpy().copy(), p.pose().numpy().copy()))
    return out


@pytest.mark.parametrize("kind", ["clip", "baked"])
def test_a_player_rewound_to_a_copied_state_replays_bit_for_bit(kind):
    clip = _clip() if kind == "clip" else _clip().bake(30)
    p = Player(clip, count=4, loop=True)
    p.seek([0.1, 1.9, 0.7, 1.2])
    p.set_speed([1.0, 0.5, -1.0, 3.0])
    p.set_loop(False, [2])
    p.play()
    p.update(0.2)
    snap = p.state.copy()
    assert isinstance(snap, PlayerState)
    first = _player_frames(p)
    assert not np.array_equal(first[0][2], first[-1][2])  # the poses moved
    assert first[-1][1].tolist() != [1, 1, 1, 1]  # instance 2 ran off its end and stopped
    np.testing.assert_allclose(snap.time.numpy(), first[0][0] - np.array([1.0, 0.5, -1.0, 3.0]) / 24, atol=1e-6)
    p.state.assign(snap)
    again = _player_frames(p)
    for (t1, on1, x1), (t2, on2, x2) in zip(first, again):
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(on1, on2)
        np.testing.assert_array_equal(x1, x2)


def test_a_player_state_copy_is_independent_and_assign_checks_the_count():
    p = Player(_clip(), count=2)
    snap = p.state.copy()
    p.play()
    p.update(0.5)
    assert snap.time.numpy().tolist() == [0.0, 0.0] and snap.playing.numpy().tolist() == [0, 0]
    arrays = (p.time, p.speed, p.playing, p.loop)
    p.state.assign(snap)
    assert all(a is b for a, b in zip(arrays, (p.time, p.speed, p.playing, p.loop)))  # in place
    assert p.times().tolist() == [0.0, 0.0]
    with pytest.raises(ValidationError, match="3 instances into 2"):
        p.state.assign(Player(_clip(), count=3).state)


def _machine(n=3):
    clips = jump_clips([0.0, 1.0, 0.0], [0.0, 0.6, 0.5], [0.0, 1.0, -0.3], height_dof=1, device=DEVICE)
    clips["float"] = clips["float"].bake(24)  # a baked clip in the mix
    return jump_machine(clips).instantiate(n, device=DEVICE)


SCRIPT = {
    1: ("JUMP_PRESS", [0, 1]),
    3: ("JUMP_RELEASE", [1]),
    5: ("JUMP_PRESS", [2]),
    7: ("JUMP_RELEASE", [0, 2]),
    9: ("NEAR_GROUND", [0]),
}


def _machine_frames(sm, frames=10, dt=0.06):
    out = []
    for f in range(frames):
        if f in SCRIPT:
            sm.send(*SCRIPT[f])
        sm.update(dt)
        out.append(
            (sm.current(), sm.fired.numpy().copy(), sm.state.blend_elapsed.numpy().copy(), sm.pose().numpy().copy())
        )
    return out


def test_a_state_machine_rewound_to_a_copied_state_replays_bit_for_bit():
    sm = _machine()
    sm.send("JUMP_PRESS", [2])
    sm.update(0.05)  # character 2 is mid-blend into stand2crouch
    sm.send("JUMP_RELEASE", [2])  # queued, not yet applied: part of the state
    snap = sm.state.copy()
    assert isinstance(snap, StateMachineState) and [list(q) for q in snap.queues] == [[], [], ["JUMP_RELEASE"]]
    first = _machine_frames(sm)
    visited = {s for names, *_ in first for s in names}
    assert {"stand", "stand2crouch", "crouch", "takeoff", "hop"} <= visited
    assert first[-1][1].sum() >= 6
    sm.state.assign(snap)
    assert sm.current() == ["stand", "stand", "stand2crouch"] and list(sm.state.queues[2]) == ["JUMP_RELEASE"]
    again = _machine_frames(sm)
    for (n1, f1, b1, x1), (n2, f2, b2, x2) in zip(first, again):
        assert n1 == n2
        np.testing.assert_array_equal(f1, f2)
        np.testing.assert_array_equal(b1, b2)
        np.testing.assert_array_equal(x1, x2)
    # copy_state / assign_state are the same thing by name
    sm.assign_state(snap)
    np.testing.assert_array_equal(_machine_frames(sm)[-1][3], first[-1][3])


def test_a_state_machine_snapshot_does_not_change_when_the_machine_runs_on():
    sm = _machine(3)
    sm.set_param([0.3, 0.7, 0.1])
    snap = sm.copy_state()
    _machine_frames(sm)
    assert snap.current.numpy().tolist() == [sm.entry] * 3 and snap.fired.numpy().tolist() == [0, 0, 0]
    np.testing.assert_allclose(snap.param.numpy(), [0.3, 0.7, 0.1])
    assert all(not q for q in snap.queues)
    with pytest.raises(ValidationError, match="2 characters into 3"):
        sm.state.assign(_machine(2).state)
    with pytest.raises(ValidationError, match="character 3 but the machine has 3"):
        sm.send("JUMP_PRESS", [0, 3])


def test_a_baked_clip_rewinds_like_any_other():
    baked = BakedClip(np.linspace(0, 1, 11)[:, None] ** 2, 10.0, device=DEVICE)
    p = Player(baked, count=1, loop=False)
    p.play()
    snap = p.state.copy()
    poses = [(p.update(0.3), p.pose().numpy().copy())[1] for _ in range(5)]
    p.state.assign(snap)
    assert [(p.update(0.3), p.pose().numpy().copy())[1].tolist() for _ in range(5)] == [x.tolist() for x in poses]
    assert poses[-1][0, 0] == pytest.approx(1.0)  # stopped on the last frame
