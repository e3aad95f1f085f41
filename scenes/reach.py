"""Reach: arms chasing moving targets, one row of arms per IK solver, side by side.

Each arm is a 5-link chain of ball joints (limited to +-2 rad) on a fixed
shoulder, skinned with one box per bone. Every frame each solver moves its arms
from the last frame's pose toward targets on Lissajous paths that leave the
arms' reach for part of the loop, under a per-frame budget of
``iterations_per_frame``, so the differences show: CCD snaps the end links,
the Jacobian transpose lags, the pseudo-inverse and DLS track closely and
stretch toward targets out of reach. Rows along x, in ``methods`` order:
``jacobian_transpose``, ``pseudo_inverse``, ``dls``, ``ccd``.

Written as a UsdSkel crowd (one prototype arm, per arm a SkelRoot with its joint
samples), the targets as ``/World/Targets`` points, and on each arm's SkelRoot its
solver (``warpanim:ikMethod``) and its distance to the target (m, ``warpanim:ikError``).
No course files needed.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from warpanim.errors import ConfigError
from warpanim.ik import METHODS, IKSolver
from warpanim.rig import DOF, Joint, Skeleton, Skin, ball_dofs
from warpanim.scene import Scene, SceneConfig


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 240
    methods: str = "jacobian_transpose,pseudo_inverse,dls,ccd"  # IK methods, one row of arms each
    arms_per_solver: int = 3  # arms per method
    links: int = 5  # links per arm
    link_length: float = 0.35  # m
    iterations_per_frame: int = 12  # IK iterations per frame
    spacing: float = 2.0  # between arms, m
    loop_seconds: float = 6.0  # period of the targets' loop, s


def arm_skeleton(links: int, length: float, device=None) -> Skeleton:
    """A shoulder placed by tx, ty, tz (left to the scene) with a ball joint, then ``links - 1``
    ball joints, limits +-2 rad, bones along +Y, and a DOF-less ``hand`` at the tip."""
    lim = [(-2.0, 2.0)] * 3
    box = ((-0.05, 0.0, -0.05), (0.05, length, 0.05))
    joints = [
        Joint(
            "shoulder",
            -1,
            (0.0, 0.0, 0.0),
            [DOF(n) for n in ("tx", "ty", "tz")] + ball_dofs(limits=lim),
            box,
        )
    ]
    for i in range(1, links):
        joints.append(Joint(f"link{i}", i - 1, (0.0, length, 0.0), ball_dofs(limits=lim), box))
    joints.append(Joint("hand", links - 1, (0.0, length, 0.0), [], ((-0.07,) * 3, (0.07,) * 3)))
    return Skeleton(joints, device=device)


def box_skin(skel: Skeleton) -> Skin:
    """One flat-shaded box per joint (the joint's display box), rigidly bound to it."""
    rest = skel.fk(np.zeros((1, skel.num_dofs)))[0].astype(np.float64)
    faces = [  # (axis, sign): 4 corners each, counter-clockwise seen from outside
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (2, 1),
        (2, -1),
    ]
    pts, tris, infl = [], [], []
    for j in range(skel.num_joints):
        lo, hi = skel.boxes[j]
        for axis, sign in faces:
            u, v = [(axis + 1) % 3, (axis + 2) % 3]
            base = len(pts)
            for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
                c = np.empty(3)
                c[axis] = hi[axis] if sign > 0 else lo[axis]
                c[u] = (lo[u], hi[u])[a]
                c[v] = (lo[v], hi[v])[b]
                pts.append(rest[j, :3, :3] @ c + rest[j, :3, 3])
                infl.append([(j, 1.0)])
            quad = [(0, 1, 2), (0, 2, 3)] if sign > 0 else [(0, 2, 1), (0, 3, 2)]
            tris += [[base + i for i in t] for t in quad]
    return Skin(skel, np.array(pts), infl, np.array(tris), rest)


class Reach(Scene):
    name = "reach"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        self.methods = [m.strip() for m in cfg.methods.split(",") if m.strip()]
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise ConfigError(f"--set methods: comma-separated names from {', '.join(METHODS)}, got {cfg.methods!r}")
        if cfg.arms_per_solver < 1 or cfg.links < 2 or cfg.iterations_per_frame < 1:
            raise ConfigError("--set arms_per_solver >= 1, links >= 2, iterations_per_frame >= 1")
        self.skel = arm_skeleton(cfg.links, cfg.link_length, cfg.device)
        self.skin = box_skin(self.skel)
        k, m = cfg.arms_per_solver, len(self.methods)
        self.count = k * m
        self.reach = cfg.links * cfg.link_length
        # shoulders on a grid: one row of arms per solver
        xs = (np.arange(m) - 0.5 * (m - 1)) * cfg.spacing
        zs = (np.arange(k) - 0.5 * (k - 1)) * cfg.spacing
        self.base = np.array([[x, 0.3, z] for x in xs for z in zs])
        self.phase = np.tile(np.arange(k) * 2 * math.pi / k, m)
        self.dofs = np.zeros((self.count, self.skel.num_dofs))
        self.dofs[:, :3] = self.base
        self.dofs[:, 4] = 0.3  # a slight bend: away from the straight-chain singularity
        self.solvers = [
            IKSolver(
                self.skel,
                ["hand"],
                meth,
                max_iterations=cfg.iterations_per_frame,
                tolerance=1e-3,
                locked=("shoulder.tx", "shoulder.ty", "shoulder.tz"),
            )
            for meth in self.methods
        ]
        self.error = np.zeros(self.count)
        self.targets = self.target_positions(0.0)
        self._local = wp.empty((self.count, self.skel.num_joints), dtype=wp.mat44, device=self.skel.device)

    def target_positions(self, t: float) -> np.ndarray:
        """Targets ``[arms, 3]`` at time t: a Lissajous loop about each shoulder, at 0.55 to 1.2
        times the reach, so each arm stretches for a part of the loop."""
        w = 2 * math.pi / self.cfg.loop_seconds
        a = w * t + self.phase
        r = self.reach * (0.875 + 0.325 * np.sin(2 * a))
        d = np.stack([np.cos(a) * np.cos(0.5 * a), 0.6 + 0.4 * np.sin(1.5 * a), np.sin(a) * np.cos(0.5 * a)], axis=1)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return self.base + r[:, None] * d

    def define(self, cache) -> None:
        s = self.cfg.spacing * max(len(self.methods), self.cfg.arms_per_solver)
        cache.static_mesh(
            "/World/Ground",
            [(-s, 0, -s), (s, 0, -s), (s, 0, s), (-s, 0, s)],
            [4],
            [0, 3, 2, 1],
            color=(0.3, 0.32, 0.36),
        )
        self.track = cache.crowd("/World/Crowd", self.skel, self.skin, self.count, name="arm")
        self.target_track = cache.points("/World/Targets")
        k = self.cfg.arms_per_solver
        self.error_tracks = [cache.attribute(p, "warpanim:ikError", "float") for p in self.track.paths]
        for i, p in enumerate(self.track.paths):
            cache.attribute(p, "warpanim:ikMethod", "string").write(0, self.methods[i // k])

    def advance(self, frame: int) -> None:
        self.targets = self.target_positions(frame * self.frame_dt)
        k = self.cfg.arms_per_solver
        for i, solver in enumerate(self.solvers):  # one launch per solver for all of its arms
            rows = slice(i * k, (i + 1) * k)
            res = solver.solve(self.dofs[rows], self.targets[rows])
            self.dofs[rows] = res.dofs
            self.error[rows] = res.error

    def write(self, cache, frame: int) -> None:
        self.skel.fk_device(self.skel.as_dof_array(self.dofs), local=self._local)
        self.track.write(frame, self._local)
        self.target_track.write(frame, self.targets, widths=np.full(self.count, 0.12))
        for track, e in zip(self.error_tracks, self.error):  # USD: one attribute per arm
            track.write(frame, float(e))


def build(cfg: Config) -> Reach:
    return Reach(cfg)
