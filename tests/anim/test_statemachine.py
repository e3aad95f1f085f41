"""State machines: the course's jump, exit times, interrupts, nesting, batched poses."""

import numpy as np
import pytest

from warpanim.anim import Channel, Clip
from warpanim.anim.jump import jump_clips, jump_machine
from warpanim.anim.statemachine import BlendState, StateMachine, run_script
from warpanim.errors import ValidationError

STAND, CROUCH, AIR = [0.0, 1.0, 0.0], [0.0, 0.6, 0.5], [0.0, 1.0, -0.3]


def _jump(n=1):
    return jump_machine(jump_clips(STAND, CROUCH, AIR, height_dof=1, device="cpu")).instantiate(n, device="cpu")


def _visits(history, who=0):
    seq = [frame[who] for frame in history]
    return [s for k, s in enumerate(seq) if k == 0 or s != seq[k - 1]]


def test_a_full_jump_visits_every_state_in_order():
    sm = _jump()
    script = [(0.1, "JUMP_PRESS"), (1.0, "JUMP_RELEASE"), (2.0, "NEAR_GROUND")]
    hist = run_script(sm, script, fps=60, frames=200)
    assert _visits(hist) == ["stand", "stand2crouch", "crouch", "takeoff", "float", "land", "stand"]


def test_a_quick_tap_hops_instead_of_jumping():
    sm = _jump()
    hist = run_script(sm, [(0.1, "JUMP_PRESS"), (0.2, "JUMP_RELEASE")], fps=60, frames=90)
    assert _visits(hist) == ["stand", "stand2crouch", "hop", "stand"]


def test_a_release_during_takeoff_is_ignored_and_the_jump_goes_on():
    sm = _jump()
    # crouch is reached 0.3 s after the press; takeoff lasts 0.25 s from the first release
    script = [
        (0.1, "JUMP_PRESS"),
        (0.6, "JUMP_RELEASE"),
        (0.7, "JUMP_RELEASE"),
        (0.75, "JUMP_PRESS"),
        (1.5, "NEAR_GROUND"),
    ]
    hist = run_script(sm, script, fps=60, frames=150)
    assert _visits(hist) == ["stand", "stand2crouch", "crouch", "takeoff", "float", "land", "stand"]


def test_each_character_has_its_own_state_and_events_apply_in_queue_order():
    sm = _jump(3)
    sm.send("JUMP_PRESS", [0, 1])
    sm.send("JUMP_RELEASE", [1])  # queued behind the press: character 1 hops at once
    sm.update(0.0)
    assert sm.current() == ["stand2crouch", "hop", "stand"]
    assert list(sm.fired.numpy()) == [1, 2, 0]


def test_exit_time_carries_the_overflow_into_the_next_state():
    sm = _jump()
    sm.send("JUMP_PRESS")
    sm.update(0.0)
    sm.update(0.35)  # stand2crouch lasts 0.3 s
    assert sm.current() == ["crouch"]
    assert sm.state_time.numpy()[0] == pytest.approx(0.05, abs=1e-6)


def test_an_interrupted_blend_restarts_from_its_target():
    sm = _jump()
    sm.send("JUMP_PRESS")
    sm.update(0.0)
    sm.update(0.05)  # still blending stand -> stand2crouch (0.1 s)
    sm.send("JUMP_RELEASE")
    sm.update(0.0)
    assert sm.current() == ["hop"]
    assert sm.state_names[sm.prev.numpy()[0]] == "stand2crouch"  # blending out of the interrupted target


def test_cross_dissolve_pose_is_the_smoothstep_blend_of_the_two_clips():
    a = Clip([Channel([(0, 0.0), (1, 0.0)])], device="cpu")
    b = Clip([Channel([(0, 10.0), (1, 10.0)])], device="cpu")
    m = StateMachine(["GO"]).add_state("a", a).add_state("b", b).add_transition("a", "b", "GO", duration=1.0)
    sm = m.instantiate(1, device="cpu")
    sm.send("GO")
    sm.update(0.0)
    for t, expect in ((0.25, 10 * 0.15625), (0.25, 5.0), (0.5, 10.0)):
        sm.update(t)
        assert sm.pose().numpy()[0, 0] == pytest.approx(expect, abs=1e-4)


def test_blend_states_use_each_characters_parameter():
    walk = Clip([Channel([(0, 2.0), (1, 2.0)])], device="cpu")
    stand = Clip([Channel([(0, 0.0), (1, 0.0)])], device="cpu")
    m = StateMachine().add_state("move", BlendState(stand, walk, "param"))
    sm = m.instantiate(4, device="cpu")
    sm.set_param([0.0, 0.25, 1.0, 2.0])
    sm.update(0.1)
    np.testing.assert_allclose(sm.pose().numpy()[:, 0], [0.0, 0.5, 2.0, 2.0], atol=1e-6)


def test_nested_machines_flatten_and_outer_transitions_apply_from_every_substate():
    c = lambda v, d=1.0: Clip([Channel([(0, v), (d, v)])], device="cpu")  # noqa: E731
    air = (
        StateMachine(["FLIP"])
        .add_state("rise", c(1.0, 0.5), loop=False)
        .add_state("fall", c(2.0))
        .add_state("flip", c(3.0))
    )
    air.add_transition("rise", "fall", None, 0.0).add_transition("fall", "flip", "FLIP", 0.0)
    top = StateMachine(["JUMP", "LAND"]).add_state("ground", c(0.0)).add_state("air", air)
    top.add_transition("ground", "air", "JUMP", 0.0).add_transition("air", "ground", "LAND", 0.0)
    sm = top.instantiate(2, device="cpu")
    assert set(sm.state_names) == {"ground", "air/rise", "air/fall", "air/flip"}
    sm.send("JUMP")
    sm.update(0.0)
    assert sm.current() == ["air/rise", "air/rise"]
    sm.update(0.6)
    assert sm.current() == ["air/fall", "air/fall"]
    sm.send("FLIP", [1])
    sm.send("LAND", [0])
    sm.update(0.0)
    assert sm.current() == ["ground", "air/flip"]
    sm.send("LAND", [1])
    sm.update(0.0)
    assert sm.current() == ["ground", "ground"]
    np.testing.assert_allclose(sm.pose().numpy()[:, 0], [0.0, 0.0])


def test_bad_machines_and_events_are_refused():
    c = Clip([Channel([(0, 0.0), (1, 0.0)])], device="cpu")
    m = StateMachine().add_state("a", c)
    with pytest.raises(ValidationError, match="no state 'b'"):
        m.add_transition("a", "b", "GO")
    with pytest.raises(ValidationError, match="loops, so it never reaches an exit time"):
        m.add_state("b", c).add_transition("a", "b")
    sm = _jump()
    with pytest.raises(ValidationError, match="unknown event 'DUCK'"):
        sm.send("DUCK")
