"""Wasp and head: the course's wasp posed from its file, wings flapping through a
DOF map, beside the textured head mixing its two expressions over time.

Needs the CSE169 course files (``data_dir``, or ``WARPANIM_CSE169_DATA``).
Both characters are written as UsdSkel (Skeleton, SkelAnimation, skinned
Mesh, BlendShapes) plus baked meshes for tools that don't evaluate UsdSkel.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

import warpanim as wa
from warpanim.io.course_data import course_data_dir
from warpanim.scene import Scene, SceneConfig


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    data_dir: str | None = None  # folder of the course files (default WARPANIM_CSE169_DATA)
    flap_hz: float = 3.0  # wing flaps per second, Hz
    flap_amplitude: float = 0.5  # wing flap amplitude (rad)
    head_offset: float = 1.6  # where the head stands beside the wasp (x), m


class WaspPose(Scene):
    name = "wasp_pose"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = course_data_dir(cfg.data_dir)
        self.wasp = wa.read_skel(d / "wasp.skel", device=cfg.device)
        self.wasp_skin = wa.read_skin(d / "wasp.skin", self.wasp)
        self.head = wa.read_skel(d / "head.skel", device=cfg.device)
        self.head_skin = wa.read_skin(d / "head_tex.skin", self.head)
        for m in ("head1", "head2"):
            self.head_skin.add_morph(wa.read_morph(d / f"{m}.morph", self.head_skin))
        # the DOF map: every real DOF passes through, and one "flap" DOF beats all four wings
        dm = wa.DofMap.identity(self.wasp, extra_inputs=["flap"])
        wings = [n for n in self.wasp.dof_names if n.startswith("wing") and n.endswith(".rz")]
        dm.drive(wings, "flap", gain=[1.0 if "_r" in w else -1.0 for w in wings], mode="add")
        self.wasp_map = dm
        self.wasp_rig = wa.Rig(self.wasp, self.wasp_skin, dm)
        self.head_rig = wa.Rig(self.head, self.head_skin)

    def define(self, cache) -> None:
        s = 4.0
        cache.static_mesh(
            "/World/Ground",
            [(-s, -1.9, -s), (s, -1.9, -s), (s, -1.9, s), (-s, -1.9, s)],
            [4],
            [0, 3, 2, 1],
            color=(0.3, 0.32, 0.36),
        )
        self.wasp_track = cache.skel(
            "/World/Wasp", self.wasp, self.wasp_skin, baked=True, xform=_place(0.0, -0.8, 0.0, math.radians(200), 1.0)
        )
        self.head_track = cache.skel(
            "/World/Head",
            self.head,
            self.head_skin,
            baked=True,
            xform=_place(self.cfg.head_offset, 0.0, -0.5, math.radians(-70), 0.28),
        )

    def advance(self, frame: int) -> None:
        """Stateless: every frame is a function of its time."""

    def write(self, cache, frame: int) -> None:
        t = frame * self.frame_dt
        c = self.cfg
        pose = self.wasp.pose_dofs()
        ease = min(1.0, t / 1.0)
        pose = ease * pose  # unfold from the rest pose into the file's pose over the first second
        pose[1] = 0.1 * math.sin(2 * math.pi * 0.5 * t)  # hover
        flap = c.flap_amplitude * math.sin(2 * math.pi * c.flap_hz * t)
        self.wasp_track.write_rig(
            frame,
            self.wasp_rig.evaluate_device(
                wp.array(np.concatenate([pose, [flap]])[None], dtype=float, device=self.wasp.device)
            ),
        )
        hd = self.head.pose_dofs()
        hd[4] = 0.4 * math.sin(2 * math.pi * 0.25 * t)  # turn the head
        w = np.array([0.5 - 0.5 * math.cos(2 * math.pi * t / 3.0), 0.5 - 0.5 * math.cos(2 * math.pi * t / 2.0 + 1.0)])
        self.head_track.write_rig(
            frame,
            self.head_rig.evaluate_device(
                wp.array(np.concatenate([hd, w])[None], dtype=float, device=self.head.device)
            ),
        )


def _place(x, y, z, yaw, scale):
    """World placement ``T(x, y, z) Ry(yaw) S(scale)`` (column vectors)."""
    c, s = math.cos(yaw), math.sin(yaw)
    m = np.eye(4)
    m[:3, :3] = scale * np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    m[:3, 3] = (x, y, z)
    return m


def build(cfg: Config) -> WaspPose:
    return WaspPose(cfg)
