"""The intermediate-axis (Dzhanibekov) flip in free space.

One box body whose principal moments are (1, 2, 3) kg m^2, spun at
w0 = (0.01, 1, 0.01) rad/s about its principal axes (nearly about the
intermediate one), with no forces: every ~19.55 s it turns over (the first
flip near 10.92 s) while its angular momentum stays fixed. Written as the Xform
``/World/Tumble/Body`` with time-sampled ``xformOp:translate`` and
``xformOp:orient`` (61 s at 30 frames a second by default).

The box's half-extents (2.45, 1.73, 0.05) m are those of the uniform lamina with
these moments (m = 1 kg: ``I = m/3 (hy^2 + hz^2, ...)`` gives hz = 0, a plate);
the inertia is set to (1, 2, 3) exactly, the small thickness is only drawn.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.rigid.bodies import RigidBodyBuilder, RigidBodySolver
from warpanim.sim.rigid.mass import MassProperties


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 1831  # frames 0..1830: 61 s at 30 fps
    fps: float = 30.0
    substeps: int = 4  # dt = 1/120 s
    moments: tuple = (1.0, 2.0, 3.0)  # kg m^2
    w0: tuple = (0.01, 1.0, 0.01)  # rad/s, body (principal) axes
    variant: str = "split"


class Tumble(Scene):
    name = "tumble"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        if len(cfg.moments) != 3 or len(cfg.w0) != 3:
            raise ConfigError("tumble: moments and w0 need three values each")
        if cfg.substeps < 1:
            raise ConfigError(f"tumble: substeps must be >= 1, got {cfg.substeps}")
        I = np.array(cfg.moments, float)
        h = np.sqrt(np.maximum(1.5 * (I.sum() - 2 * I), 0.0))  # lamina half-extents for m = 1
        b = RigidBodyBuilder()
        b.add_body(MassProperties(1.0, np.zeros(3), np.diag(I)), "box", np.maximum(h, 0.05), w=cfg.w0,
                   x=(0.0, 3.0, 0.0), name="Body")  # fmt: skip
        self.system = b.build(solver=RigidBodySolver(cfg.variant), device=cfg.device)

    def define(self, cache) -> None:
        self.track = cache.bodies("/World/Tumble", self.system, colors=[(0.85, 0.55, 0.1)])

    def advance(self, frame: int) -> None:
        self.system.advance(self.frame_dt, self.cfg.substeps)

    def write(self, cache, frame: int) -> None:
        self.track.write(frame, self.system.positions(), self.system.orientations())


def build(cfg: Config) -> Tumble:
    return Tumble(cfg)
