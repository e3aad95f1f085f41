"""SPH fluids' building helpers: lattices, boundaries, masses, XSPH, the CFL substeps and
:func:`make_fluid` (the model is :mod:`warpanim.sim.sph.model`, the solvers
:mod:`~warpanim.sim.sph.wcsph`, :mod:`~warpanim.sim.sph.pcisph`, :mod:`~warpanim.sim.sph.dfsph`;
their names are re-exported here).

Particles start on a lattice of spacing d with support ``h = 2 d``; the
particle mass is calibrated so that an interior lattice particle has
exactly the rest density (Warp's example_sph uses d = h and uncalibrated
constants). ``kernel=`` picks the smoothing kernels (:mod:`warpanim.sim.sph.smoothing`):
``"cubic"`` (the cubic spline for W and grad W: SPlisHSPlasH's default, and this
package's), ``"muller"`` (poly6 / spiky) or ``"wendland"``. The cubic spline at h = 2d
sums to rho0 on a lattice to 3e-5 with ``d^3 rho0`` (poly6 1% off), and a periodic box of
randomly moving fluid stays within 0.3% of rho0 against poly6's 3.4%. (The old note that
it "failed the periodic-wrap test" was that test counting particles a quickly damped
random velocity carries across a face: 15 with poly6, 7 with the cubic spline; the
neighbour lists are kernel-free and match a minimum-image brute force.) Walls and obstacles are Akinci 2012 boundary particles with
``psi_b = rho0 / sum_k W_bk``; they hold the fluid with no contact guard when the
fluid starts :func:`boundary_gap` from them (:func:`fluid_box_boundary`).
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.sph import fluid as K
from ...validate import as_float_array, check_scalar
from ..core import Constraint
from . import smoothing as KS
from .boundary import COST_BOUNDARY_NS
from .model import (
    BLOCK,
    COST_DENSITY_NS,
    COST_DISP_NS,
    COST_FORCES_NS,
    COST_SPLAT_NS,
    SPHSolver,
    VerletList,
    neighbor_count,
)
from .options import SPHOptions
from .wcsph import WCSPH, SPHFluid

__all__ = [
    "BLOCK",
    "COST_BOUNDARY_NS",
    "COST_DENSITY_NS",
    "COST_DISP_NS",
    "COST_FORCES_NS",
    "COST_SPLAT_NS",
    "COST_XSPH_NS",
    "SPHFluid",
    "SPHOptions",
    "SPHSolver",
    "VerletList",
    "WCSPH",
    "XSPH",
    "boundary_gap",
    "box_boundary",
    "calibrated_mass",
    "cfl_substeps",
    "fluid_box_boundary",
    "lattice",
    "make_fluid",
    "mesh_boundary",
    "neighbor_count",
]

COST_XSPH_NS = 400.0  # xsph_velocity (measured single-core cost per particle, ns; see model.py)


def lattice(lo, hi, spacing: float) -> np.ndarray:
    """Particle positions on a cubic lattice filling the box ``lo..hi`` (m)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.arange(lo[k] + 0.5 * spacing, hi[k], spacing) for k in range(3)]
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([a.ravel() for a in g], 1)


