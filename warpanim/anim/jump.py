"""The course's jump state machine (CSE169 review, "State Machine: Jump").

States stand, stand2crouch, crouch, takeoff, float, land, hop; events
JUMP_PRESS, JUMP_RELEASE, NEAR_GROUND::

    stand --JUMP_PRESS--> stand2crouch --(end)--> crouch --JUMP_RELEASE--> takeoff
    takeoff --(end)--> float --NEAR_GROUND--> land --(end)--> stand
    stand2crouch --JUMP_RELEASE--> hop --(end)--> stand     (released before fully crouched)

Clips are authored from three poses (standing, crouched, airborne) and a
root-height DOF.
"""

from __future__ import annotations

import numpy as np

from .channel import Channel
from .clip import Clip
from .statemachine import StateMachine


def _clip(keyframes, name, device):
    """A clip through ``[(time, pose), ...]`` with smooth tangents (flat at the ends)."""
    times = [t for t, _ in keyframes]
    poses = np.array([p for _, p in keyframes], dtype=np.float64)
    chans = []
    for d in range(poses.shape[1]):
        keys = [(t, poses[k, d], "smooth", "smooth") for k, t in enumerate(times)]
        keys[0] = (*keys[0][:2], "flat", "flat")
        keys[-1] = (*keys[-1][:2], "flat", "flat")
        chans.append(Channel(keys, name=f"{name}[{d}]"))
    return Clip(chans, (times[0], times[-1]), name=name, device=device)


def jump_clips(stand, crouch, air, height_dof: int, jump_height: float = 0.6, device=None) -> dict:
    """The seven clips of the jump from three poses; ``height_dof`` is the root's Y translation."""
    stand, crouch, air = (np.asarray(p, dtype=np.float64) for p in (stand, crouch, air))
    up = air.copy()
    up[height_dof] += jump_height
    hover = up.copy()
    hover[height_dof] += 0.05
    hop_top = 0.5 * (stand + air)
    hop_top[height_dof] = stand[height_dof] + 0.2 * jump_height
    return {
        "stand": _clip([(0.0, stand), (1.0, stand)], "stand", device),
        "stand2crouch": _clip([(0.0, stand), (0.3, crouch)], "stand2crouch", device),
        "crouch": _clip([(0.0, crouch), (1.0, crouch)], "crouch", device),
        "takeoff": _clip([(0.0, crouch), (0.25, up)], "takeoff", device),
        "float": _clip([(0.0, up), (0.5, hover), (1.0, up)], "float", device),
        "land": _clip([(0.0, air), (0.15, crouch), (0.45, stand)], "land", device),
        "hop": _clip([(0.0, crouch), (0.25, hop_top), (0.5, stand)], "hop", device),
    }


def jump_machine(clips: dict, blend: float = 0.1) -> StateMachine:
    """The state graph above, cross-dissolving ``blend`` seconds on every transition."""
    m = StateMachine(["JUMP_PRESS", "JUMP_RELEASE", "NEAR_GROUND"])
    m.add_state("stand", clips["stand"], loop=True, start=True)
    for name, loop in (
        ("stand2crouch", False),
        ("crouch", True),
        ("takeoff", False),
        ("float", True),
        ("land", False),
        ("hop", False),
    ):
        m.add_state(name, clips[name], loop=loop)
    m.add_transition("stand", "stand2crouch", "JUMP_PRESS", blend)
    m.add_transition("stand2crouch", "crouch", None, blend)
    m.add_transition("stand2crouch", "hop", "JUMP_RELEASE", blend)
    m.add_transition("crouch", "takeoff", "JUMP_RELEASE", blend)
    m.add_transition("takeoff", "float", None, blend)
    m.add_transition("float", "land", "NEAR_GROUND", blend)
    m.add_transition("land", "stand", None, blend)
    m.add_transition("hop", "stand", None, blend)
    return m
