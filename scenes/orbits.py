"""Orbits: a disk of bodies on Kepler orbits around a star, stirred by a planet.

Units are scaled (G = 1, star mass 1, lengths in AU-like units) so one inner
orbit takes ~2 pi time units; ``time_scale`` maps scene seconds to time units.
Every body attracts every other (O(N^2) N-body gravity, Plummer-softened).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 240
    bodies: int = 1500  # disk particles around the star and the planet
    substeps: int = 16
    time_scale: float = 2.0  # simulated time per second of the cache
    planet_mass: float = 0.02  # planet mass (the star's is 1; G = 1)
    planet_radius: float = 2.2  # planet orbit radius
    disk_mass: float = 0.01  # the whole disk's mass, shared by its particles
    softening: float = 0.03  # Plummer softening length of the gravity


class Orbits(Scene):
    name = "orbits"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        if cfg.planet_radius <= 0 or cfg.bodies < 1:
            raise ConfigError("orbits: planet_radius must be > 0 and bodies >= 1")
        rng = np.random.default_rng(cfg.seed)
        n = cfg.bodies
        r = np.sqrt(rng.uniform(0.8**2, 3.6**2, n))
        th = rng.uniform(0, 2 * np.pi, n)
        y = rng.normal(0, 0.02, n)
        pos = np.stack([r * np.cos(th), y, r * np.sin(th)], axis=1)
        speed = np.sqrt(1.0 / r)
        vel = np.stack([-speed * np.sin(th), np.zeros(n), speed * np.cos(th)], axis=1)
        mass = np.full(n, cfg.disk_mass / n)
        rp = cfg.planet_radius
        pos = np.vstack([[0, 0, 0], [rp, 0, 0], pos])
        vel = np.vstack([[0, 0, 0], [0, 0, np.sqrt(1.0 / rp)], vel])
        mass = np.concatenate([[1.0, cfg.planet_mass], mass])
        # move to the centre-of-mass frame so the system does not drift
        vel -= (mass[:, None] * vel).sum(0) / mass.sum()
        radius = np.concatenate([[0.12, 0.06], np.full(n, 0.018)])
        self.system = wa.ParticleSystem(pos, vel, mass=mass, radius=radius, device=cfg.device)
        self.system.add_force(wa.NBodyGravity(G=1.0, softening=cfg.softening))
        self.widths = 2.0 * radius

    def define(self, cache) -> None:
        self.track = cache.points("/World/Bodies")

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt * self.cfg.time_scale, self.cfg.substeps)

    def write(self, cache, frame: int) -> None:
        self.track.write(
            frame, self.system.positions(), self.system.velocities(), widths=self.widths, ids=self.system.ids()
        )


def build(cfg: Config) -> Orbits:
    return Orbits(cfg)