def box_boundary(lo, hi, spacing: float, open_top: bool = True) -> np.ndarray:
    """Boundary particles on the walls of the box ``lo..hi`` (floor and sides, and the lid
    unless ``open_top``), on a square grid of ``spacing`` m."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    pts = []
    for axis in range(3):
        sides = [lo[axis]] if (axis == 1 and open_top) else [lo[axis], hi[axis]]
        u, v = [k for k in range(3) if k != axis]
        U, V = np.meshgrid(
            np.arange(lo[u], hi[u] + 0.5 * spacing, spacing),
            np.arange(lo[v], hi[v] + 0.5 * spacing, spacing),
            indexing="ij",
        )
        for c in sides:
            q = np.zeros((U.size, 3))
            q[:, u], q[:, v], q[:, axis] = U.ravel(), V.ravel(), c
            pts.append(q)
    return np.unique(np.concatenate(pts).round(9), axis=0)


def mesh_boundary(points, triangles, spacing: float, seed: int = 0) -> np.ndarray:
    """Boundary particles sampled evenly on a triangle mesh (an obstacle), about ``spacing`` apart."""
    import trimesh

    m = trimesh.Trimesh(np.asarray(points, float), np.asarray(triangles), process=False)
    # even sampling rejects points closer than the radius, so ask for more than will come back
    pts, _ = trimesh.sample.sample_surface_even(
        m, max(16, int(3.0 * m.area / (spacing * spacing))), radius=0.6 * spacing, seed=seed
    )
    return np.asarray(pts)


def boundary_gap(spacing: float, h: float, kernel: str = "cubic", boundary_spacing: float | None = None) -> float:
    """Distance (m) from a flat wall of Akinci boundary particles (``psi_b = rho0 / sum_k W_bk``)
    at which a fluid lattice layer of ``spacing`` reads exactly rho0: where the fluid rests.

    An Akinci layer stands in for a full fluid layer *at the wall* (its volume is normalised
    by its own in-plane sum), so the fluid settles a little more than one spacing away
    (1.10 d for the cubic spline at h = 2d, 1.16 d for poly6). Start the fluid there (put the
    boundary ``boundary_gap - spacing / 2`` outside the fluid's lattice box, see
    :func:`fluid_box_boundary`): a fluid started at d/2 reads 50% over rho0 at the wall and the
    pressure solve launches it.
    """
    bs = boundary_spacing or 0.5 * spacing
    fluid = KS.lattice_offsets(spacing, 2.0 * h)
    m = 1.0 / KS.w(kernel, np.linalg.norm(KS.lattice_offsets(spacing, h), axis=1), h).sum()
    rho_f = m * KS.w(kernel, np.linalg.norm(fluid[fluid[:, 1] >= -1e-9 * spacing], axis=1), h).sum()
    n = int(math.ceil(h / bs)) + 1
    o = np.arange(-n, n + 1) * bs
    BX, BZ = np.meshgrid(o, o, indexing="ij")
    r2 = BX**2 + BZ**2
    vb = 1.0 / KS.w(kernel, np.sqrt(r2), h).sum()
    lo, hi = 0.0, h
    for _ in range(60):  # the wall's share falls monotonically with distance: bisect
        z = 0.5 * (lo + hi)
        if rho_f + vb * KS.w(kernel, np.sqrt(r2 + z * z), h).sum() > 1.0:
            lo = z
        else:
            hi = z
    return 0.5 * (lo + hi)


def fluid_box_boundary(lo, hi, spacing: float, h: float | None = None, kernel: str = "cubic", open_top: bool = True):
    """Boundary particles (spacing / 2 apart) for a box whose fluid lattice fills ``lo..hi``
    (:func:`lattice` puts its first layer spacing / 2 inside): the walls sit
    :func:`boundary_gap` from the outermost fluid layers, where the fluid rests.
    Returns ``(points, wall_lo, wall_hi)``: the boundary and the walls' corners (m)."""
    h = 2.0 * spacing if h is None else h
    off = boundary_gap(spacing, h, kernel) - 0.5 * spacing
    wlo, whi = np.asarray(lo, float) - off, np.asarray(hi, float) + off
    return box_boundary(wlo, whi, 0.5 * spacing, open_top), wlo, whi


def calibrated_mass(spacing: float, h: float, rho0: float, kernel: str = "cubic") -> float:
    """Mass (kg) that gives an interior lattice particle exactly ``rho0``: ``rho0 / sum_j W_ij``
    over its lattice neighbours with the fluid's density kernel (for the cubic spline at
    h = 2d this is ``d^3 rho0`` to 3e-5; poly6 and Wendland C2 sum 1% and 3% off)."""
    d = KS.lattice_offsets(spacing, h)
    return rho0 / KS.w(kernel, np.linalg.norm(d, axis=1), h).sum()


class XSPH(Constraint):
    """XSPH velocity smoothing (Monaghan 1989) after each step, over ``fluid``'s
    neighbour lists and last densities: ``v_i += eps sum_j 2 m_j / (rho_i + rho_j)
    (v_j - v_i) W_ij``. It damps the particle-scale noise of WCSPH without the
    Laplacian's shear viscosity and conserves momentum; ``eps`` about 0.05-0.5.
    Add it as a constraint (after contacts): ``system.add_constraint(XSPH(fluid, 0.1))``.
    """

    kernel = K.xsph_velocity

    def __init__(self, fluid: SPHSolver, eps: float = 0.1):
        if not isinstance(fluid, SPHSolver):
            raise ValidationError("XSPH: fluid must be an SPH solver (WCSPH, PCISPH, DFSPH)")
        self.fluid = fluid
        self.eps = check_scalar("eps", eps, nonnegative=True)
        if self.eps > 1.0:
            raise ValidationError(f"XSPH: eps must be in [0, 1], got {self.eps}")

    def bind(self, model, state) -> None:
        self.v_out = wp.zeros(model.count, dtype=wp.vec3, device=model.device)

    def apply(self, model, state, dt: float) -> None:
        fl = self.fluid
        nbr, count = fl.neighbors(state)[:2]  # an empty list until the fluid has run
        parallel.launch(
            K.xsph_velocity,
            model.count,
            [
                nbr,
                count,
                state.x,
                state.v,
                model.mass,
                state.alive,
                model.inv_mass,
                fl.rho,
                fl.h,
                self.eps,
                fl.periodic,
                fl.kind,
                self.v_out,
            ],
            model.device,
            cost_ns=fl.live_fraction * COST_XSPH_NS,
        )
        wp.copy(state.v, self.v_out)


