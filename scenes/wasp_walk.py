"""The wasp walking in a cape: the course's walk cycle on the skinned wasp, beside the fountain.

``wasp_walk.anim`` plays through a :class:`~warpanim.anim.player.Player`
(its root translation is ``cycle_offset``, so the wasp walks on), and the
pose drives FK and skinning. The character is written as UsdSkel plus a
baked mesh; the fountain (``fountain=false`` to leave it out) sprays beside
the path. The cape (``cape=false`` to leave it out) is cloth whose top edge is
pinned to the root joint (targets from FK each frame, moving pins) and which
drapes over a moving sphere around the abdomen. Needs the CSE169 course files (``data_dir`` or ``WARPANIM_CSE169_DATA``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.io.course_data import course_data_dir
from warpanim.scene import Scene, SceneConfig

from . import fountain as fountain_scene


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 192
    data_dir: str | None = None  # folder of the course files (default WARPANIM_CSE169_DATA)
    speed: float = 1.0  # playback speed of the walk cycle
    fountain: bool = True  # the fountain beside the path
    cape: bool = True  # a cloth cape pinned to the wasp


class WaspWalk(Scene):
    name = "wasp_walk"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = course_data_dir(cfg.data_dir)
        self.skel = wa.read_skel(d / "wasp.skel", device=cfg.device)
        self.skin = wa.read_skin(d / "wasp.skin", self.skel)
        self.clip = wa.read_anim(d / "wasp_walk.anim", device=cfg.device)
        self.player = wa.Player(self.clip, count=1, loop="extrapolate")
        self.player.set_speed(cfg.speed)
        self.player.play()
        self.fountain = None
        if cfg.fountain:
            fc = fountain_scene.Config(
                device=cfg.device, fps=cfg.fps, substeps=cfg.substeps, rate=1500.0, speed=6.0, gust=0.0
            )
            self.fountain = fountain_scene.Fountain(fc)
        low = self._lowest_point()
        self.ground = low
        self.placement = _place(-2.0, 0.0, 0.6, yaw=-math.pi / 2)
        self.rig = wa.Rig(self.skel, self.skin)
        self.cape = self._make_cape() if cfg.cape else None

    # -- the cape: cloth pinned to the root joint, colliding with the abdomen -------------
    CAPE_TOP = np.array([[x, 0.32, -0.05] for x in np.linspace(-0.32, 0.32, 14)])  # on the thorax, root joint frame
    # the abdomen as a capsule in the root joint's frame (fitted to its skinned vertices at the walk's start)
    ABDOMEN = (
        np.array([-0.054, -0.261, 1.018]) - 0.62 * np.array([-0.078, -0.457, 0.886]),
        np.array([-0.054, -0.261, 1.018]) + 0.62 * np.array([-0.078, -0.457, 0.886]),
        0.42,
    )

    def _joint_world(self, t: float, joint: str) -> np.ndarray:
        w = self.skel.fk(self.clip.evaluate([t * self.cfg.speed]))[0][self.skel.joint_names.index(joint)]
        return self.placement @ w.astype(np.float64)

    def _cape_targets(self, t: float) -> np.ndarray:
        w = self._joint_world(t, "root")
        return self.CAPE_TOP @ w[:3, :3].T + w[:3, 3]

    def _abdomen(self, t: float):
        w = self._joint_world(t, "root")
        a, b, _ = self.ABDOMEN
        return a @ w[:3, :3].T + w[:3, 3], b @ w[:3, :3].T + w[:3, 3]

    def _make_cape(self):
        nx, ny = len(self.CAPE_TOP), 22
        top = self._cape_targets(0.0)
        w = self._joint_world(0.0, "root")
        back = w[:3, :3] @ np.array([0.0, 0.32, 1.0])  # back along the body, lifted clear of the abdomen
        back /= np.linalg.norm(back)
        rows = [top + (j / (ny - 1)) * 1.3 * back for j in range(ny)]
        points = np.concatenate(rows)
        mesh = wa.ClothMesh.grid_mesh(nx, ny)
        mesh = wa.ClothMesh(points, mesh.triangles, mesh.texcoords, grid=(nx, ny))
        system, springs = wa.make_cloth(
            mesh,
            density=0.25,
            ks=(300.0, 80.0, 2.0),
            kd=(0.01, 0.005, 0.0005),
            pinned=np.arange(nx),
            radius=0.01,
            device=self.cfg.device,
        )
        system.add_force(wa.Gravity())
        system.add_force(wa.AeroTriangles(mesh.triangles, cd=1.2))
        a, b = self._abdomen(0.0)
        self.abdomen = system.add_constraint(wa.Capsule(a, b, self.ABDOMEN[2], friction=0.3))
        system.add_constraint(wa.Ground(height=self.ground, friction=0.5))
        self.cape_pins = wa.PinTargets(system, np.arange(nx))
        self.cape_sub = wa.sim.cloth.cloth.stable_substeps(system, springs, self.frame_dt)
        self.cape_mesh = mesh
        return system

    def _lowest_point(self) -> float:
        t = np.linspace(0, 4, 25)
        p, _ = self.skin.deform(self.skel.fk(self.clip.evaluate(t)))
        return float(p[..., 1].min())

    def define(self, cache) -> None:
        s, y = 6.0, self.ground
        cache.static_mesh(
            "/World/Ground",
            [(-s, y, -s), (s, y, -s), (s, y, s), (-s, y, s)],
            [4],
            [0, 3, 2, 1],
            color=(0.2, 0.21, 0.24),
        )
        # turned to walk along +x, across the default camera's view
        self.track = cache.skel("/World/Wasp", self.skel, self.skin, baked=True, xform=self.placement)
        if self.cape is not None:
            self.cape_track = cache.mesh("/World/Cape", self.cape_mesh, color=(0.75, 0.1, 0.15), double_sided=True)
        if self.fountain is not None:
            self.fountain_track = cache.points("/World/Fountain")
            self._fountain_offset = np.array([0.4, y, -1.4])

    def advance(self, frame: int) -> None:
        self.player.update(self.frame_dt)
        if self.cape is not None:
            t0 = (frame - 1) * self.frame_dt
            t1 = t0 + self.frame_dt
            self.cape_pins.set(self._cape_targets(t0), self._cape_targets(t1), self.frame_dt)
            (a0, b0), (a1, b1) = self._abdomen(t0), self._abdomen(t1)
            self.abdomen.move(a0, b0, (a1 - a0) / self.frame_dt, (b1 - b0) / self.frame_dt)
            self.cape.advance(self.frame_dt, self.cape_sub)
        if self.fountain is not None:
            self.fountain.advance(frame)

    def write(self, cache, frame: int) -> None:
        # device pose -> FK, skin -> one copy of the joint samples and baked points
        self.track.write_rig(frame, self.rig.evaluate_device(self.player.pose()))
        if self.cape is not None:
            from warpanim.sim.cloth.cloth import cloth_normals

            x = self.cape.positions()
            self.cape_track.write(frame, x, cloth_normals(x, self.cape_mesh.triangles))
        if self.fountain is not None:
            sysm = self.fountain.system
            alive = sysm.alive_mask()
            self.fountain_track.write(
                frame,
                sysm.positions()[alive] + self._fountain_offset,
                sysm.velocities()[alive],
                widths=2 * self.fountain.cfg.radius,
                ids=sysm.ids()[alive],
            )


def _place(x, y, z, yaw=0.0):
    m = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = (x, y, z)
    return m


def build(cfg: Config) -> WaspWalk:
    return WaspWalk(cfg)
