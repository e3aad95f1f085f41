"""Pour: a nozzle filling a container around an obstacle, on boundary particles alone.

The nozzle emits whole lattice layers (a disk of particles at the fluid's
spacing) at the rate that keeps the jet's spacing, so new particles never
overlap. The container's walls and a ball obstacle are Akinci 2012 boundary
particles (``psi_b = rho0 / sum W``) and nothing else: no contact guard
(``guard=true`` adds a ``Box`` and a ``MeshCollider`` back). A lone splash
particle is held too: an Akinci wall counts as a whole fluid layer, so a
particle closer to it than :func:`~warpanim.sim.sph.fluid.boundary_gap` reads
above rho0 and is pushed back. DFSPH with the cubic spline is the default
(``solver=wcsph|pcisph|dfsph``, ``kernel=cubic|wendland|muller``), its step
from the CFL condition each frame. Particles that leave the domain are
removed (their slots go dead). Written as USD points and a marching-cubes
surface.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import trimesh

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.geometry.surface import MarchingCubes
from warpanim.sim.particles.nozzle import Nozzle, remove_outside
from warpanim.sim.sph.dfsph import DFSPH
from warpanim.sim.sph.fluid import WCSPH, box_boundary, calibrated_mass, cfl_substeps, mesh_boundary
from warpanim.sim.sph.options import SPHOptions
from warpanim.sim.sph.pcisph import PCISPH

LO, HI = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.5, 0.6])


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 120
    spacing: float = 0.035  # particle spacing, m
    capacity: int = 6000  # most particles alive at once
    jet_speed: float = 1.5  # speed out of the nozzle, m/s
    nozzle_radius: float = 0.07  # nozzle radius, m
    surface: bool = True  # also a marching-cubes surface each frame
    solver: str = "dfsph"  # dfsph, pcisph or wcsph
    kernel: str = "cubic"  # cubic, muller or wendland
    viscosity: float = 0.01  # kinematic viscosity
    guard: bool = False  # also contacts at the walls and the ball (not needed)


class Pour(Scene):
    name = "pour"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = self.d = cfg.spacing
        h = 2 * d
        self.ball = trimesh.creation.icosphere(subdivisions=3, radius=0.12)
        self.ball.apply_translation((0.3, 0.12, 0.3))
        boundary = np.vstack([box_boundary(LO, HI, d / 2), mesh_boundary(self.ball.vertices, self.ball.faces, d / 2)])
        self.system = wa.ParticleSystem.empty(
            cfg.capacity, mass=calibrated_mass(d, h, 1000.0, cfg.kernel), radius=0.5 * d, device=cfg.device
        )
        self.system.add_force(wa.Gravity())
        self.max_speed = math.sqrt(2 * 9.81 * 0.8) + cfg.jet_speed  # the nozzle's height, plus the jet
        common = dict(viscosity=cfg.viscosity, boundary=boundary, kernel=cfg.kernel)
        step = 0.3 * d / self.max_speed  # the incompressible solvers' first step (the CFL step then adapts)
        solvers = {"wcsph": (WCSPH, {}), "pcisph": (PCISPH, {"dt": 0.5 * step}), "dfsph": (DFSPH, {"dt": step})}
        if cfg.solver not in solvers:
            raise ConfigError(f"pour: --set solver={cfg.solver}: expected wcsph, pcisph or dfsph")
        solver, solve = solvers[cfg.solver]
        options = SPHOptions(h=h, max_speed=self.max_speed, spacing=d, **common)
        self.fluid = self.system.set_solver(solver(options, **solve))
        if cfg.guard:
            self.system.add_constraint(wa.Box(LO, (HI[0], 3.0, HI[2]), friction=0.05))
            self.system.add_constraint(wa.MeshCollider(self.ball.vertices, self.ball.faces, thickness=0.0))
        self.substeps = max(1, math.ceil(self.frame_dt / self.fluid.max_step()))
        self.steps = 0
        self.nozzle = Nozzle(self.system, (0.15, 0.8, 0.2), (0.0, -1.0, 0.0), cfg.nozzle_radius, cfg.jet_speed, d)
        g2 = 0.45 * d
        self.grid = (LO - 2 * g2, g2, tuple(int(math.ceil((HI[k] - LO[k] + 0.5 + 4 * g2) / g2)) + 1 for k in range(3)))
        self.mc = MarchingCubes(self.grid[0], g2, self.grid[2], device=cfg.device) if cfg.surface else None

    def define(self, cache) -> None:
        b = self.ball
        cache.static_mesh(
            "/World/Ball",
            b.vertices * 0.99 + np.array([0.3, 0.12, 0.3]) * 0.01,
            [3] * len(b.faces),
            b.faces.reshape(-1),
            color=(0.85, 0.7, 0.4),
        )
        lo, hi = LO, HI
        v = [(lo[0], 0, lo[2]), (hi[0], 0, lo[2]), (hi[0], 0, hi[2]), (lo[0], 0, hi[2])]
        cache.static_mesh("/World/Floor", v, [4], [0, 3, 2, 1], color=(0.3, 0.3, 0.33))
        self.points = cache.points("/World/Water")
        self.surface = cache.dynamic_mesh("/World/WaterSurface", color=(0.15, 0.45, 0.85)) if self.mc else None

    @property
    def emitted(self) -> int:
        return self.nozzle.emitted

    @property
    def layer(self):
        return self.nozzle.layer

    def advance(self, frame: int) -> None:
        remove_outside(self.system, LO - [0.3, 0.3, 0.3], HI + [0.3, 1.0, 0.3])
        self.nozzle.emit(frame * self.frame_dt)
        if hasattr(self.fluid, "set_step"):  # the CFL step on the fastest particle, each frame
            n = cfl_substeps(self.system, self.fluid, self.frame_dt, min_speed=self.max_speed)
            self.substeps = n if self.cfg.solver == "dfsph" else 2 * n
            self.fluid.set_step(self.frame_dt / self.substeps)
        self.system.advance(self.frame_dt, self.substeps)
        self.steps += self.substeps

    def write(self, cache, frame: int) -> None:
        s = self.system
        alive = s.alive_mask()
        self.points.write(frame, s.positions()[alive], s.velocities()[alive], widths=0.5 * self.d, ids=s.ids()[alive])
        if self.mc is not None and alive.any():
            self.fluid.update_density(s.model, s.state)
            field = self.fluid.color_field(s.model, s.state, self.grid[0], self.grid[1], self.grid[2])
            p, n, t = self.mc.extract(field, 0.5)
            self.surface.write(frame, p, t, -n)


def build(cfg: Config) -> Pour:
    return Pour(cfg)