def cfl_substeps(system, fluid, frame_dt: float, cfl: float = 0.3, min_speed: float | None = None) -> int:
    """Substeps for the next ``frame_dt`` s from the CFL condition (one device read).

    Incompressible solvers (PCISPH, DFSPH: they have ``set_step``) take
    ``dt <= cfl (h / 2) / v`` with v the fastest live particle's speed (at least
    ``min_speed``, default the solver's ``max_speed``), and are set to
    ``frame_dt / n``; WCSPH keeps its acoustic CFL step :meth:`WCSPH.max_step`.
    SPlisHSPlasH adapts its step the same way (cfl 0.4 of the particle diameter)."""
    if not hasattr(fluid, "set_step"):
        return max(1, math.ceil(frame_dt / fluid.max_step()))
    v = system.velocities()[system.alive_mask()]
    vmax = max(
        float(np.sqrt((v.astype(np.float64) ** 2).sum(1)).max()) if len(v) else 0.0, min_speed or fluid.max_speed
    )
    n = max(1, math.ceil(frame_dt / (cfl * 0.5 * fluid.h / vmax)))
    fluid.set_step(frame_dt / n)
    return n


def make_fluid(
    positions,
    spacing: float,
    h: float | None = None,
    rho0: float = 1000.0,
    max_speed: float = 3.0,
    viscosity: float = 0.01,
    alpha: float = 0.2,
    boundary=None,
    boundary_spacing: float | None = None,
    periodic=None,
    cohesion: float = 0.0,
    kernel: str = "cubic",
    boundary_viscosity: float = 0.0,
    device=None,
    solver: type | None = None,
    **solver_options,
):
    """A particle system of fluid particles at ``positions`` (m) on a lattice of ``spacing``.

    Returns ``(system, fluid)``; the mass is :func:`calibrated_mass`. With
    ``periodic=(lo, hi)`` the fluid lives in that periodic box (a
    :class:`~warpanim.sim.particles.constraints.PeriodicBox` wraps the positions).
    ``solver`` is the solver class (default :class:`WCSPH`; or
    :class:`~warpanim.sim.sph.pcisph.PCISPH`, :class:`~warpanim.sim.sph.dfsph.DFSPH`);
    ``solver_options`` are its other :class:`~warpanim.sim.sph.options.SPHOptions`
    (``dt=``, ``tolerance=``, ...), refused by name where the solver has no such option.
    """
    from ..particles.system import ParticleSystem

    spacing = check_scalar("spacing", spacing, positive=True)
    h = 2.0 * spacing if h is None else check_scalar("h", h, positive=True)
    x = as_float_array("positions", positions, (None, 3))
    if len(x) == 0:
        raise ValidationError("make_fluid: no particles")
    solver = WCSPH if solver is None else solver
    if not (isinstance(solver, type) and issubclass(solver, SPHSolver)):
        raise ValidationError(f"make_fluid: solver must be WCSPH, PCISPH or DFSPH, got {solver!r}")
    options = SPHOptions(
        h=h,
        rho0=rho0,
        max_speed=max_speed,
        viscosity=viscosity,
        alpha=alpha,
        spacing=spacing,
        boundary=boundary,
        boundary_spacing=boundary_spacing,
        periodic=periodic,
        cohesion=cohesion,
        kernel=kernel,
        boundary_viscosity=boundary_viscosity,
    )
    fluid = solver(options, **solver_options)
    system = ParticleSystem(
        x, mass=calibrated_mass(spacing, h, rho0, kernel), radius=0.5 * spacing, integrator=fluid, device=device
    )
    if periodic is not None:
        from ..particles.constraints import PeriodicBox

        system.add_constraint(PeriodicBox(*periodic))
    return system, fluid
