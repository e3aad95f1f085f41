"""The wasp walks to the top of a flight of stairs, then falls down them as a ragdoll.

The course's ``wasp_walk.anim`` plays on the skinned wasp (walking along +x on a
platform). At ``switch_time`` the character becomes a ragdoll built by
:func:`~warpanim.sim.rigid.ragdoll.ragdoll_from_skel` (one box per joint, fitted to the
skin because ``wasp.skel`` has no ``boxmin``/``boxmax``; ball joints at the offsets),
starting from the clip's pose with finite-difference velocities, and tumbles down the
stairs (static boxes) to the ground (y = 0). The USD holds ONE skinned character,
``/World/Wasp`` (UsdSkel, plus a baked mesh ``/World/WaspBaked``): before the switch
its joints come from the clip, after it from the bodies through the skeleton, so the
skin follows the bodies without a cut. The physics boxes are written as guide-purpose
Xforms under ``/World/RagdollBodies``; the stairs as a static mesh.
Needs the CSE169 course files (``data_dir`` or ``WARPANIM_CSE169_DATA``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.io.course_data import course_data_dir
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.ragdoll import fit_boxes_to_skin, ragdoll_from_skel


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 300  # 10 s at 30 fps
    fps: float = 30.0
    substeps: int = 8
    data_dir: str | None = None
    switch_time: float = 2.5  # s of walking before the ragdoll takes over
    steps: int = 8
    rise: float = 0.3  # m per step
    run: float = 0.45  # m per step
    edge: float = 1.0  # m from the root joint (at the switch) back to the platform edge
    density: float = 300.0  # kg/m^3 of the ragdoll's boxes
    iterations: int = 40  # joint and contact sweeps per substep
    min_half_extent: float = 0.04  # m: the flat wings get some thickness
    pose_jitter: float = 0.0  # rad: std of seeded noise on the clip's DOFs at the switch (robustness tests)
    jitter_seed: int = 0


def _yaw_place(x, y, z, yaw) -> np.ndarray:
    m = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = (x, y, z)
    return m


class Ragdoll(Scene):
    name = "ragdoll"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        if cfg.switch_time < 0 or cfg.steps < 1 or cfg.rise <= 0 or cfg.run <= 0:
            raise ConfigError("ragdoll: switch_time >= 0, steps >= 1, rise > 0 and run > 0 are required")
        if not (math.isfinite(cfg.pose_jitter) and cfg.pose_jitter >= 0.0):
            raise ConfigError(f"ragdoll: pose_jitter must be a finite angle >= 0 (rad), got {cfg.pose_jitter}")
        d = course_data_dir(cfg.data_dir)
        self.skel = wa.read_skel(d / "wasp.skel", device=cfg.device)
        self.skin = wa.read_skin(d / "wasp.skin", self.skel)
        self.clip = wa.read_anim(d / "wasp_walk.anim", device=cfg.device)
        self.top = cfg.steps * cfg.rise
        low = float(self.skin.deform(self.skel.fk(self.clip.evaluate([0.0])))[0][..., 1].min())
        self.placement = _yaw_place(0.0, self.top - low + 0.01, 0.0, -math.pi / 2)  # walks along +x
        root_at_switch = (self.placement @ self._fk(cfg.switch_time)[0])[0, 3]
        self.edge_x = root_at_switch - cfg.edge
        self.stairs = self._stairs()
        self.ragdoll = ragdoll_from_skel(
            self.skel,
            dofs=self.clip.evaluate([cfg.switch_time])[0],
            placement=self.placement,
            boxes=fit_boxes_to_skin(self.skin),
            density=cfg.density,
            friction=0.5,
            min_half_extent=cfg.min_half_extent,
            scenery=self.stairs,
            iterations=cfg.iterations,
            device=cfg.device,
        )
        self.ragdoll.system.add_force(BodyGravity())
        self.switch_frame = int(math.ceil(cfg.switch_time * cfg.fps - 1e-9))
        self.switched = False

    def _fk(self, t: float, noise=None) -> np.ndarray:
        d = self.clip.evaluate([t])
        if noise is not None and self.cfg.pose_jitter > 0.0:
            d = d.astype(np.float64) + noise[None]
        return self.skel.fk(d)[0].astype(np.float64)

    def _clip_world(self, t: float, noise=None) -> np.ndarray:
        return self.placement[None] @ self._fk(t, noise)

    def _stairs(self) -> list:
        """Static boxes: the platform (top at ``steps * rise``) ending at ``edge_x``, then
        one box per step going down along +x; 4 m wide."""
        c = self.cfg
        boxes = [((2.5, 0.5 * self.top, 2.0), (self.edge_x - 2.5, 0.5 * self.top, 0.0))]
        for k in range(1, c.steps):
            h = self.top - k * c.rise
            x0 = self.edge_x + (k - 1) * c.run
            boxes.append(((0.5 * c.run, 0.5 * h, 2.0), (x0 + 0.5 * c.run, 0.5 * h, 0.0)))
        return boxes

    # -- the character -------------------------------------------------------------------
    def _local_from_world(self, W: np.ndarray) -> np.ndarray:
        return self.ragdoll.joint_local(W)

    def define(self, cache) -> None:
        s = 8.0
        cache.static_mesh("/World/Ground", [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)], [4], [0, 3, 2, 1],
                          color=(0.28, 0.3, 0.27))  # fmt: skip
        pts, idx = [], []
        for k, (h, ctr) in enumerate(self.stairs):
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h + ctr
            pts.append(corners)
            quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
            idx.append(quads + 8 * k)
        cache.static_mesh("/World/Stairs", np.concatenate(pts), [4] * (6 * len(self.stairs)),
                          np.concatenate(idx).reshape(-1), color=(0.55, 0.5, 0.45))  # fmt: skip
        self.track = cache.skel("/World/Wasp", self.skel, self.skin, baked=True)
        J = self.skel.num_joints
        self.bodies_track = cache.bodies(
            "/World/RagdollBodies", self.ragdoll.system, bodies=np.arange(J), purpose="guide"
        )
        self.state_attr = self.track.attribute("warpanim:state")

    def advance(self, frame: int) -> None:
        t = frame * self.frame_dt
        if frame < self.switch_frame:
            return  # animation only: the pose is evaluated at write time
        rd = self.ragdoll
        if not self.switched:
            ts = self.cfg.switch_time
            h = 0.5 / (self.cfg.fps * self.cfg.substeps)
            # one seeded DOF offset for the pose and both finite-difference poses (0: none)
            noise = np.random.default_rng(self.cfg.jitter_seed).normal(
                scale=self.cfg.pose_jitter, size=self.skel.num_dofs
            )
            pose = [self._clip_world(t, noise) for t in (ts, ts - h, ts + h)]
            rd.set_pose(*pose, 2 * h)
            self.switched = True
            self.ragdoll_time = ts
        step = t - self.ragdoll_time
        if step > 1e-9:
            rd.system.advance(step, max(1, int(round(self.cfg.substeps * step * self.cfg.fps))))
            self.ragdoll_time = t

    def world(self, frame: int) -> np.ndarray:
        """Joint world matrices at ``frame``: the clip's before the switch, the bodies' after."""
        if not self.switched:
            return self._clip_world(frame * self.frame_dt)
        return self.ragdoll.world_from_local(self.ragdoll.joint_local())

    def write(self, cache, frame: int) -> None:
        W = self.world(frame)
        L = self.ragdoll.joint_local(W) if self.switched else self._clip_local(frame * self.frame_dt)
        p, n = self.skin.deform(W[None])
        dev = self.skel.device
        self.track.write_pose(
            frame,
            wp.array(L[None].astype(np.float32), dtype=wp.mat44, device=dev),
            points=wp.array(p, dtype=wp.vec3, device=dev),
            normals=wp.array(n, dtype=wp.vec3, device=dev),
        )
        x, q = self.ragdoll.body_poses(W) if not self.switched else (None, None)
        if x is None:
            J = self.skel.num_joints
            x, q = self.ragdoll.system.positions()[:J], self.ragdoll.system.orientations()[:J]
        self.bodies_track.write(frame, x, q)
        self.state_attr.write(frame, "ragdoll" if self.switched else "walk")

    def _clip_local(self, t: float) -> np.ndarray:
        L = self.skel.fk_local(self.clip.evaluate([t]))[0].astype(np.float64)
        L[self.skel.parents < 0] = self.placement @ L[self.skel.parents < 0]
        return L


def build(cfg: Config) -> Ragdoll:
    return Ragdoll(cfg)
