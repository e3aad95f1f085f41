"""A crowd of wasps: each with its own clock offset, speed and walk/stand blend.

Every character plays ``wasp_walk.anim`` through one batched
:class:`~warpanim.anim.player.Player` (per-instance time and speed), blended
toward a standing pose by its own weight, which rises and falls on its own
period. The walk's root translation becomes root motion: each character
advances by ``weight * speed * d(root z)/dt``, the channel's derivative.

Output ``mode``:

- ``skel`` (default): one prototype (Skeleton + skinned Mesh + Anim) under a
  class prim, and per character a SkelRoot under the ``/World/Crowd`` Xform
  that references it and overrides the Anim's samples (joint samples only:
  23 joints x 34 bytes per character-frame). Blender 5.0.1 imports every
  character skinned and walking (checked by scripts/dcc-check).
- ``skel`` with ``instanced=true``: the same roots made instanceable, each
  binding its own SkelAnimation outside the instance. USD's UsdSkel skins
  every instance correctly and Hydra tools share the prototype's data, but
  Blender 5.0.1 shows every instance in the prototype's pose (measured by
  scripts/dcc-crowd), so it is not the default.
- ``baked``: one Mesh holding every character's skinned points each frame
  (694 vertices x 12 bytes per character-frame), for tools without UsdSkel.

Per frame the pose goes to the device once; FK (skel) or the whole rig
(baked) runs there, and the writer brings what USD needs back in one
device-to-host copy (:class:`~warpanim.io.usd_skel_tracks.CrowdTrack`,
:class:`~warpanim.io.usd_tracks.MeshTrack`).

Needs the CSE169 course files (``data_dir`` or ``WARPANIM_CSE169_DATA``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

import warpanim as wa
from warpanim.anim import lerp
from warpanim.errors import ConfigError
from warpanim.io.course_data import course_data_dir
from warpanim.scene import Scene, SceneConfig


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    count: int = 1000  # wasps in the crowd
    spacing: float = 2.4  # distance between neighbours on the grid, m
    mode: str = "skel"  # skel: UsdSkel characters; baked: one mesh of skinned points
    instanced: bool = (
        False  # skel mode: instanceable roots (Hydra tools; Blender 5.0.1 poses them all alike) or plain references
    )
    data_dir: str | None = None  # folder of the course files (default WARPANIM_CSE169_DATA)


class Crowd(Scene):
    name = "crowd"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        if cfg.mode not in ("skel", "baked"):
            raise ConfigError(f"--set mode={cfg.mode}: expected skel or baked")
        if cfg.count < 1:
            raise ConfigError("--set count: must be >= 1")
        d = course_data_dir(cfg.data_dir)
        self.skel = wa.read_skel(d / "wasp.skel", device=cfg.device)
        self.skin = wa.read_skin(d / "wasp.skin", self.skel)
        self.clip = wa.read_anim(d / "wasp_walk.anim", device=cfg.device)
        n = self.n = cfg.count
        rng = np.random.default_rng(cfg.seed)
        side = int(math.ceil(math.sqrt(n)))
        gx, gz = np.meshgrid(np.arange(side), np.arange(side))
        self.base = np.stack([gx.ravel()[:n], gz.ravel()[:n]], 1) * cfg.spacing - 0.5 * (side - 1) * cfg.spacing
        self.base += rng.uniform(-0.3, 0.3, (n, 2))
        self.player = wa.Player(self.clip, n, loop=True)
        self.player.seek(rng.uniform(*self.clip.range, n))
        self.speed = rng.uniform(0.7, 1.3, n)
        self.player.set_speed(self.speed)
        self.player.play()
        self.period = rng.uniform(3.0, 7.0, n)
        self.phase = rng.uniform(0, 2 * math.pi, n)
        self.travel = np.zeros(n)
        stand = self.clip.evaluate([0.0])[0]
        stand[6:] = self.skel.pose_dofs()[6:] * 0.3  # legs gathered under the body
        self.stand = wp.array(np.tile(stand, (n, 1)), dtype=float, device=self.skel.device)
        self.rot_mask = wa.anim.blend.rotation_mask(self.skel)
        self.rig = wa.Rig(self.skel, self.skin)
        J = self.skel.num_joints
        self._local = wp.empty((n, J), dtype=wp.mat44, device=self.skel.device)
        self._world = wp.empty((n, J), dtype=wp.mat44, device=self.skel.device)
        self.pose = self._pose(0.0)

    def weights(self, t: float) -> np.ndarray:
        """Each character's walk weight at time t (0 stand, 1 walk)."""
        return np.clip(0.5 + 0.9 * np.sin(2 * math.pi * t / self.period + self.phase), 0.0, 1.0)

    def _pose(self, t: float) -> np.ndarray:
        """Every character's DOFs ``[N, D]`` at ``t`` (host, float64); also uploaded as ``pose_device``."""
        w = self.weights(t)
        pose = lerp(self.stand, self.player.pose(), w, wrap=self.rot_mask).numpy().astype(np.float64)
        pose[:, 0] = self.base[:, 0]
        pose[:, 2] = self.base[:, 1] + self.travel
        self.pose_device = wp.array(pose, dtype=float, device=self.skel.device)
        return pose

    def define(self, cache) -> None:
        if self.cfg.mode == "baked":
            V, T = self.skin.num_vertices, self.skin.triangles
            faces = (T[None] + V * np.arange(self.n)[:, None, None]).reshape(-1)
            self.mesh = cache.mesh("/World/Crowd", [3] * (len(T) * self.n), faces)
            return
        self.track = cache.crowd(
            "/World/Crowd",
            self.skel,
            self.skin,
            self.n,
            name="wasp",
            prototype="/_prototypes/Wasp",
            instanced=self.cfg.instanced,
        )
        self.anims = self.track.anims

    def advance(self, frame: int) -> None:
        dt = self.frame_dt
        t = frame * dt
        w = self.weights(t)
        dz = self.clip.evaluate(self.player.times(), derivative=True)
        idx = np.arange(self.n)
        self.travel += w * self.speed * dz[idx, 2] * dt  # root motion from the walk's root velocity
        self.player.update(dt)
        self.pose = self._pose(t)

    def write(self, cache, frame: int) -> None:
        if self.cfg.mode == "baked":
            b = self.rig.evaluate_device(self.pose_device)
            self.mesh.write(frame, b["points"], b["normals"])
            return
        self.skel.fk_device(self.pose_device, self._world, self._local)
        self.track.write(frame, self._local)


def build(cfg: Config) -> Crowd:
    return Crowd(cfg)
