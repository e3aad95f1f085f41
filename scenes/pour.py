"""Pour: a nozzle filling a container around an obstacle (WCSPH with boundary particles).

The nozzle emits whole lattice layers (a disk of particles at the fluid's
spacing) at the rate that keeps the jet's spacing, so new particles never
overlap. The container's walls and a ball obstacle are boundary particles
(Akinci 2012, calibrated), guarded by contacts; particles that leave the
domain are removed (their slots go dead). Written as USD points and a
marching-cubes surface.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import trimesh

import warpanim as wa
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.sph import box_boundary, calibrated_mass, mesh_boundary
from warpanim.sim.sph import SPHFluid
from warpanim.sim.surface import MarchingCubes

LO, HI = np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.5, 0.6])


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 120
    spacing: float = 0.035
    capacity: int = 6000
    jet_speed: float = 1.5
    nozzle_radius: float = 0.07
    surface: bool = True


class Pour(Scene):
    name = "pour"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = self.d = cfg.spacing
        h = 2 * d
        self.ball = trimesh.creation.icosphere(subdivisions=3, radius=0.12)
        self.ball.apply_translation((0.3, 0.12, 0.3))
        boundary = np.vstack([box_boundary(LO, HI, d / 2), mesh_boundary(self.ball.vertices, self.ball.faces, d / 2)])
        self.system = wa.ParticleSystem.empty(cfg.capacity, mass=calibrated_mass(d, h, 1000.0), radius=0.5 * d, device=cfg.device)
        self.system.add_force(wa.Gravity())
        self.fluid = self.system.add_force(SPHFluid(h, 1000.0, max_speed=math.sqrt(2 * 9.81 * 0.8) + cfg.jet_speed, spacing=d, boundary=boundary, boundary_spacing=d / 2))
        # contacts guard the boundary particles (splashes are too sparse to build pressure)
        self.system.add_constraint(wa.Box(LO, (HI[0], 3.0, HI[2]), friction=0.05))
        self.system.add_constraint(wa.MeshCollider(self.ball.vertices, self.ball.faces, thickness=0.0))
        self.substeps = max(1, math.ceil(self.frame_dt / self.fluid.max_step()))
        # one nozzle layer: lattice points in the disk, emitted every d / speed seconds
        r = cfg.nozzle_radius
        g = np.arange(-r, r + 1e-9, d)
        X, Z = np.meshgrid(g, g, indexing="ij")
        keep = X**2 + Z**2 <= r * r
        self.layer = np.stack([X[keep] + 0.15, np.full(keep.sum(), 0.8), Z[keep] + 0.2], 1)
        self.period = d / cfg.jet_speed
        self.emitted = 0
        self.next_slot = 0
        g2 = 0.45 * d
        self.grid = (LO - 2 * g2, g2, tuple(int(math.ceil((HI[k] - LO[k] + 0.5 + 4 * g2) / g2)) + 1 for k in range(3)))
        self.mc = MarchingCubes(self.grid[2], g2, self.grid[0], device=cfg.device) if cfg.surface else None

    def _emit(self, t: float) -> None:
        """Emit the layers due by time t into the oldest free slots; remove escaped particles."""
        s = self.system
        x, v, alive = s.positions(), s.velocities(), s.alive_mask()
        gone = alive & ((x[:, 1] < LO[1] - 0.3) | np.any(np.abs(x[:, [0, 2]] - 0.3) > 0.8, axis=1))
        alive[gone] = False
        due = int(math.floor(t / self.period)) + 1
        free = np.flatnonzero(~alive)
        while self.emitted < due and len(free) >= len(self.layer):
            k = free[: len(self.layer)]
            free = free[len(self.layer):]
            lag = t - self.emitted * self.period  # layers emitted late start further down the jet
            x[k] = self.layer - [0, self.cfg.jet_speed * lag, 0]
            v[k] = [0.0, -self.cfg.jet_speed, 0.0]
            alive[k] = True
            self.emitted += 1
        s.state.x.assign(x.astype(np.float32))
        s.state.v.assign(v.astype(np.float32))
        s.state.alive.assign(alive.astype(np.int32))

    def define(self, cache) -> None:
        b = self.ball
        cache.static_mesh("/World/Ball", b.vertices * 0.99 + np.array([0.3, 0.12, 0.3]) * 0.01, [3] * len(b.faces), b.faces.reshape(-1), color=(0.85, 0.7, 0.4))
        lo, hi = LO, HI
        v = [(lo[0], 0, lo[2]), (hi[0], 0, lo[2]), (hi[0], 0, hi[2]), (lo[0], 0, hi[2])]
        cache.static_mesh("/World/Floor", v, [4], [0, 3, 2, 1], color=(0.3, 0.3, 0.33))
        self.points = cache.points("/World/Water")
        self.surface = cache.dynamic_mesh("/World/WaterSurface") if self.mc else None
        if self.surface is not None:
            self.surface.prim.CreateDisplayColorAttr([(0.15, 0.45, 0.85)])

    def advance(self, frame: int) -> None:
        self._emit(frame * self.frame_dt)
        self.system.advance(self.frame_dt, self.substeps)

    def write(self, cache, frame: int) -> None:
        s = self.system
        alive = s.alive_mask()
        self.points.write(frame, s.positions()[alive], s.velocities()[alive], widths=0.5 * self.d, ids=np.flatnonzero(alive))
        if self.mc is not None and alive.any():
            self.fluid.update_density(s.model, s.state)
            field = self.fluid.color_field(s.model, s.state, self.grid[0], self.grid[1], self.grid[2])
            p, n, t = self.mc.extract(field, 0.5)
            self.surface.write(frame, p, t, -n)


def build(cfg: Config) -> Pour:
    return Pour(cfg)
