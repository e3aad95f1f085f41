"""Floating: a light box dropped into a tank of water splashes, bobs and floats (two-way SPH-rigid coupling).

The tank's walls are Akinci boundary particles; the box is a rigid body
(:class:`~warpanim.sim.rigid.bodies.RigidBodySystem`, gravity, ``density`` kg/m^3) whose surface
particles (:class:`~warpanim.sim.coupling.sph_rigid.RigidBoundary`) ride its pose and push the
water, while the water's pressure on them is summed into its force and torque.
DFSPH with the cubic spline, the CFL step each frame, the two systems stepped in
lockstep (:func:`~warpanim.sim.rigid.forces.advance_together`, fluid first). Neither
has a contact guard. Written as USD points (the water) and the Xform
``/World/Box/Box`` with time-sampled translate and orient.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.coupling.body_springs import advance_together
from warpanim.sim.coupling.sph_rigid import RigidBoundary
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.sph.dfsph import DFSPH
from warpanim.sim.sph.fluid import calibrated_mass, cfl_substeps, fluid_box_boundary, lattice
from warpanim.sim.sph.options import SPHOptions

TANK = np.array([0.48, 0.24, 0.48])  # m: the water's box (width, depth, length)


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 72
    spacing: float = 0.04
    density: float = 500.0  # kg/m^3 of the box
    half_extents: tuple = (0.1, 0.05, 0.1)  # m
    drop: float = 0.1  # m from the water's surface to the box's bottom
    viscosity: float = 1.0


class Floating(Scene):
    name = "floating"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = self.d = float(cfg.spacing)
        he = self.half_extents = np.asarray(cfg.half_extents, float)
        if he.shape != (3,) or np.any(he <= 0) or np.any(2 * he + 2 * d > TANK[[0, 0, 2]]):
            raise ConfigError(f"floating: half_extents {cfg.half_extents} must be 3 positive sizes that fit the tank")
        if cfg.density <= 0:
            raise ConfigError(f"floating: density must be > 0 kg/m^3, got {cfg.density}")
        h = 2 * d
        x = lattice((0, 0, 0), TANK, d)
        walls, self.wall_lo, _ = fluid_box_boundary((0, 0, 0), (TANK[0], 3 * TANK[1], TANK[2]), d)
        b = RigidBodyBuilder()
        start = (TANK[0] / 2, TANK[1] + cfg.drop + he[1], TANK[2] / 2)
        b.add_box(he, density=cfg.density, x=start, name="Box")
        self.bodies = b.build(device=cfg.device)
        self.bodies.add_force(BodyGravity())
        self.coupling = RigidBoundary(self.bodies, 0.5 * d, static=walls)
        self.system = wa.ParticleSystem(x, mass=calibrated_mass(d, h, 1000.0), radius=0.5 * d, device=cfg.device)
        self.system.add_force(wa.Gravity())
        self.max_speed = math.sqrt(2 * 9.81 * (cfg.drop + TANK[1]))
        options = SPHOptions(
            h=h, spacing=d, max_speed=self.max_speed, viscosity=cfg.viscosity, boundary=self.coupling.boundary
        )
        self.fluid = self.system.set_solver(DFSPH(options, dt=0.3 * d / self.max_speed))
        self.coupling.attach(self.system, self.fluid)
        self.steps = 0

    def define(self, cache) -> None:
        self.track = cache.bodies("/World/Box", self.bodies, colors=[(0.85, 0.55, 0.1)])
        self.points = cache.points("/World/Water")

    def advance(self, frame: int) -> None:
        n = cfl_substeps(self.system, self.fluid, self.frame_dt, min_speed=self.max_speed)
        advance_together([self.system, self.bodies], self.frame_dt, n)
        self.steps += n

    def write(self, cache, frame: int) -> None:
        s = self.system
        self.points.write(frame, s.positions(), s.velocities(), widths=0.5 * self.d)
        self.track.write(frame, self.bodies.positions(), self.bodies.orientations())


def build(cfg: Config) -> Floating:
    return Floating(cfg)
