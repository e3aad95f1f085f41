"""Fountain: a disk emitter under gravity and drag, a wind gust, ground bounce.

Water-like droplets (radius 2 cm, 2 g, so drag matters: terminal speed
~7 m/s) leave a disk nozzle in a 10-degree cone. Between ``gust_start`` and
``gust_end`` a smooth gust of ``gust`` m/s blows across. Dead droplets are
recycled, so the fountain runs for any length at a fixed capacity.
"""

from __future__ import annotations

import dataclasses
import math

import warpanim as wa
from warpanim.scene import Scene, SceneConfig


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 192
    rate: float = 2500.0  # droplets emitted per second, 1/s
    speed: float = 7.0  # launch speed at the nozzle, m/s
    spread_deg: float = 10.0  # half-angle of the launch cone, deg
    lifetime: float = 2.6  # a droplet's life before it is recycled, s
    radius: float = 0.02  # droplet radius (drag area, ground contact), m
    mass: float = 0.002  # droplet mass, kg
    restitution: float = 0.35  # ground bounce: fraction of normal speed kept
    friction: float = 0.4  # ground Coulomb friction coefficient
    gust: float = 4.0  # peak cross-wind of the gust (+X), m/s
    gust_start: float = 3.0  # time the gust starts, s
    gust_end: float = 6.0  # time the gust ends, s


class Fountain(Scene):
    name = "fountain"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        capacity = int(math.ceil(cfg.rate * cfg.lifetime * 1.1)) + 16
        self.system = wa.ParticleSystem.empty(capacity, mass=cfg.mass, radius=cfg.radius, device=cfg.device)
        self.system.add_emitter(
            wa.Emitter(
                center=(0.0, 0.05, 0.0),
                normal=(0.0, 1.0, 0.0),
                rate=cfg.rate,
                speed=cfg.speed,
                speed_jitter=0.08,
                spread=math.radians(cfg.spread_deg),
                disk_radius=0.06,
                lifetime=cfg.lifetime,
                lifetime_jitter=0.1,
                seed=cfg.seed,
            )
        )
        self.system.add_force(wa.Gravity())
        self.drag = self.system.add_force(wa.Drag(density=1.225, cd=0.47))
        self.system.add_constraint(wa.Ground(restitution=cfg.restitution, friction=cfg.friction, rest_speed=0.3))

    def wind_at(self, t: float) -> float:
        """Gust speed (m/s, +X) at time t: a raised-cosine pulse."""
        c = self.cfg
        if not (c.gust_start < t < c.gust_end):
            return 0.0
        u = (t - c.gust_start) / (c.gust_end - c.gust_start)
        return c.gust * 0.5 * (1.0 - math.cos(2.0 * math.pi * u))

    def define(self, cache) -> None:
        s = 6.0
        cache.static_mesh(
            "/World/Ground",
            [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)],
            [4],
            [0, 3, 2, 1],
            color=(0.32, 0.34, 0.38),
        )
        self.track = cache.points("/World/Fountain")

    def advance(self, frame: int) -> None:
        self.drag.set_wind((self.wind_at(frame * self.frame_dt), 0.0, 0.0))
        self.system.advance(self.frame_dt, self.cfg.substeps)

    def write(self, cache, frame: int) -> None:
        alive = self.system.alive_mask()
        ids = self.system.ids()[alive]  # each particle's id for life
        self.track.write(
            frame,
            self.system.positions()[alive],
            self.system.velocities()[alive],
            widths=2.0 * self.cfg.radius,
            ids=ids,
        )


def build(cfg: Config) -> Fountain:
    return Fountain(cfg)
