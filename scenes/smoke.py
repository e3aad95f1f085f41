"""3D smoke plume rising around a sphere.

A hot smoke source on the floor of a ``n x 2n x n`` box (open at the top)
rises by buoyancy and parts around a solid sphere (obstacle cells,
``obstacle_slip`` walls). Grid fluid: MAC grid, MacCormack advection, implicit
viscosity, Jacobi-PCG projection.

Output per frame (no PyPI package writes OpenVDB here, see
:mod:`warpanim.io.usd_volume`): ``/World/Smoke`` a ``UsdVol.Volume`` holding
the dense density and temperature grids, ``/World/SmokeSurface`` the
``iso`` isosurface of the density (marching cubes), ``/World/SmokePoints`` a
point set at the cells denser than ``iso / 2`` (Blender imports both), and the
sphere as a static mesh.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

from warpanim.scene import Scene, SceneConfig
from warpanim.sim.eulerian_forces import Buoyancy, SmokeSource, grid_fluid
from warpanim.sim.eulerian_solver import GridSolver
from warpanim.sim.surface import MarchingCubes


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    fps: float = 24.0
    substeps: int = 2
    n: int = 40
    size: float = 1.0  # m, the box's width
    buoyancy: float = 3.0
    weight: float = 0.1
    viscosity: float = 1e-4
    obstacle_slip: str = "free-slip"
    iso: float = 0.2
    tol: float = 1e-4


class Smoke(Scene):
    name = "smoke"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        n = cfg.n
        dx = cfg.size / n
        c = (np.stack(np.meshgrid(np.arange(n), np.arange(2 * n), np.arange(n), indexing="ij"), -1) + 0.5) * dx
        self.sphere = (np.array([0.5, 0.9, 0.5]) * cfg.size, 0.18 * cfg.size)
        solid = (np.linalg.norm(c - self.sphere[0], axis=-1) < self.sphere[1]).astype(np.int32)
        self.system = grid_fluid(
            (n, 2 * n, n),
            dx,
            solver=GridSolver(viscosity=cfg.viscosity, tol=cfg.tol),
            boundary={"+y": "open"},
            obstacle_slip=cfg.obstacle_slip,
            solid=solid,
            device=cfg.device,
        )
        self.system.add_source(
            SmokeSource(
                (0.5 * cfg.size, 0.12 * cfg.size, 0.5 * cfg.size),
                0.09 * cfg.size,
                density=1.0,
                temperature=1.0,
                velocity=(0.0, 0.6, 0.0),
            )
        )
        self.system.add_force(Buoyancy(alpha=cfg.weight, beta=cfg.buoyancy))
        self.mc = MarchingCubes((n, 2 * n, n), dx, (0.5 * dx,) * 3, device=cfg.device)
        self.centres = c.reshape(-1, 3)

    def define(self, cache) -> None:
        from warpanim.io.usd_volume import VolumeTrack

        m = self.system.model
        self.volume = VolumeTrack(
            cache.stage, "/World/Smoke", m.shape, m.dx, m.origin, fields=("density", "temperature")
        )
        ball = trimesh.creation.icosphere(subdivisions=3, radius=self.sphere[1])
        pts = ball.vertices + self.sphere[0]
        cache.static_mesh(
            "/World/Sphere", pts, np.full(len(ball.faces), 3), ball.faces.reshape(-1), color=(0.6, 0.6, 0.65)
        )
        self.surface = cache.dynamic_mesh("/World/SmokeSurface")
        self.points = cache.points("/World/SmokePoints")

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.cfg.substeps)

    def write(self, cache, frame: int) -> None:
        s = self.system.state
        rho = s.density.numpy()
        self.volume.write(frame, density=rho, temperature=s.temperature.numpy())
        p, nrm, tri = self.mc.extract_device(s.density, self.cfg.iso)
        self.surface.write(frame, p.numpy(), tri.numpy(), -nrm.numpy())
        keep = rho.reshape(-1) > 0.5 * self.cfg.iso
        self.points.write(frame, self.centres[keep], widths=self.system.model.dx)


def build(cfg: Config) -> Smoke:
    return Smoke(cfg)
