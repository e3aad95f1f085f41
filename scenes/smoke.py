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
sphere as a static mesh. With ``flag`` a horizontal 0.2 m x 0.15 m cloth held along
one edge in the rising plume below the sphere, blown by the grid's air (:class:`~warpanim.sim.coupling.grid_wind.GridWind`
through aerodynamic triangles; one-way coupling), written as ``/World/Flag``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

import warpanim as wa
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.cloth.cloth import cloth_normals, stable_substeps
from warpanim.sim.coupling.grid_wind import GridWind
from warpanim.sim.geometry.surface import MarchingCubes
from warpanim.sim.grid.forces import Buoyancy, SmokeSource
from warpanim.sim.grid.solver import GridSolver
from warpanim.sim.grid.system import make_grid_fluid


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    fps: float = 24.0
    substeps: int = 2
    n: int = 40  # cells per side
    size: float = 1.0  # m, the box's width
    buoyancy: float = 3.0  # beta, m/s^2 per unit temperature
    weight: float = 0.1  # alpha, m/s^2 per unit density
    viscosity: float = 1e-4  # kinematic viscosity
    obstacle_slip: str = "free-slip"  # free-slip or no-slip at the sphere
    iso: float = 0.2  # density of the isosurface mesh
    tol: float = 1e-4  # pressure solve's relative residual
    flag: bool = False  # a small cloth flag hanging in the plume's draft, blown by the grid's air


class Smoke(Scene):
    name = "smoke"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        n = cfg.n
        dx = cfg.size / n
        c = (np.stack(np.meshgrid(np.arange(n), np.arange(2 * n), np.arange(n), indexing="ij"), -1) + 0.5) * dx
        self.sphere = (np.array([0.5, 0.9, 0.5]) * cfg.size, 0.18 * cfg.size)
        solid = (np.linalg.norm(c - self.sphere[0], axis=-1) < self.sphere[1]).astype(np.int32)
        self.system = make_grid_fluid(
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
        self.mc = MarchingCubes((0.5 * dx,) * 3, dx, (n, 2 * n, n), device=cfg.device)
        self.centres = c.reshape(-1, 3)
        self.cloth = None
        if cfg.flag:
            s = cfg.size
            # hung from its top edge beside the sphere, facing the plume that spreads under it
            mesh = wa.ClothMesh.grid_mesh(
                8, 12, size=(0.2 * s, 0.15 * s), center=(0.3 * s, 0.62 * s, 0.5 * s), axes="yz"
            )
            top = np.flatnonzero(np.isclose(mesh.points[:, 1], mesh.points[:, 1].max()))
            self.cloth, springs = wa.make_cloth(
                mesh, density=0.05, ks=(300.0, 80.0, 4.0), kd=(0.02, 0.01, 0.002), pinned=top, device=cfg.device
            )
            self.cloth.add_force(wa.Gravity())
            self.cloth.add_force(wa.AeroTriangles(mesh.triangles, cd=1.2, wind=GridWind(self.system)))
            self.cloth_substeps = stable_substeps(self.cloth, springs, self.frame_dt)
            self.flag_mesh = mesh

    def define(self, cache) -> None:
        m = self.system.model
        self.volume = cache.volume("/World/Smoke", m.shape, m.dx, m.origin, fields=("density", "temperature"))
        ball = trimesh.creation.icosphere(subdivisions=3, radius=self.sphere[1])
        pts = ball.vertices + self.sphere[0]
        cache.static_mesh(
            "/World/Sphere", pts, np.full(len(ball.faces), 3), ball.faces.reshape(-1), color=(0.6, 0.6, 0.65)
        )
        self.surface = cache.dynamic_mesh("/World/SmokeSurface")
        self.points = cache.points("/World/SmokePoints")
        if self.cloth is not None:
            self.flag = cache.mesh("/World/Flag", self.flag_mesh, color=(0.8, 0.15, 0.12), double_sided=True)

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.cfg.substeps)
        if self.cloth is not None:  # the air of this frame blows the flag through the next
            self.cloth.advance(self.frame_dt, self.cloth_substeps)

    def write(self, cache, frame: int) -> None:
        s = self.system.state
        rho = s.density.numpy()
        self.volume.write(frame, density=rho, temperature=s.temperature.numpy())
        p, nrm, tri = self.mc.extract_device(s.density, self.cfg.iso)
        self.surface.write(frame, p.numpy(), tri.numpy(), -nrm.numpy())
        keep = rho.reshape(-1) > 0.5 * self.cfg.iso
        self.points.write(frame, self.centres[keep], widths=self.system.model.dx)
        if self.cloth is not None:
            x = self.cloth.positions()
            self.flag.write(frame, x, cloth_normals(x, self.flag_mesh.triangles))


def build(cfg: Config) -> Smoke:
    return Smoke(cfg)
