"""A crowd of runners, each with its own cloth cape: the batch scene for ``warpanim sweep``.

Character ``i`` (a global index: ``first .. first + count - 1``) runs on its
own circle (radius, speed, direction and phase drawn for that index from
``seed``, whichever batch it is in) around its cell of a grid ``columns``
wide and ``spacing`` m apart (by global index, so batches tile one crowd). Its cape, an ``nx`` x ``ny`` cloth grid of 0.5 m x 0.9 m,
hangs from its shoulders: the top row is pinned to the shoulder line, which
follows the body's position and heading (moving pins), under gravity,
aerodynamic drag in still air (the running trails the cape) and the ground.
Every cape in the job is one particle system (one kernel launch per force per
substep, whatever the count). Capes do not collide with their bodies.

One job holds ``count`` characters, so a crowd of 2,000 is 20 jobs::

    warpanim sweep capes --param first=0:1900:20 --set count=100 --out out/capes

Written as two Meshes: ``/World/Capes`` (every cape, time-sampled points and
normals) and ``/World/Bodies`` (a box per runner, time-sampled points).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.cloth.cloth import cloth_normals, stable_substeps

CAPE_W, CAPE_H = 0.5, 0.9  # m
SHOULDER_Y, BACK_Z = 1.45, -0.14  # m, in the body frame (x right, y up, z forward)
BODY = (0.44, 1.5, 0.24)  # box size (m)


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    substeps: int = 0  # 0: from the stability limit
    count: int = dataclasses.field(default=8, metadata={"min": 1, "max": 100_000})
    first: int = dataclasses.field(default=0, metadata={"min": 0})
    nx: int = dataclasses.field(default=6, metadata={"min": 2, "max": 64})
    ny: int = dataclasses.field(default=9, metadata={"min": 2, "max": 64})
    spacing: float = dataclasses.field(default=4.0, metadata={"min": 0.5})
    columns: int = dataclasses.field(default=10, metadata={"min": 1})  # characters per row of the layout
    speed: float = dataclasses.field(default=3.0, metadata={"min": 0.0, "max": 12.0})  # mean running speed, m/s


def _box(size):
    """A box's 8 corners (x, y from 0 up, z) and 6 quads, in the body frame."""
    sx, sy, sz = size
    c = np.array([[x, y, z] for y in (0.0, sy) for x in (-sx / 2, sx / 2) for z in (-sz / 2, sz / 2)])
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    return c, np.array(faces)


