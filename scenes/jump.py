"""The course's jump state machine on the wasp, driven by a scripted event track.

States stand, stand2crouch, crouch, takeoff, float, land, hop (see
:mod:`warpanim.anim.jump`); the script presses and releases the jump button
and reports NEAR_GROUND. The current state's name is written per frame to
the string attribute ``warpanim:state`` on the character's SkelRoot.
Needs the CSE169 course files (``data_dir`` or ``WARPANIM_CSE169_DATA``).
"""

from __future__ import annotations

import dataclasses

import warpanim as wa
from warpanim.anim.jump import jump_clips, jump_machine
from warpanim.io.course_data import course_data_dir
from warpanim.scene import Scene, SceneConfig

SCRIPT = [
    (0.5, "JUMP_PRESS"),
    (1.2, "JUMP_RELEASE"),
    (2.3, "NEAR_GROUND"),  # a full jump
    (3.4, "JUMP_PRESS"),
    (3.5, "JUMP_RELEASE"),  # a tap: hop
    (4.6, "JUMP_PRESS"),
    (5.2, "JUMP_RELEASE"),
    (5.3, "JUMP_RELEASE"),
    (6.4, "NEAR_GROUND"),  # a second release during takeoff is ignored
]


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 180
    data_dir: str | None = None  # folder of the course files (default WARPANIM_CSE169_DATA)
    jump_height: float = 0.8  # m


class Jump(Scene):
    name = "jump"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = course_data_dir(cfg.data_dir)
        self.skel = wa.read_skel(d / "wasp.skel", device=cfg.device)
        self.skin = wa.read_skin(d / "wasp.skin", self.skel)
        walk = wa.read_anim(d / "wasp_walk.anim")
        stand = walk.evaluate([0.0])[0]
        stand[2] = 0.0
        crouch, air = stand.copy(), stand.copy()
        legs = [k for k, n in enumerate(self.skel.dof_names) if n.startswith(("hip", "knee"))]
        crouch[1] -= 0.3
        crouch[legs] *= 1.35  # fold the legs
        air[legs] *= 0.6  # stretch them
        self.clips = jump_clips(stand, crouch, air, height_dof=1, jump_height=cfg.jump_height, device=cfg.device)
        self.sm = jump_machine(self.clips).instantiate(1, device=cfg.device)
        self.script = sorted(SCRIPT)
        self._next = 0
        self.states: list[str] = []

    def define(self, cache) -> None:
        p, _ = self.skin.deform(self.skel.fk(self.clips["crouch"].evaluate([0.0])))
        y, s = float(p[..., 1].min()), 4.0
        cache.static_mesh(
            "/World/Ground",
            [(-s, y, -s), (s, y, -s), (s, y, s), (-s, y, s)],
            [4],
            [0, 3, 2, 1],
            color=(0.32, 0.34, 0.38),
        )
        self.track = cache.skel("/World/Wasp", self.skel, self.skin, baked=True)
        self.state_track = self.track.attribute("warpanim:state", "string")
        self.rig = wa.Rig(self.skel, self.skin)

    def _events_until(self, t: float) -> None:
        while self._next < len(self.script) and self.script[self._next][0] <= t + 1e-9:
            self.sm.send(self.script[self._next][1])
            self._next += 1

    def advance(self, frame: int) -> None:
        self._events_until(frame * self.frame_dt)
        self.sm.update(self.frame_dt)

    def write(self, cache, frame: int) -> None:
        if frame == 0:
            self._events_until(0.0)
            self.sm.update(0.0)
        state = self.sm.current()[0]
        self.states.append(state)
        self.state_track.write(frame, state)
        self.track.write_rig(frame, self.rig.evaluate_device(self.sm.pose()))  # the pose stays on the device


def build(cfg: Config) -> Jump:
    return Jump(cfg)
