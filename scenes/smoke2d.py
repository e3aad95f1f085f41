"""2D smoke plume: a hot smoke source at the bottom of a tall box rises by buoyancy past a
round obstacle and curls into vortices.

Grid fluid on a ``nx x 2 nx`` MAC grid, open at the top, MacCormack advection,
Fedkiw-Stam-Jensen buoyancy, PCG projection. Each frame writes density and
temperature as a ``UsdVol.Volume`` dense grid; render it to a video with

    warpanim run smoke2d --out out/smoke2d.usdc
    warpanim render out/smoke2d.usdc --out out/smoke2d.mp4
"""

from __future__ import annotations

import dataclasses

import numpy as np

from warpanim.scene import Scene, SceneConfig
from warpanim.sim.grid.forces import Buoyancy, SmokeSource
from warpanim.sim.grid.solver import GridSolver
from warpanim.sim.grid.system import make_grid_fluid


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 150
    fps: float = 30.0
    substeps: int = 2
    nx: int = 128  # cells across (the box is twice as tall)
    width: float = 1.0  # m
    buoyancy: float = 3.0  # beta, m/s^2 per unit temperature
    weight: float = 0.2  # alpha, m/s^2 per unit density
    viscosity: float = 0.0  # kinematic viscosity
    obstacle: bool = True  # a round obstacle in the plume


class Smoke2D(Scene):
    name = "smoke2d"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        nx = cfg.nx
        dx = cfg.width / nx
        solid = None
        if cfg.obstacle:
            c = (np.stack(np.meshgrid(np.arange(nx), np.arange(2 * nx), indexing="ij"), -1) + 0.5) * dx
            solid = np.hypot(c[..., 0] - 0.58 * cfg.width, c[..., 1] - 0.75 * cfg.width) < 0.1 * cfg.width
            solid = solid[:, :, None].astype(np.int32)
        self.system = make_grid_fluid(
            (nx, 2 * nx),
            dx,
            solver=GridSolver(viscosity=cfg.viscosity),
            boundary={"+y": "open"},
            solid=solid,
            device=cfg.device,
        )
        self.system.add_source(
            SmokeSource(
                (0.5 * cfg.width, 0.15 * cfg.width, 0.0),
                0.07 * cfg.width,
                density=1.0,
                temperature=1.0,
                velocity=(0.0, 0.5, 0.0),
            )
        )
        self.system.add_force(Buoyancy(alpha=cfg.weight, beta=cfg.buoyancy))

    def define(self, cache) -> None:
        m = self.system.model
        self.volume = cache.volume("/World/Smoke", m.shape, m.dx, m.origin, fields=("density", "temperature"))

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.cfg.substeps)

    def write(self, cache, frame: int) -> None:
        s = self.system.state
        self.volume.write(frame, density=s.density.numpy(), temperature=s.temperature.numpy())


def build(cfg: Config) -> Smoke2D:
    return Smoke2D(cfg)
