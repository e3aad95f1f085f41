"""The wasp walking: the course's walk cycle on the skinned wasp, beside the fountain.

``wasp_walk.anim`` plays through a :class:`~warpanim.anim.player.Player`
(its root translation is ``cycle_offset``, so the wasp walks on), and the
pose drives FK and skinning. The character is written as UsdSkel plus a
baked mesh; the fountain (``fountain=false`` to leave it out) sprays beside
the path. Needs the CSE169 course files (``data_dir`` or ``WARPANIM_CSE169_DATA``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.io.course_data import course_data_dir
from warpanim.scene import Scene, SceneConfig

from . import fountain as fountain_scene


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 192
    data_dir: str | None = None
    speed: float = 1.0
    fountain: bool = True


class WaspWalk(Scene):
    name = "wasp_walk"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = course_data_dir(cfg.data_dir)
        self.skel = wa.read_skel(d / "wasp.skel", device=cfg.device)
        self.skin = wa.read_skin(d / "wasp.skin", self.skel)
        self.clip = wa.read_anim(d / "wasp_walk.anim", device=cfg.device)
        self.player = wa.Player(self.clip, count=1, loop="extrapolate")
        self.player.set_speed(cfg.speed)
        self.player.play()
        self.fountain = None
        if cfg.fountain:
            fc = fountain_scene.Config(device=cfg.device, fps=cfg.fps, substeps=cfg.substeps, rate=1500.0, speed=6.0, gust=0.0)
            self.fountain = fountain_scene.Fountain(fc)
        low = self._lowest_point()
        self.ground = low

    def _lowest_point(self) -> float:
        t = np.linspace(0, 4, 25)
        p, _ = self.skin.deform(self.skel.fk(self.clip.evaluate(t)))
        return float(p[..., 1].min())

    def define(self, cache) -> None:
        s, y = 6.0, self.ground
        cache.static_mesh("/World/Ground", [(-s, y, -s), (s, y, -s), (s, y, s), (-s, y, s)], [4], [0, 3, 2, 1], color=(0.2, 0.21, 0.24))
        # turned to walk along +x, across the default camera's view
        self.track = cache.skel(self.skel, self.skin, name="Wasp", baked=True, xform=_place(-2.0, 0.0, 0.6, yaw=-math.pi / 2))
        if self.fountain is not None:
            self.fountain_track = cache.points("/World/Fountain")
            self._fountain_offset = np.array([0.4, y, -1.4])

    def advance(self, frame: int) -> None:
        self.player.update(self.frame_dt)
        if self.fountain is not None:
            self.fountain.advance(frame)

    def write(self, cache, frame: int) -> None:
        pose = self.player.pose().numpy()[0]
        self.track.write(frame, pose)
        if self.fountain is not None:
            sysm = self.fountain.system
            alive = sysm.alive_mask()
            self.fountain_track.write(frame, sysm.positions()[alive] + self._fountain_offset, sysm.velocities()[alive], widths=2 * self.fountain.cfg.radius, ids=np.flatnonzero(alive))


def _place(x, y, z, yaw=0.0):
    m = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = (x, y, z)
    return m


def build(cfg: Config) -> WaspWalk:
    return WaspWalk(cfg)
