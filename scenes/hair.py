"""Hair: strands on a moving head.

Strands grow from the upper part of a 0.12 m head (a sphere) that sways
and bobs; their roots follow the scalp (moving pins), the strands collide
with the head and a neck capsule, and hang under gravity and drag.
Written as UsdGeomBasisCurves with time-sampled points and widths.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import trimesh

import warpanim as wa
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.cloth.cloth import stable_substeps


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 144
    substeps: int = 0  # 0: from the stability limit
    strands: int = 600  # hair strands on the head
    segments: int = 14  # springs per strand
    length: float = 0.3  # strand length, m


R = 0.12


class Hair(Scene):
    name = "hair"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        rng = np.random.default_rng(cfg.seed)
        d = rng.normal(size=(cfg.strands * 4, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        d = d[(d[:, 1] > 0.1) & (d[:, 2] < 0.6)][: cfg.strands]  # the scalp: top and back
        self.dirs = d
        c = self.head_center(0.0)
        self.system, self.springs, self.roots = wa.make_hair(
            c + R * d,
            d,
            cfg.length,
            cfg.segments,
            mass=2e-4,
            ks=(60.0, 0.6),
            kd=(0.002, 0.0002),
            radius=0.004,
            device=cfg.device,
        )
        self.system.add_force(wa.Gravity())
        self.system.add_force(wa.Drag(density=1.225, cd=1.0, area=0.0004))
        self.head = self.system.add_constraint(wa.Sphere(c, R, friction=0.3))
        self.neck = self.system.add_constraint(wa.Capsule(c - [0, R * 0.6, 0], c - [0, R * 2.5, 0], 0.05, friction=0.3))
        self.pins = wa.PinTargets(self.system, self.roots)
        self.substeps = cfg.substeps or stable_substeps(
            self.system, self.springs, self.frame_dt, budget=cfg.max_substeps
        )
        wa.check_step(self.system, self.springs, self.frame_dt / self.substeps)

    def head_center(self, t: float) -> np.ndarray:
        return np.array([0.15 * math.sin(2 * math.pi * 0.5 * t), 1.6 + 0.03 * math.sin(2 * math.pi * 1.0 * t), 0.0])

    def define(self, cache) -> None:
        S, P = self.system.strands
        self.track = cache.curves("/World/Hair", [P] * S, color=(0.45, 0.27, 0.12))
        ball = trimesh.creation.icosphere(subdivisions=3, radius=R * 0.97)
        faces = ball.faces
        self.head_track = cache.mesh("/World/Head", [3] * len(faces), faces.reshape(-1), color=(0.9, 0.72, 0.6))
        self.ball = ball.vertices

    def advance(self, frame: int) -> None:
        dt = self.frame_dt
        t0 = (frame - 1) * dt
        c0, c1 = self.head_center(t0), self.head_center(t0 + dt)
        vel = (c1 - c0) / dt
        self.pins.set(c0 + R * self.dirs, c1 + R * self.dirs, dt)
        self.head.move(c0, vel)
        self.neck.move(c0 - [0, R * 0.6, 0], c0 - [0, R * 2.5, 0], vel)
        self.system.advance(dt, self.substeps)

    def write(self, cache, frame: int) -> None:
        self.track.write(frame, self.system.positions(), widths=0.002)
        self.head_track.write(frame, self.ball + self.head_center(frame * self.frame_dt))


def build(cfg: Config) -> Hair:
    return Hair(cfg)
