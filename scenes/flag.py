"""A flag on a swaying pole in gusting wind.

A 1.5 m x 1 m cloth grid whose pole-side column follows the pole top's
sway (moving pins), under gravity, aerodynamic triangles in gusting wind
(smooth noise in time) and the ground. Written as a Mesh with time-sampled
points and normals and grid texcoords.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.cloth.cloth import cloth_normals, stable_substeps


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 192
    substeps: int = 0  # 0: from the stability limit
    nx: int = 36  # cloth vertices along the flag
    ny: int = 24  # cloth vertices up the pole
    wind: float = 6.0  # mean wind along +x, m/s
    gust: float = 3.0  # gust amplitude along x, m/s
    sway: float = 0.05  # sway of the pole top along z, m


POLE_X, POLE_TOP = -0.8, 3.0


class Flag(Scene):
    name = "flag"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        mesh = wa.ClothMesh.grid_mesh(
            cfg.nx, cfg.ny, size=(1.5, 1.0), center=(POLE_X + 0.75, POLE_TOP - 0.5, 0.0), axes="xy"
        )
        self.mesh = mesh
        self.pole_side = np.flatnonzero(np.isclose(mesh.points[:, 0], POLE_X))
        self.system, self.springs = wa.make_cloth(
            mesh, density=0.15, ks=(600.0, 150.0, 8.0), kd=(0.02, 0.01, 0.002), pinned=self.pole_side, device=cfg.device
        )
        self.system.add_force(wa.Gravity())
        self.system.add_force(
            wa.AeroTriangles(
                mesh.triangles,
                cd=1.2,
                wind=wa.GustWind(base=(cfg.wind, 0, 0.5), amplitude=(cfg.gust, 0.5, 1.5), frequency=0.6, seed=cfg.seed),
            )
        )
        self.system.add_constraint(wa.Ground(restitution=0.0, friction=0.5))
        self.substeps = cfg.substeps or stable_substeps(
            self.system, self.springs, self.frame_dt, budget=cfg.max_substeps
        )
        wa.check_step(self.system, self.springs, self.frame_dt / self.substeps)
        self.pins = wa.PinTargets(self.system, self.pole_side)
        self.rest = mesh.points[self.pole_side]

    def pole_offset(self, t: float) -> np.ndarray:
        """The pole top's sway (m): the pole tilts about its base."""
        a = self.cfg.sway * math.sin(2 * math.pi * 0.35 * t)
        return np.array([0.0, 0.0, a])

    def _targets(self, t):
        h = (self.rest[:, 1] / POLE_TOP)[:, None]  # points higher up the pole sway more
        return self.rest + h * self.pole_offset(t)[None]

    def define(self, cache) -> None:
        self.track = cache.mesh("/World/Flag", self.mesh, color=(0.8, 0.15, 0.12), double_sided=True)
        r = 0.025
        box = np.array([[x, y, z] for y in (0, POLE_TOP + 0.05) for x in (POLE_X - r, POLE_X + r) for z in (-r, r)]) - [
            0.0,
            0.0,
            0.0,
        ]
        faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
        self.pole = cache.mesh("/World/Pole", [4] * 6, np.array(faces).reshape(-1))
        self.pole_box = box
        s = 3.0
        cache.static_mesh(
            "/World/Ground",
            [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)],
            [4],
            [0, 3, 2, 1],
            color=(0.28, 0.32, 0.27),
        )

    def advance(self, frame: int) -> None:
        t0 = (frame - 1) * self.frame_dt
        self.pins.set(self._targets(t0), self._targets(t0 + self.frame_dt), self.frame_dt)
        self.system.advance(self.frame_dt, self.substeps)

    def write(self, cache, frame: int) -> None:
        x = self.system.positions()
        self.track.write(frame, x, cloth_normals(x, self.mesh.triangles))
        t = frame * self.frame_dt
        box = self.pole_box + (self.pole_box[:, 1:2] / POLE_TOP) * self.pole_offset(t)[None]
        self.pole.write(frame, box)


def build(cfg: Config) -> Flag:
    return Flag(cfg)
