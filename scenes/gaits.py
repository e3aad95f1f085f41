"""Gaits: the built-in hexapod and quadruped walking curved loops over rolling ground, each gait in turn.

The quadruped runs through walk, trot, pace, canter and rotary gallop, the
hexapod through wave, ripple and tripod, ``seconds_per_gait`` each (blended
over ``blend_time``), following closed Catmull-Rom loops by pure pursuit.
Feet are planted by the gait and legs posed by two-bone IK
(:class:`~warpanim.gait.walker.Walker`); both creatures are skinned UsdSkel
characters with baked meshes. The current gait is the time-sampled string
``warpanim:gait`` on each character. ``warpanim render`` draws it with the
showcase look, the camera following the two creatures.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from warpanim.gait.terrain import Heightfield
from warpanim.gait.walker import GaitSchedule, Path, creature_walker
from warpanim.rig.creatures import creature
from warpanim.scene import Scene, SceneConfig

QUADRUPED_GAITS = (("walk", 0.7), ("trot", 1.4), ("pace", 1.4), ("canter", 2.0), ("rotary_gallop", 2.6))
HEXAPOD_GAITS = (("wave", 0.15), ("ripple", 0.3), ("tripod", 0.5))


def loop(rx: float, rz: float, wobble: float, n: int = 10, phase: float = 0.0) -> Path:
    """A closed, gently wavy oval (m) centred on the origin."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False) + phase
    r = 1 + wobble * np.sin(3 * a)
    return Path.curve(np.stack([rx * r * np.cos(a), rz * r * np.sin(a)], 1), samples=40 * n, closed=True)


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 360
    fps: float = 24.0
    seconds_per_gait: float = 3.0  # time in each gait before the next, s
    blend_time: float = 0.8  # gait blend time, s
    amplitude: float = 0.15  # height of the hills, m
    size: float = 40.0  # side of the terrain, m
    hexapod: bool = True  # include the hexapod
    quadruped: bool = True  # include the quadruped


class Gaits(Scene):
    name = "gaits"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        dev = cfg.device
        self.terrain = Heightfield.hills(
            size=cfg.size, cell=0.2, amplitude=cfg.amplitude, wavelength=4.0, seed=cfg.seed, device=dev
        )
        self.actors = []
        if cfg.quadruped:
            self._add("Quadruped", creature("quadruped", device=dev), QUADRUPED_GAITS, loop(7.0, 5.0, 0.08))
        if cfg.hexapod:
            self._add("Hexapod", creature("hexapod", device=dev), HEXAPOD_GAITS, loop(3.2, 2.4, 0.1, phase=0.4))

    def _add(self, name, c, gaits, path):
        p0, p1 = path.at(0.0), path.at(0.05)
        yaw = math.atan2(p1[0] - p0[0], p1[1] - p0[1])
        sched = GaitSchedule([(g, i + 1.0) for i, (g, _) in enumerate(gaits)])  # chosen by set_gait, not speed
        wk = creature_walker(
            c, gaits=sched, terrain=self.terrain, start=[(p0[0], p0[1], yaw)], blend_time=self.cfg.blend_time
        )
        wk.set_gait(0)
        wk.follow(path, gaits[0][1], lookahead=0.5 + 0.4 * c.stand_height)
        self.actors.append(dict(name=name, creature=c, walker=wk, gaits=gaits))

    def gait_at(self, gaits, t: float) -> int:
        return int(t / self.cfg.seconds_per_gait) % len(gaits)

    def define(self, cache) -> None:
        from warpanim.io.usd_walker import WalkerTrack, set_render_hints, write_terrain

        write_terrain(cache, self.terrain, stride=2)
        for a in self.actors:
            a["track"] = WalkerTrack(cache, a["walker"], a["creature"].skin, a["name"], color=a["creature"].color)
        tracks = [a["track"] for a in self.actors]
        set_render_hints(
            cache, [t.baked_path for t in tracks], captions=[t.gait_caption for t in tracks], ground="/World/Ground"
        )

    def advance(self, frame: int) -> None:
        t = frame * self.frame_dt
        for a in self.actors:
            wk, gaits = a["walker"], a["gaits"]
            i = self.gait_at(gaits, t)
            wk.set_gait(i)
            wk.path_speed[:] = gaits[i][1]
            wk.step(self.frame_dt)

    def write(self, cache, frame: int) -> None:
        for a in self.actors:
            a["track"].write(frame)


def build(cfg: Config) -> Gaits:
    return Gaits(cfg)
