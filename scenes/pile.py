"""Hundreds of mixed boxes, spheres and capsules poured onto the ground y = 0, with a
cloth draped over the pile at the end.

The bodies start in a tall column above the origin (the higher ones land later,
a pour) and collide through :class:`~warpanim.sim.rigid.contact.ContactSolver` (hash
grid broad phase, sequential impulses), with rolling resistance (``rolling``, m) so
spheres and capsules stop rolling, and sleeping islands (``sleep``) so the settled
pile rests exactly. Every body's pose is written each frame
under ``/World/Pile``: one ``Xform`` per body (time-sampled translate and
orient, its shape as a child mesh), or with ``writer=instancer`` one
``UsdGeomPointInstancer`` (``positions`` and ``orientations``).

At ``cloth_frame`` a square cloth drops onto the pile and collides with every
body's shape where it is each frame (:class:`~warpanim.sim.particles.colliders.BodyCollider`)
and with the ground. One-way: the bodies feel no reaction (the cloth weighs
about 2 kg against a pile of ~300); ``cloth=false`` leaves it out. The cloth's
points are sampled from ``cloth_frame`` on, so before it USD holds that first
sample (the flat sheet waiting above the pile).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.cloth.cloth import cloth_normals, stable_substeps
from warpanim.sim.coupling.body_colliders import BodyCollider
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyDrag, BodyGravity


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 240  # 8 s at 30 fps
    fps: float = 30.0
    substeps: int = 6  # rigid steps a frame (dt = 1/180 s)
    bodies: int = 300  # a third each boxes, spheres, capsules
    column: float = 1.0  # spawn column radius (m)
    height: float = 8.0  # top of the spawn column (m)
    iterations: int = 10
    rolling: float = 0.01  # rolling-resistance length (m): spheres and capsules stop rolling
    sleep: bool = True  # islands at rest sleep (no integration, no solve) until touched
    writer: str = "xforms"  # one Xform per body, or "instancer" (one PointInstancer)
    cloth: bool = True
    cloth_frame: int = 170  # the cloth drops from here on
    cloth_n: int = 32  # cloth grid vertices per side
    cloth_size: float = 3.0  # m


class Pile(Scene):
    name = "pile"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        if cfg.bodies < 1:
            raise ConfigError(f"pile: bodies must be >= 1, got {cfg.bodies}")
        if cfg.substeps < 1:
            raise ConfigError(f"pile: substeps must be >= 1, got {cfg.substeps}")
        if cfg.writer not in ("instancer", "xforms"):
            raise ConfigError(f"pile: writer must be instancer or xforms, got {cfg.writer!r}")
        rng = np.random.default_rng(cfg.seed)
        b = RigidBodyBuilder()
        n = cfg.bodies
        ys = np.linspace(0.4, cfg.height, n)
        for k in range(n):
            r, t = cfg.column * np.sqrt(rng.random()), 2 * np.pi * rng.random()
            x = (r * np.cos(t), ys[k] + rng.uniform(-0.1, 0.1), r * np.sin(t))
            q = rng.normal(size=4)
            kw = dict(x=x, q=q, v=(0.0, -2.0, 0.0), friction=0.6, name=f"body{k}")
            kind = k % 3
            if kind == 0:
                b.add_box(rng.uniform(0.06, 0.16, 3), density=600.0, **kw)
            elif kind == 1:
                b.add_sphere(rng.uniform(0.06, 0.14), density=800.0, restitution=0.3, **kw)
            else:
                b.add_capsule(rng.uniform(0.04, 0.08), rng.uniform(0.06, 0.16), density=700.0, **kw)
        self.system = b.build(device=cfg.device)
        self.system.add_force(BodyGravity())
        self.system.add_force(BodyDrag(cd=0.0, angular=0.02))  # rolling bodies come to rest
        self.contacts = ContactSolver(
            iterations=cfg.iterations, plane_friction=0.6, rolling_resistance=cfg.rolling, sleep=cfg.sleep
        )
        self.system.add_constraint(self.contacts)
        self.cloth = None
        if cfg.cloth:
            self.cloth_mesh = self._grid(2.5)

    def _grid(self, y: float):
        c = self.cfg
        return wa.ClothMesh.grid_mesh(c.cloth_n, c.cloth_n, size=(c.cloth_size,) * 2, center=(0.0, y, 0.0), axes="xz")

    # -- the cloth ---------------------------------------------------------------------
    def _start_cloth(self) -> None:
        cfg = self.cfg
        top = float(self.system.positions()[:, 1].max())
        self.cloth_mesh = self._grid(top + 0.6)
        self.cloth, springs = wa.make_cloth(
            self.cloth_mesh, density=0.25, ks=(600.0, 150.0, 4.0), kd=(0.02, 0.01, 0.001), radius=0.01,
            device=cfg.device,
        )  # fmt: skip
        self.cloth.add_force(wa.Gravity())
        self.cloth.add_force(wa.AeroTriangles(self.cloth_mesh.triangles, cd=1.0))
        self.cloth.add_constraint(BodyCollider(self.system, thickness=0.01, friction=0.5))
        self.cloth.add_constraint(wa.Ground(restitution=0.0, friction=0.6))
        self.cloth_substeps = stable_substeps(self.cloth, springs, self.frame_dt)

    # -- scene protocol -------------------------------------------------------------------
    def define(self, cache) -> None:
        m = self.system.model
        colors = [(0.8, 0.45, 0.2), (0.25, 0.55, 0.8), (0.5, 0.7, 0.3), (0.8, 0.75, 0.3)]
        if self.cfg.writer == "instancer":
            self.track = cache.body_instancer("/World/Pile", self.system, colors=colors)
        else:
            self.track = cache.bodies("/World/Pile", self.system, colors=[colors[i % 3] for i in range(m.body_count)])
        s = 20.0
        cache.static_mesh(
            "/World/Ground", [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)], [4], [0, 3, 2, 1], color=(0.3, 0.3, 0.33)
        )
        if self.cfg.cloth:
            self.cloth_track = cache.mesh("/World/Cloth", self.cloth_mesh, color=(0.7, 0.2, 0.25), double_sided=True)

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.cfg.substeps)
        if self.cfg.cloth and frame >= self.cfg.cloth_frame:
            if self.cloth is None:
                self._start_cloth()
            self.cloth.advance(self.frame_dt, self.cloth_substeps)

    def write(self, cache, frame: int) -> None:
        self.track.write(frame, self.system.positions(), self.system.orientations())
        if self.cloth is not None:
            x = self.cloth.positions()
            self.cloth_track.write(frame, x, cloth_normals(x, self.cloth_mesh.triangles))


def build(cfg: Config) -> Pile:
    return Pile(cfg)
