"""Dam break: a column of water released in a box, with its surface, as SPlisHSPlasH runs it.

A 0.5 x 0.8 x 0.6 m column on a lattice of ``spacing`` collapses into a
1.6 x 1.2 x 0.6 m box whose walls are Akinci boundary particles alone (no contact
guard; ``guard=true`` adds a ``Box``). DFSPH with the cubic spline is the default
(``solver=wcsph|pcisph|dfsph``, ``kernel=cubic|wendland|muller``); the
incompressible solvers step at ``0.3 d / v_max`` with ``v_max = sqrt(2 g H)``, so a
finer spacing changes nothing else. The column starts :func:`boundary_gap` from the
walls, where it rests. Written as USD points and, each frame, a marching-cubes
surface of the SPH colour field on a grid finer than the particle radius (a Mesh
with time-sampled topology).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import warpanim as wa
from warpanim.errors import ConfigError
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.geometry.surface import MarchingCubes
from warpanim.sim.sph.dfsph import DFSPH
from warpanim.sim.sph.fluid import WCSPH, boundary_gap, box_boundary, calibrated_mass, cfl_substeps, lattice
from warpanim.sim.sph.options import SPHOptions
from warpanim.sim.sph.pcisph import PCISPH

BOX = (np.array([0.0, 0.0, 0.0]), np.array([1.6, 1.2, 0.6]))
TANK_TOP = 2.4  # m: the lid of the boundary (the box's 1.2 m is the surface grid's height)
SOLVERS = {"wcsph": WCSPH, "pcisph": PCISPH, "dfsph": DFSPH}  # --set solver=


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 96
    spacing: float = 0.04  # particle spacing, m
    surface: bool = True  # also a marching-cubes surface each frame
    viscosity: float = 0.01  # kinematic viscosity
    cohesion: float = 0.0  # surface tension gamma (Akinci 2013); 0 = off (every solver)
    solver: str = "dfsph"  # dfsph, pcisph or wcsph
    kernel: str = "cubic"  # cubic, muller or wendland
    guard: bool = False  # also a contact Box at the walls (not needed)
    width: float = 0.5  # the column's width a (x), m
    height: float = 0.8  # and height (y), m


class DamBreak(Scene):
    name = "dam_break"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        d = cfg.spacing
        h = 2.0 * d
        a, height = float(cfg.width), float(cfg.height)
        gap = boundary_gap(d, h, cfg.kernel)  # the fluid starts where it rests, gap from each wall
        nz = int(math.floor((BOX[1][2] - BOX[0][2] - 2 * gap) / d + 1e-9)) + 1
        x = lattice(BOX[0] + gap - 0.5 * d, (a, height, BOX[0][2] + gap + (nz - 0.5) * d), d)
        self.height, self.width = height, a
        self.max_speed = math.sqrt(2 * 9.81 * height)
        # a closed tank 2.4 m high: the run-up in the far corners jets above 2 m
        boundary = box_boundary(BOX[0], (BOX[1][0], TANK_TOP, BOX[1][2]), 0.5 * d, open_top=False)
        self.system = wa.ParticleSystem(
            x, mass=calibrated_mass(d, h, 1000.0, cfg.kernel), radius=0.5 * d, device=cfg.device
        )
        common = dict(viscosity=cfg.viscosity, boundary=boundary, kernel=cfg.kernel)
        step = 0.3 * d / self.max_speed  # the incompressible solvers' step (PCISPH: half)
        if cfg.solver == "wcsph":
            step = WCSPH(h, 1000.0, self.max_speed).max_step()  # the CFL step
        elif cfg.solver == "pcisph":
            step *= 0.5
        self.custom = custom = cfg.substeps != SceneConfig.substeps
        self.substeps = cfg.substeps if custom else max(1, math.ceil(self.frame_dt / step))
        self.steps = self.iterations = 0  # steps taken, and the density solve's passes (approx.)
        self.dt = self.frame_dt / self.substeps
        if cfg.solver not in SOLVERS:
            raise ConfigError(f"dam_break: --set solver={cfg.solver}: expected wcsph, pcisph or dfsph")
        options = SPHOptions(h=h, max_speed=self.max_speed, spacing=d, cohesion=cfg.cohesion, **common)
        solver = SOLVERS[cfg.solver]
        self.fluid = self.system.set_solver(solver(options) if solver is WCSPH else solver(options, dt=self.dt))
        self.system.add_force(wa.Gravity())
        if cfg.guard:
            self.system.add_constraint(wa.Box(BOX[0], BOX[1], restitution=0.0, friction=0.05))
        g = 0.45 * d  # finer than the particle radius (d / 2)
        self.grid_spacing = g
        self.grid_origin = BOX[0] - 2 * g
        self.grid_shape = tuple(int(math.ceil((BOX[1][k] - BOX[0][k] + 4 * g) / g)) + 1 for k in range(3))
        self.mc = MarchingCubes(self.grid_origin, g, self.grid_shape, device=cfg.device) if cfg.surface else None

    def define(self, cache) -> None:
        lo, hi = BOX
        v = [(lo[0], lo[1], lo[2]), (hi[0], lo[1], lo[2]), (hi[0], lo[1], hi[2]), (lo[0], lo[1], hi[2])]
        cache.static_mesh("/World/Floor", v, [4], [0, 3, 2, 1], color=(0.3, 0.3, 0.33))
        self.points = cache.points("/World/Water")
        self.surface = cache.dynamic_mesh("/World/WaterSurface", color=(0.15, 0.45, 0.85)) if self.mc else None

    def advance(self, frame: int) -> None:
        if not self.custom:  # adaptive: the CFL condition on the fastest particle, each frame
            self.substeps = cfl_substeps(self.system, self.fluid, self.frame_dt, min_speed=self.max_speed)
            self.dt = self.frame_dt / self.substeps
        self.system.advance(self.frame_dt, self.substeps)
        self.steps += self.substeps
        self.iterations += self.substeps * getattr(self.fluid, "iterations", 0)

    def write(self, cache, frame: int) -> None:
        s = self.system
        self.points.write(frame, s.positions(), s.velocities(), widths=0.5 * self.cfg.spacing)
        if self.mc is not None:
            self.fluid.update_density(s.model, s.state)
            field = self.fluid.color_field(s.model, s.state, self.grid_origin, self.grid_spacing, self.grid_shape)
            p, n, t = self.mc.extract(field, 0.5)
            self.surface.write(frame, p, t, -n)  # the colour field rises inwards: outward normal is -grad


def build(cfg: Config) -> DamBreak:
    return DamBreak(cfg)


# Martin & Moyce (1952), Phil. Trans. R. Soc. Lond. A 244, 312-324, Fig. 3, n^2 = 2, a = 2.25 in:
# (T = t sqrt(2 g / a), z / a) as digitised in PySPH's examples/db_exp_data.py
MARTIN_MOYCE_1952 = np.array(
    [
        [0.832, 1.217],
        [1.219, 1.474],
        [1.997, 2.292],
        [2.547, 2.995],
        [3.345, 4.134],
        [4.034, 4.944],
        [4.418, 5.881],
        [5.091, 6.980],
        [5.685, 7.945],
        [6.306, 8.966],
        [6.822, 9.986],
        [7.439, 10.963],
        [8.031, 11.977],
        [8.633, 13.005],
        [9.237, 13.970],
    ]
)
# Martin & Moyce (1952) Tables 2 and 6 (n^2 = 2, a = 2.25 in), as tabulated in Ocellaris'
# scripts/plot_dam_break.py (the front's also in Lethe's examples/multiphysics/dam-break):
# the front z/a at T = t sqrt(2 g / a) (z read on lines 0.25 in apart), and the column's
# residual height H / (2a) at tau = t sqrt(g / a)
MARTIN_MOYCE_TABLE_FRONT = np.array(
    [
        [0.41, 1.11], [0.84, 1.22], [1.19, 1.44], [1.43, 1.67], [1.63, 1.89],
        [1.83, 2.11], [1.98, 2.33], [2.20, 2.56], [2.32, 2.78], [2.51, 3.00],
        [2.65, 3.22], [2.83, 3.44], [2.98, 3.67], [3.11, 3.89], [3.33, 4.11],
    ]
)  # fmt: skip
MARTIN_MOYCE_TABLE_HEIGHT = np.array(
    [
        [0.56, 0.94], [0.77, 0.89], [0.93, 0.83], [1.08, 0.78], [1.28, 0.72], [1.46, 0.67],
        [1.66, 0.61], [1.84, 0.56], [2.00, 0.50], [2.21, 0.44], [2.45, 0.39], [2.70, 0.33],
        [3.06, 0.28], [3.44, 0.22], [4.20, 0.17], [5.25, 0.11], [7.40, 0.06],
    ]
)  # fmt: skip
# Koshizuka & Oka (1996), their own experiment of the same case, z/a at
# T = t sqrt(2 g / a), as digitised in PySPH's examples/db_exp_data.py
KOSHIZUKA_OKA_1996 = np.array(
    [
        [0.381, 1.111], [0.769, 1.252], [1.153, 1.505], [1.537, 1.892], [1.935, 2.241],
        [2.323, 2.615], [2.719, 3.003], [3.096, 3.624],
    ]
)  # fmt: skip
# Lethe's correction of the simulated T for this data set, attributed to the release
# (chaos-polymtl/lethe, examples/multiphysics/dam-break/dam-break-2d.py); the column's height
# contradicts it here, so it is reported, not used (scripts/dam_break_validation.py)
RELEASE_SHIFT = 0.175


def martin_moyce_front(
    a: float,
    spacing: float,
    depth: float,
    T_end: float,
    reach: float | None = None,
    kernel: str = "cubic",
    device="cpu",
    column: bool = False,
):
    """Martin & Moyce's (1952) dam break (a column a wide and 2a high, n^2 = 2) as a thin 3D
    slice ``depth`` m deep, run to ``T = t sqrt(2 g / a) = T_end``; returns ``(T, z/a)`` at
    every step, z the surge front (the furthest particle's centre plus ``spacing / 2``) from
    the fluid's own back wall (so z/a = 1 at T = 0). ``column=True`` also returns the
    column's residual height ``H / (2a)`` (the highest particle's centre plus ``spacing / 2``
    above the fluid's floor; 1 at T = 0): ``(T, z/a, H/2a)``.

    Every wall is Akinci boundary particles (no contact guard), the fluid starts
    :func:`boundary_gap` from them, DFSPH with ``kernel`` at h = 2d, no physical viscosity
    (water's is negligible at any spacing used here) and the solver's artificial viscosity
    (alpha = 0.2, proportional to h), the CFL step re-chosen every quarter unit of T. The
    spacing is the only length the numerics take: a finer run changes nothing else
    (``tests/sim/sph/test_sph_boundary.py`` checks the front converges). ``reach`` (m, default
    16 a) is the tank's length from the back wall. Used by ``scripts/dam_break_validation.py``.
    """
    d = float(spacing)
    h = 2.0 * d
    layers = max(1, int(round(depth / d)))
    gap = boundary_gap(d, h, kernel)
    edge = gap - 0.5 * d  # the fluid's effective wall, inside the boundary layer
    T_scale = math.sqrt(2 * 9.81 / a)
    reach = 16.0 * a if reach is None else float(reach)
    x = lattice((edge, edge, edge), (edge + a, edge + 2 * a, edge + layers * d), d)
    bnd = box_boundary((0, 0, 0), (edge + reach, 3 * a, 2 * edge + layers * d), 0.5 * d, open_top=False)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, h, 1000.0, kernel), radius=0.5 * d, device=device)
    s.add_force(wa.Gravity())
    vmax = math.sqrt(2 * 9.81 * 2 * a)
    fluid = s.set_solver(DFSPH(h, d, 0.3 * d / vmax, max_speed=vmax, viscosity=0.0, boundary=bnd, kernel=kernel))
    out_T, out_z, out_h = [0.0], [1.0], [1.0]
    t, chunk = 0.0, 0.25 / T_scale
    while t * T_scale < T_end:
        n = cfl_substeps(s, fluid, chunk, min_speed=vmax)
        for _ in range(n):
            s.step(chunk / n)
            t += chunk / n
            x = s.positions()
            out_T.append(t * T_scale)
            out_z.append((float(x[:, 0].max()) + 0.5 * d - edge) / a)
            out_h.append((float(x[:, 1].max()) + 0.5 * d - edge) / (2 * a))
    if column:
        return np.array(out_T), np.array(out_z), np.array(out_h)
    return np.array(out_T), np.array(out_z)
