"""Dam break: a column of water released in a box (WCSPH), with its surface.

A 0.5 x 0.8 x 0.6 m column on a lattice of ``spacing`` collapses into a
1.6 x 1.2 x 0.6 m box. Written as USD points and, each frame, a
marching-cubes surface of the SPH colour field on a grid finer than the
particle radius (a Mesh with time-sampled topology).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.sph import lattice, make_fluid
from warpanim.sim.surface import MarchingCubes

BOX = (np.array([0.0, 0.0, 0.0]), np.array([1.6, 1.2, 0.6]))


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    spacing: float = 0.04
    surface: bool = True
    viscosity: float = 0.01
    cohesion: float = 0.0  # surface tension gamma (Akinci 2013); 0 = off


class DamBreak(Scene):
    name = "dam_break"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = cfg.spacing
        x = lattice(BOX[0], (0.5, 0.8, 0.6), d)
        self.system, self.fluid = make_fluid(
            x, d, max_speed=math.sqrt(2 * 9.81 * 0.8), viscosity=cfg.viscosity, cohesion=cfg.cohesion, device=cfg.device
        )
        self.system.add_force(wa.Gravity())
        self.system.add_constraint(wa.Box(BOX[0], BOX[1], restitution=0.0, friction=0.05))
        self.substeps = (
            cfg.substeps
            if cfg.substeps != SceneConfig.substeps
            else max(1, math.ceil(self.frame_dt / self.fluid.max_step()))
        )
        g = 0.45 * d  # finer than the particle radius (d / 2)
        self.grid_spacing = g
        self.grid_origin = BOX[0] - 2 * g
        self.grid_shape = tuple(int(math.ceil((BOX[1][k] - BOX[0][k] + 4 * g) / g)) + 1 for k in range(3))
        self.mc = MarchingCubes(self.grid_shape, g, self.grid_origin, device=cfg.device) if cfg.surface else None

    def define(self, cache) -> None:
        lo, hi = BOX
        v = [(lo[0], lo[1], lo[2]), (hi[0], lo[1], lo[2]), (hi[0], lo[1], hi[2]), (lo[0], lo[1], hi[2])]
        cache.static_mesh("/World/Floor", v, [4], [0, 3, 2, 1], color=(0.3, 0.3, 0.33))
        self.points = cache.points("/World/Water")
        self.surface = cache.dynamic_mesh("/World/WaterSurface") if self.mc else None
        if self.surface is not None:
            self.surface.prim.CreateDisplayColorAttr([(0.15, 0.45, 0.85)])

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.substeps)

    def write(self, cache, frame: int) -> None:
        s = self.system
        self.points.write(frame, s.positions(), s.velocities(), widths=0.5 * self.cfg.spacing)
        if self.mc is not None:
            self.fluid.update_density(s.model, s.state)
            field = self.fluid.color_field(s.model, s.state, self.grid_origin, self.grid_spacing, self.grid_shape)
            p, n, t = self.mc.extract(field, 0.5)
            self.surface.write(frame, p, t, -n)  # the colour field rises inwards: outward normal is -grad


def build(cfg: Config) -> DamBreak:
    return DamBreak(cfg)
