"""The showcase (``scripts/demo``): the built-in hexapod in a cape, walking over hills around the fountain.

The hexapod (:func:`~warpanim.rig.creatures.hexapod`, scaled by ``scale``)
follows a loop around the fountain, speeding up so that its gait changes by
speed, wave to ripple to tripod (blended); its feet are planted by the gait
and its legs posed by two-bone IK. The cape is cloth pinned along the top of
the thorax (moving pins from FK each frame) that drapes over capsules around
the thorax and the abdomen. The fountain sprays on a flat patch in the middle
of the rolling ground. When the course files are found (``data_dir`` or
``WARPANIM_CSE169_DATA``) the course wasp walks an inner loop with the tripod
gait too. The file asks ``warpanim render`` for the showcase look (sky,
checkered ground, shadows, a camera following the hexapod).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.errors import WarpanimError
from warpanim.gait.terrain import Heightfield
from warpanim.gait.walker import creature_walker, wasp_walker
from warpanim.io.course_data import course_data_dir
from warpanim.rig.creatures import creature
from warpanim.scene import Scene, SceneConfig

from . import fountain as fountain_scene
from .gaits import loop


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 192
    fps: float = 24.0
    scale: float = 1.4  # size relative to the built-in hexapod
    radius: float = 3.0  # radius of the walking loop, m
    amplitude: float = 0.14  # height of the hills, m
    fountain: bool = True  # the fountain in the middle
    cape: bool = True  # a cloth cape on the hexapod
    wasp: bool = True  # the course's wasp walking too (needs the course files)
    data_dir: str | None = None  # folder of the course files (default WARPANIM_CSE169_DATA)


def showcase_terrain(size=60.0, cell=0.2, amplitude=0.14, flat=1.6, seed=2, device=None) -> Heightfield:
    """Rolling hills, flattened (smoothly) to height 0 within ``flat`` m of the origin."""
    h = Heightfield.hills(size=size, cell=cell, amplitude=amplitude, wavelength=3.5, seed=seed, device=device)
    n = h.heights.shape[0]
    x = -size / 2 + cell * np.arange(n)
    r = np.hypot(*np.meshgrid(x, x))
    w = np.clip((r - flat) / 1.5, 0, 1)
    return Heightfield(h.heights * w * w * (3 - 2 * w), h.origin, cell, device=device)


class Showcase(Scene):
    name = "showcase"

    # speed over time (s, m/s): slow wave, then ripple, then the tripod
    SPEEDS = ((0.0, 0.12), (2.5, 0.3), (5.0, 0.55))

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        dev = cfg.device
        self.terrain = showcase_terrain(amplitude=cfg.amplitude, device=dev)
        self.bug = creature("hexapod", scale=cfg.scale, device=dev)
        self.path = loop(cfg.radius, 0.8 * cfg.radius, 0.08, phase=0.3)
        p0, p1 = self.path.at(0.0), self.path.at(0.05)
        start = [(p0[0], p0[1], math.atan2(p1[0] - p0[0], p1[1] - p0[1]))]
        self.walker = creature_walker(self.bug, terrain=self.terrain, start=start, blend_time=0.8)
        self.walker.follow(self.path, self.SPEEDS[0][1], lookahead=0.8)
        self.wasp = None
        if cfg.wasp:
            try:
                d = course_data_dir(cfg.data_dir)
            except WarpanimError:
                d = None
            if d is not None:
                sk = wa.read_skel(d / "wasp.skel", device=dev)
                self.wasp_skin = wa.read_skin(d / "wasp.skin", sk)
                wpath = loop(0.72 * cfg.radius, 0.62 * cfg.radius, 0.04, phase=0.5)
                q0, q1 = wpath.at(0.0), wpath.at(0.05)
                ws = [(q0[0], q0[1], math.atan2(q1[0] - q0[0], q1[1] - q0[1]))]
                self.wasp = wasp_walker(sk, self.wasp_skin, "tripod", terrain=self.terrain, start=ws)
                self.wasp.follow(wpath, 0.5, lookahead=1.5)
        self.fountain = None
        if cfg.fountain:
            fc = fountain_scene.Config(device=dev, fps=cfg.fps, substeps=cfg.substeps, rate=1500.0, speed=6.0, gust=0.0)
            self.fountain = fountain_scene.Fountain(fc)
        self.cape = self._make_cape() if cfg.cape else None

    # -- the cape ------------------------------------------------------------------
    def _root(self) -> np.ndarray:
        """The hexapod's thorax (root) and abdomen world matrices, from FK of the walker's pose."""
        w = self.bug.skeleton.fk_device(self.walker.dofs).numpy()[0].astype(np.float64)
        return w[0], w[self.bug.skeleton.joint_names.index("abdomen")]

    def _pins(self, root) -> np.ndarray:
        s = self.cfg.scale
        top = np.array([[x, 0.13 * s, 0.08 * s] for x in np.linspace(-0.2 * s, 0.2 * s, 13)])
        return top @ root[:3, :3].T + root[:3, 3]

    def _capsules(self, root, abd):
        out = []
        for m, cap in ((root, self.bug.skin.capsules[0]), (abd, self.bug.skin.capsules[2])):
            a = m[:3, :3] @ np.asarray(cap.a) + m[:3, 3]
            b = m[:3, :3] @ np.asarray(cap.b) + m[:3, 3]
            out.append((a, b, cap.radius))
        return out

    def _make_cape(self):
        s = self.cfg.scale
        root, abd = self._root()
        top = self._pins(root)
        nx, ny = len(top), 18
        back = root[:3, :3] @ np.array([0.0, 0.45, -1.0])
        back /= np.linalg.norm(back)
        points = np.concatenate([top + (j / (ny - 1)) * 0.75 * s * back for j in range(ny)])
        grid = wa.ClothMesh.grid_mesh(nx, ny)
        mesh = wa.ClothMesh(points, grid.triangles, grid.texcoords, grid=(nx, ny))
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
        self.colliders = [
            system.add_constraint(wa.Capsule(a, b, r + 0.015, friction=0.3)) for a, b, r in self._capsules(root, abd)
        ]
        system.add_constraint(wa.Ground(height=float(self.terrain.heights.min()), friction=0.5))
        self.cape_pins = wa.PinTargets(system, np.arange(nx))
        self.cape_sub = wa.sim.cloth.cloth.stable_substeps(system, springs, self.frame_dt)
        self.cape_mesh = mesh
        return system

    # -- frames --------------------------------------------------------------------
    def define(self, cache) -> None:
        from warpanim.io.usd_walker import WalkerTrack, set_render_hints, write_terrain

        write_terrain(cache, self.terrain, stride=2)
        self.track = WalkerTrack(cache, self.walker, self.bug.skin, "Hexapod", color=self.bug.color)
        if self.wasp is not None:
            self.wasp_track = WalkerTrack(cache, self.wasp, self.wasp_skin, "Wasp", color=(0.35, 0.3, 0.25))
        if self.cape is not None:
            self.cape_track = cache.mesh("/World/Cape", self.cape_mesh, color=(0.78, 0.08, 0.12), double_sided=True)
        if self.fountain is not None:
            self.fountain_track = cache.points("/World/Fountain")
        tracks = [self.track] + ([self.wasp_track] if self.wasp is not None else [])
        set_render_hints(
            cache, [t.baked_path for t in tracks], captions=[t.gait_caption for t in tracks], ground="/World/Ground"
        )

    def speed_at(self, t: float) -> float:
        v = self.SPEEDS[0][1]
        for t0, s in self.SPEEDS:
            if t >= t0:
                v = s
        return v

    def advance(self, frame: int) -> None:
        dt = self.frame_dt
        self.walker.path_speed[:] = self.speed_at(frame * dt)
        before = self._root() if self.cape is not None else None
        self.walker.step(dt)
        if self.wasp is not None:
            self.wasp.step(dt)
        if self.cape is not None:
            after = self._root()
            self.cape_pins.set(self._pins(before[0]), self._pins(after[0]), dt)
            for col, (a0, b0, _), (a1, b1, _) in zip(self.colliders, self._capsules(*before), self._capsules(*after)):
                col.move(a0, b0, (a1 - a0) / dt, (b1 - b0) / dt)
            self.cape.advance(dt, self.cape_sub)
        if self.fountain is not None:
            self.fountain.advance(frame)

    def write(self, cache, frame: int) -> None:
        self.track.write(frame)
        if self.wasp is not None:
            self.wasp_track.write(frame)
        if self.cape is not None:
            from warpanim.sim.cloth.cloth import cloth_normals

            x = self.cape.positions()
            self.cape_track.write(frame, x, cloth_normals(x, self.cape_mesh.triangles))
        if self.fountain is not None:
            sysm = self.fountain.system
            alive = sysm.alive_mask()
            self.fountain_track.write(
                frame,
                sysm.positions()[alive],
                sysm.velocities()[alive],
                widths=2 * self.fountain.cfg.radius,
                ids=sysm.ids()[alive],
            )


def build(cfg: Config) -> Showcase:
    return Showcase(cfg)