class Capes(Scene):
    name = "capes"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        n = cfg.count
        ids = np.arange(cfg.first, cfg.first + n)
        # per-character draws, the same for an index whichever batch holds it
        draw = np.random.default_rng(cfg.seed).uniform(size=(cfg.first + n, 4))[cfg.first :]
        self.center = np.stack([(ids % cfg.columns) * cfg.spacing, np.zeros(n), (ids // cfg.columns) * cfg.spacing], 1)
        self.radius = 0.25 * cfg.spacing * (0.6 + 0.4 * draw[:, 0])  # m
        speed = cfg.speed * (0.7 + 0.6 * draw[:, 1])
        self.omega = np.where(draw[:, 2] < 0.5, -1.0, 1.0) * speed / self.radius  # rad/s
        self.phase = 2 * math.pi * draw[:, 3]
        grid = wa.ClothMesh.grid_mesh(cfg.nx, cfg.ny, size=(CAPE_W, CAPE_H), center=(0, 0, 0), axes="xy")
        local = grid.points + [0.0, SHOULDER_Y - CAPE_H / 2, BACK_Z]  # hangs from the shoulders, in the body frame
        top = np.flatnonzero(np.isclose(grid.points[:, 1], CAPE_H / 2))
        v = len(local)
        self.cape_local = local
        self.top_local = local[top]
        x0 = self._to_world(np.broadcast_to(local, (n, v, 3)), 0.0).reshape(-1, 3)
        tris = (grid.triangles[None] + v * np.arange(n)[:, None, None]).reshape(-1, 3)
        uv = np.tile(grid.texcoords, (n, 1)) if grid.texcoords is not None else None
        self.mesh = wa.ClothMesh(x0, tris, uv)
        self.pinned = (top[None] + v * np.arange(n)[:, None]).reshape(-1)
        self.system, self.springs = wa.make_cloth(
            self.mesh,
            density=0.2,
            ks=(400.0, 100.0, 4.0),
            kd=(0.02, 0.01, 0.002),
            pinned=self.pinned,
            device=cfg.device,
        )
        self.system.add_force(wa.Gravity())
        self.system.add_force(wa.AeroTriangles(tris, cd=1.2))
        self.system.add_constraint(wa.Ground(restitution=0.0, friction=0.5))
        self.substeps = cfg.substeps or stable_substeps(
            self.system, self.springs, self.frame_dt, budget=cfg.max_substeps
        )
        wa.check_step(self.system, self.springs, self.frame_dt / self.substeps)
        self.pins = wa.PinTargets(self.system, self.pinned)
        self.box, self.box_faces = _box(BODY)

    def frames_at(self, t: float):
        """Each runner's position ``[N, 3]`` and unit axes right, forward ``[N, 3]`` at time ``t`` (s)."""
        th = self.phase + self.omega * t
        pos = self.center + self.radius[:, None] * np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], 1)
        fwd = np.sign(self.omega)[:, None] * np.stack([-np.sin(th), np.zeros_like(th), np.cos(th)], 1)
        right = np.cross(fwd, [0.0, 1.0, 0.0])
        return pos, right, fwd

    def _to_world(self, local, t: float) -> np.ndarray:
        """Body-frame points ``[N, K, 3]`` -> world ``[N, K, 3]`` at time ``t``."""
        pos, right, fwd = self.frames_at(t)
        return (
            pos[:, None]
            + local[..., 0:1] * right[:, None]
            + local[..., 1:2] * np.array([0.0, 1.0, 0.0])
            + local[..., 2:3] * fwd[:, None]
        )

    def shoulder_targets(self, t: float) -> np.ndarray:
        """Where the pinned top rows are at time ``t``: ``[N * nx, 3]`` m."""
        n = self.cfg.count
        return self._to_world(np.broadcast_to(self.top_local, (n, *self.top_local.shape)), t).reshape(-1, 3)

    def define(self, cache) -> None:
        n = self.cfg.count
        self.track = cache.mesh("/World/Capes", self.mesh, color=(0.55, 0.1, 0.5), double_sided=True)
        faces = (self.box_faces[None] + 8 * np.arange(n)[:, None, None]).reshape(-1)
        self.bodies = cache.mesh("/World/Bodies", [4] * (6 * n), faces, color=(0.75, 0.7, 0.6))
        lo = self.center.min(0) - self.cfg.spacing / 2
        hi = self.center.max(0) + self.cfg.spacing / 2
        cache.static_mesh(
            "/World/Ground",
            [(lo[0], 0, lo[2]), (hi[0], 0, lo[2]), (hi[0], 0, hi[2]), (lo[0], 0, hi[2])],
            [4],
            [0, 3, 2, 1],
            color=(0.28, 0.32, 0.27),
        )

    def advance(self, frame: int) -> None:
        t0 = (frame - 1) * self.frame_dt
        self.pins.set(self.shoulder_targets(t0), self.shoulder_targets(t0 + self.frame_dt), self.frame_dt)
        self.system.advance(self.frame_dt, self.substeps)

    def write(self, cache, frame: int) -> None:
        x = self.system.positions()
        self.track.write(frame, x, cloth_normals(x, self.mesh.triangles))
        n = self.cfg.count
        self.bodies.write(
            frame, self._to_world(np.broadcast_to(self.box, (n, 8, 3)), frame * self.frame_dt).reshape(-1, 3)
        )


def build(cfg: Config) -> Capes:
    return Capes(cfg)
