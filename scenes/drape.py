"""A cloth dropped onto a sphere and the ground.

A 2 m square cloth grid falls from 1.6 m onto a 0.5 m sphere and drapes
over it onto the ground, with friction on both. ``collider=mesh`` uses the
sphere's triangle mesh through ``wp.Mesh`` queries instead of the analytic
sphere; ``self_collision=true`` adds HashGrid repulsion.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.cloth.cloth import cloth_normals, stable_substeps


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 120
    substeps: int = 0  # 0: from the stability limit
    n: int = 40  # cloth vertices per side
    collider: str = "sphere"  # sphere or mesh (the same ball as a triangle mesh)
    self_collision: bool = False  # cloth-cloth repulsion (slower)
    integrator: str = "symplectic"  # or "implicit": Baraff-Witkin steps, 4 a frame by default;
    # "auto": symplectic unless its stable substeps would exceed max_substeps, then implicit
    stiffness: float = 800.0  # structural k_s N/m (shear and bend scale with it)


CENTER, RADIUS = (0.0, 0.55, 0.0), 0.5


class Drape(Scene):
    name = "drape"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        self.mesh = wa.ClothMesh.grid_mesh(cfg.n, cfg.n, size=(2.0, 2.0), center=(0.0, 1.6, 0.0), axes="xz")
        if cfg.integrator not in ("symplectic", "implicit", "auto"):
            raise ConfigError(f"--set integrator={cfg.integrator}: expected symplectic, implicit or auto")
        k = cfg.stiffness
        integrator = "symplectic" if cfg.integrator == "auto" else cfg.integrator
        self.system, self.springs = wa.make_cloth(
            self.mesh,
            density=0.2,
            ks=(k, k / 4, k / 160),
            kd=(0.02, 0.01, 0.001),
            radius=0.01,
            integrator=integrator,
            device=cfg.device,
        )
        if cfg.integrator == "auto" and not cfg.substeps:  # implicit when explicit steps would exceed the budget
            if stable_substeps(self.system, self.springs, self.frame_dt) > cfg.max_substeps:
                integrator = "implicit"
                self.system.set_solver(wa.ImplicitEuler(self.springs))
        self.integrator = integrator
        self.system.add_force(wa.Gravity())
        self.system.add_force(wa.AeroTriangles(self.mesh.triangles, cd=1.0))  # still air: drag slows the fall
        self.ball = trimesh.creation.icosphere(subdivisions=3, radius=RADIUS)
        self.ball.apply_translation(CENTER)
        if cfg.collider == "sphere":
            self.system.add_constraint(wa.Sphere(CENTER, RADIUS, friction=0.4))
        elif cfg.collider == "mesh":
            self.system.add_constraint(
                wa.MeshCollider(self.ball.vertices, self.ball.faces, thickness=0.005, friction=0.4)
            )
        else:
            raise ConfigError(f"--set collider={cfg.collider}: expected sphere or mesh")
        if cfg.self_collision:
            self.system.add_force(wa.SelfCollision(thickness=0.03, stiffness=50.0, damping=0.01))
        self.system.add_constraint(wa.Ground(restitution=0.0, friction=0.6))
        if integrator == "implicit":
            self.substeps = cfg.substeps or 4
        else:
            self.substeps = cfg.substeps or stable_substeps(
                self.system, self.springs, self.frame_dt, budget=cfg.max_substeps
            )
            wa.check_step(self.system, self.springs, self.frame_dt / self.substeps)

    def define(self, cache) -> None:
        self.track = cache.mesh("/World/Cloth", self.mesh, color=(0.2, 0.45, 0.8), double_sided=True)
        cache.static_mesh(
            "/World/Ball",
            self.ball.vertices * 0.985 + np.array(CENTER) * 0.015,
            [3] * len(self.ball.faces),
            self.ball.faces.reshape(-1),
            color=(0.85, 0.75, 0.55),
        )
        s = 2.5
        cache.static_mesh(
            "/World/Ground", [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)], [4], [0, 3, 2, 1], color=(0.3, 0.3, 0.33)
        )

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.substeps)

    def write(self, cache, frame: int) -> None:
        x = self.system.positions()
        self.track.write(frame, x, cloth_normals(x, self.mesh.triangles))


def build(cfg: Config) -> Drape:
    return Drape(cfg)
