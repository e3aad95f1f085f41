"""Smoothed-particle hydrodynamics: a weakly compressible fluid (WCSPH) on a particle system.

(CSE169 review, "Particle fluids"; Müller, Charypar & Gross 2003; Becker &
Teschner 2007 for the Tait equation.) :class:`SPHFluid` (alias :data:`WCSPH`)
is a :class:`~warpanim.sim.core.Solver` of a particle system: each step, after
the other forces (gravity and the rest) are in ``state.f``, it updates a ``wp.HashGrid``, computes densities and Tait pressures
``p = B ((rho/rho0)^7 - 1)`` with ``B = rho0 c^2 / 7``, then the symmetric
pressure force and Laplacian viscosity. Neighbours come from a Verlet list:
one ``wp.HashGrid`` query within ``h + skin``, reused until some particle has
moved half the skin (the list grows rather than drop a neighbour). The speed of sound c is chosen from
the largest expected speed (``c = 10 v_max``, so density errors stay near
1%), and :meth:`SPHFluid.max_step` is the CFL step ``0.4 (h/2) / (c + v_max)``.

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

CPU threads (issue 16): every per-particle pass (densities, pressures, pair and boundary
forces, XSPH, the colour field, the Verlet list through
:func:`~warpanim.sim.sph.neighbors.verlet_lists`, and the PCISPH/DFSPH passes) goes through
:func:`warpanim.parallel.launch` and splits over host threads; each writes only its own
particle's slots, so results are bit-identical for any thread count. No reduction shares a
slot across threads: the largest displacement is a max over fixed blocks of particles, the
pressure solves' error sums are one thread's serial sum in ``converge`` (the old order, the
same bits), rigid reactions are per-block partial sums (:mod:`warpanim.sim.coupling.sph_rigid`).
The HashGrid builds (Warp's native code) stay on one thread. Particles that had no boundary
particle within ``h + skin`` at the last list build skip the boundary-grid queries until
the next (exact: they would add nothing), unless the boundary moves.
"""

from __future__ import annotations

import inspect
import math
import warnings
from typing import Any, NamedTuple

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.sph import common as KC
from ...kernels.sim.sph import fluid as K
from ...kernels.sim.sph import neighbors as KN
from ...validate import as_float_array, check_scalar, check_vec3
from ..core import Constraint
from ..particles.integrators import SymplecticEuler
from . import smoothing as KS
from .boundary import COST_BOUNDARY_NS, SPHBoundary
from .neighbors import verlet_lists
from .options import FIELDS, SOLVER_OPTIONS, SPHOptions, resolve

# Measured single-core cost per launched element (ns) on the 2-core build machine (the
# 9k-particle dam break with walls of scripts/bench.py pcisph_cost, cubic spline; the pair
# passes' cost grows with the neighbour count); they only decide whether parallel.launch
# splits a launch (the Verlet list: neighbors.COST_VERLET_NS).
COST_DENSITY_NS = 200.0  # density_pressure_list
COST_FORCES_NS = 300.0  # pressure_viscosity_list
COST_XSPH_NS = 400.0  # xsph_velocity
COST_SPLAT_NS = 300.0  # splat_field, per grid node
BLOCK = 256  # particles per block of the blocked reductions (max displacement, rigid reactions)
COST_DISP_NS = 8.0 * BLOCK  # max_displacement_blocks, per block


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


def neighbor_count(spacing: float, h: float) -> int:
    """Neighbours (self included) of an interior lattice particle within h."""
    return len(KS.lattice_offsets(spacing, h))


def _signature(solver) -> inspect.Signature:
    """``solver(...)``'s signature for help(): its positional options, then the others by keyword."""
    P = inspect.Parameter
    defaults = {f: getattr(SPHOptions, f, P.empty) for f in FIELDS} | {"h": P.empty}
    defaults |= {k: v for k, v in solver.defaults.items()}
    for k in solver.required:
        defaults[k] = P.empty
    params = [P("self", P.POSITIONAL_OR_KEYWORD)]
    params += [P(k, P.POSITIONAL_OR_KEYWORD, default=defaults[k]) for k in solver.positional]
    taken = set(solver.positional) | {k for k, users in SOLVER_OPTIONS.items() if solver.name not in users}
    params += [P(k, P.KEYWORD_ONLY, default=defaults[k]) for k in FIELDS if k not in taken]
    params.append(P("options", P.KEYWORD_ONLY, default=None))
    return inspect.Signature(params)


class VerletList(NamedTuple):
    """A fluid's Verlet list in a state (the arrays, or with :attr:`SPHSolver.fields` their
    field names): ``nbr`` ``[n, max_neighbors]`` neighbour indices within ``h + skin``,
    ``count`` ``[n]`` how many of a row are used, ``x_ref`` ``[n]`` the positions (m) at the
    last build, ``valid`` ``[1]`` 1 once built, ``near`` ``[n]`` 1 where a boundary particle
    may come within h before the next build."""

    nbr: Any
    count: Any
    x_ref: Any
    valid: Any
    near: Any


class SPHSolver(SymplecticEuler):
    """The fluid model every SPH solver shares, and the symplectic step they end with.

    What it holds: the checked :class:`~warpanim.sim.sph.options.SPHOptions`
    (:attr:`options`), the boundary particles (:attr:`boundary`, an
    :class:`~warpanim.sim.sph.boundary.SPHBoundary`, or None), the Verlet list (fields of
    the system's state, :meth:`neighbors`, so a rewound state replays bit-identically),
    each particle's density ``rho`` (kg/m^3) and pressure ``p`` (Pa) after a step, and the
    passes the solvers share: densities (Muller 2003 eq. 3, plus Akinci 2012 eq. 6 for the
    boundary), viscosity (Muller 2003 eq. 14, and Monaghan's artificial viscosity) and
    cohesion (Akinci 2013 eq. 1) over the list, boundary friction, the colour field.
    :class:`WCSPH`, :class:`~warpanim.sim.sph.pcisph.PCISPH` and
    :class:`~warpanim.sim.sph.dfsph.DFSPH` add their pressures.

    A solver is built as ``Solver(options)`` (an :class:`SPHOptions`), ``Solver(**options)``
    (the same names), ``Solver(options, **changes)``, or with its historical positional
    order (:attr:`positional`). Options left None take :attr:`defaults`; options that the
    solver does not use are refused by name (:func:`~warpanim.sim.sph.options.resolve`).
    """

    graph_safe = False  # the HashGrid rebuild is not captured
    name = "SPH"
    positional: tuple = ("h",)
    defaults: dict = {}
    required: tuple = ()

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        cls.__init__.__signature__ = _signature(cls)

    def __init__(self, *args, **kw):
        o = self.options = resolve(type(self), args, kw)
        self.h = float(o.h)
        self.kernel_name = o.kernel  # (self.kernel is the integrator's launch kernel)
        self.kind = KS.kernel_kind(o.kernel)
        pts = None if o.boundary is None else as_float_array("boundary", o.boundary, (None, 3))
        self.boundary = SPHBoundary(pts, o.boundary_viscosity) if pts is not None and len(pts) else None
        self.nu_b = (
            self.boundary.friction if self.boundary is not None else float(np.max(o.boundary_viscosity, initial=0.0))
        )
        self.cohesion = float(o.cohesion)
        self.rho0 = float(o.rho0)
        self.max_speed = float(o.max_speed)
        self.mu = float(o.viscosity)
        self.alpha = float(o.alpha)
        self.skin = float(o.skin) * self.h
        self.max_neighbors = int(o.max_neighbors)
        self.rebuilds = 0
        # the live particles' share, and the live particles' share near a boundary (CPU: read
        # each step and at each list build), scale the passes' costs for parallel.launch: an
        # emitter's unborn particles and particles far from the walls cost next to nothing
        self._live_frac = self._near_frac = 1.0
        # callables (model, state, k1, k2, w2, x) told each step's applied p / rho^2 = k1 + w2 k2
        # before the positions move: moving boundaries' reactions (sph_rigid.RigidBoundary)
        self.reactions: list = []
        self.periodic = KC.Periodic()
        self.periodic.on = 0
        self.periodic.size = self.periodic.inv = self.periodic.lo = wp.vec3(0.0)
        if o.periodic is not None:
            lo, hi = (np.asarray(check_vec3(n, c), float) for n, c in zip(("periodic lo", "periodic hi"), o.periodic))
            size = hi - lo
            self.periodic.on = 1
            self.periodic.size, self.periodic.inv, self.periodic.lo = (
                wp.vec3(*size),
                wp.vec3(*(1.0 / size)),
                wp.vec3(*lo),
            )
        self.gamma = 1.0  # Akinci 2012: psi_b = rho0 / sum_k W_bk, uncalibrated
        self.c = 10.0 * self.max_speed
        self.B = self.rho0 * self.c**2 / 7.0
        self.fields = None  # the Verlet list's state field names, once bound
        if o.spacing is not None:
            nn = neighbor_count(float(o.spacing), self.h)
            if nn < 20:
                warnings.warn(
                    f"SPH: spacing {o.spacing:g} m with h {self.h:g} m gives {nn} neighbours per particle (want about 20 or more); use h ~ 2 x spacing",
                    stacklevel=3,
                )

    def kernels(self) -> list:
        return [*super().kernels(), K.density_pressure_list, K.pressure_viscosity_list, KN.verlet_lists]

    @property
    def moving_boundary(self) -> bool:
        """True once the boundary particles move (:meth:`move_boundary`, a RigidBoundary):
        then every particle queries the boundary grid each step (kernels.sph.boundary_near)."""
        return self.boundary is not None and self.boundary.moving

    @moving_boundary.setter
    def moving_boundary(self, value: bool) -> None:
        if self.boundary is not None:
            self.boundary.moving = bool(value)

    # the boundary's device arrays, read-only, under their old names (None without a boundary)
    xb = property(lambda self: None if self.boundary is None else self.boundary.x, doc="boundary positions (m)")
    vb = property(lambda self: None if self.boundary is None else self.boundary.v, doc="boundary velocities (m/s)")
    psi = property(lambda self: None if self.boundary is None else self.boundary.psi, doc="boundary volumes (kg)")
    nub = property(lambda self: None if self.boundary is None else self.boundary.nu, doc="boundary friction (m^2/s)")
    bgrid = property(lambda self: None if self.boundary is None else self.boundary.grid, doc="the boundary's grid")

    @property
    def live_fraction(self) -> float:
        """The share of live particles at the last density pass (CPU; 1 on CUDA): scales
        the launch costs of components that run over the fluid (XSPH, body reactions)."""
        return self._live_frac

    def bind(self, model, state) -> None:
        super().bind(model, state)
        dev, n = model.device, model.count
        dim = max(8, int(round(n ** (1 / 3))))
        self.grid = wp.HashGrid(dim, dim, dim, device=dev)
        self.rho = wp.zeros(n, dtype=float, device=dev)
        self.p = wp.zeros(n, dtype=float, device=dev)
        self.p_over_rho2 = wp.zeros(n, dtype=float, device=dev)
        # the Verlet list is changing data: it lives in the state, so a rewound state
        # carries the list it was built with and replays bit-identically
        name = state.unique_name("sph")
        self.fields = VerletList(*(name + k for k in ("nbr", "nbr_count", "x_ref", "list_valid", "boundary_near")))
        state.add(self.fields.nbr, wp.zeros((n, self.max_neighbors), dtype=wp.int32, device=dev))
        state.add(self.fields.count, wp.zeros(n, dtype=wp.int32, device=dev))
        state.add(self.fields.x_ref, wp.zeros(n, dtype=wp.vec3, device=dev))
        state.add(self.fields.valid, wp.zeros(1, dtype=wp.int32, device=dev))
        # 1 where a boundary particle may be within h (kernels.sph.boundary_near), with the list
        state.add(self.fields.near, wp.ones(n, dtype=wp.int32, device=dev))
        self._state = state
        self._need = wp.zeros(n, dtype=wp.int32, device=dev)  # verlet_lists' per-row overflow
        self._disp = wp.zeros(1, dtype=float, device=dev)
        self._blocks = (n + BLOCK - 1) // BLOCK
        self._disp_blocks = wp.zeros(max(self._blocks, 1), dtype=float, device=dev)
        self._serial = int(wp.get_device(dev).is_cpu)  # converge sums the errors itself (kernels.sph.converge)
        self._live = wp.zeros(1, dtype=wp.int32, device=dev)
        self._no_xb = wp.zeros(1, dtype=wp.vec3, device=dev)  # placeholders for kernels without boundary particles
        self._no_psi = wp.zeros(1, dtype=float, device=dev)
        if self.boundary is not None:
            self.boundary.bind(self.h, self.gamma * self.rho0, self.kind, dev)

    def neighbors(self, state=None) -> VerletList:
        """The Verlet list's arrays in ``state`` (default the state this solver was bound to);
        the rows are empty until the fluid has run a step."""
        state = self._state if state is None else state
        return VerletList(*(getattr(state, f) for f in self.fields))

    # the neighbour list of the state this solver was bound to (for queries and XSPH)
    nbr = property(lambda self: self.neighbors().nbr)
    nbr_count = property(lambda self: self.neighbors().count)

    def update_boundary_volumes(self, first: int = 0, count: int | None = None) -> None:
        """Recompute the volumes ``psi_b = gamma rho0 / sum_k W_bk`` (Akinci 2012 eq. 4) of
        boundary particles ``first .. first + count`` (default all) from every boundary
        particle where it stands now (:meth:`SPHBoundary.update_volumes`). Moving boundaries
        call it each step, as SPlisHSPlasH recomputes its dynamic and animated bodies'
        volumes (in its ``TimeStep``): a body that leaves a wall gets back its isolated
        volume, and one that nears another loses the share the other now covers."""
        if self.boundary is None:
            raise ValidationError("SPHFluid.update_boundary_volumes: this fluid has no boundary particles")
        self.boundary.update_volumes(first, count)

    def move_boundary(self, positions, velocities=None) -> None:
        """Move the boundary particles (a moving wall, a rigid body) to ``positions`` (m) with
        ``velocities`` (m/s, default 0), each shaped like the boundary given at construction
        (:meth:`SPHBoundary.move`). The boundary grid is rebuilt, and the volumes psi_b of
        the particles that moved are recomputed where they now stand. The velocities enter
        DFSPH's divergence and density sources ``(v_i - v_b) . grad W_ib`` and the boundary
        friction. From then on the fluid treats its boundary as moving (:attr:`moving_boundary`)."""
        if self.boundary is None:
            raise ValidationError("SPHFluid.move_boundary: this fluid has no boundary particles")
        self.boundary.move(positions, velocities)

    def _neighbors(self, model, state) -> None:
        """Rebuild the Verlet list when any particle has moved more than half the skin
        (one device read a step: the largest displacement).

        On the CPU the largest displacement is a max over fixed blocks of particles
        (:func:`~warpanim.kernels.sim.sph.fluid.max_displacement_blocks`, split over host threads);
        on CUDA one ``wp.atomic_max`` slot. The list itself is
        :func:`~warpanim.sim.sph.neighbors.verlet_lists` (split over host threads; the same rows
        as the single-threaded ``build_neighbor_list``)."""
        dev = model.device
        nbr, count, x_ref, valid, near = self.neighbors(state)
        if self._serial:
            parallel.launch(
                K.max_displacement_blocks,
                self._blocks,
                [BLOCK, state.x, x_ref, state.alive, self.periodic, valid, self._disp_blocks],
                dev,
                cost_ns=COST_DISP_NS,
            )
            disp = float(self._disp_blocks.numpy()[: self._blocks].max())  # a view of host memory
        else:
            self._disp.zero_()
            wp.launch(
                KN.max_displacement,
                model.count,
                inputs=[state.x, x_ref, state.alive, self.periodic, valid],
                outputs=[self._disp],
                device=dev,
            )
            disp = float(self._disp.numpy()[0])
        if disp < 0.5 * self.skin:
            if self.moving_boundary:
                near.fill_(1)
            return
        radius = self.h + self.skin
        while True:
            self.grid.build(state.x, radius)
            need = verlet_lists(
                self.grid, state.x, state.alive, radius, nbr, count, x_ref, self.periodic, self._need, dev
            )
            if need == 0:
                break
            self.max_neighbors = int(need * 1.25) + 8  # grow and redo: no neighbour is ever dropped
            nbr = wp.zeros((model.count, self.max_neighbors), dtype=wp.int32, device=dev)
            state.replace(self.fields.nbr, nbr)
        if self.boundary is not None:
            if self.moving_boundary:
                near.fill_(1)
                self._near_frac = self._live_frac
            else:  # which particles may meet a boundary particle before the next rebuild
                parallel.launch(
                    K.boundary_near,
                    model.count,
                    [self.grid.id, self.boundary.grid.id, self.boundary.x, state.x, state.alive, radius, near],
                    dev,
                    cost_ns=self._live_frac * COST_BOUNDARY_NS,
                )
                if self._serial:
                    self._near_frac = float(np.count_nonzero(near.numpy())) / max(model.count, 1)
        valid.fill_(1)
        self.rebuilds += 1

    def update_density(self, model, state) -> None:
        """Densities and pressures (also refreshes the hash grid for :meth:`color_field`)."""
        if self._serial:  # a view of host memory: the share of live particles (for the launch costs)
            self._live_frac = float(np.count_nonzero(state.alive.numpy())) / max(model.count, 1)
        self._neighbors(model, state)
        nbr, count = self.neighbors(state)[:2]
        parallel.launch(
            K.density_pressure_list,
            model.count,
            [nbr, count, state.x, model.mass, state.alive, self.h, self.rho0, self.B]
            + [self.rho, self.p, self.p_over_rho2, self.periodic, self.kind],
            model.device,
            cost_ns=self._live_frac * COST_DENSITY_NS,
        )
        b = self.boundary
        if b is not None:  # walls and obstacles add their share (Akinci 2012)
            parallel.launch(
                K.boundary_density,
                model.count,
                [self.grid.id, b.grid.id, b.x, b.psi, state.x, state.alive, self.h, self.rho0, self.B]
                + [self.kind]
                + [self.neighbors(state).near, self.rho, self.p, self.p_over_rho2],
                model.device,
                cost_ns=self._near_frac * COST_BOUNDARY_NS,
            )

    def _boundary_args(self) -> list:
        """``[grid id, positions, psi, use]`` of the boundary particles for the kernels
        (placeholders with ``use = 0`` when there are none)."""
        b = self.boundary
        if b is not None:
            return [b.grid.id, b.x, b.psi, 1]
        return [0, self._no_xb, self._no_psi, 0]

    def boundary_forces(self, model, state) -> None:
        """Akinci 2012's boundary pressure (from ``p_over_rho2``) and friction into ``state.f``."""
        b = self.boundary
        if b is None:
            return
        parallel.launch(
            K.boundary_pressure,
            model.count,
            [
                self.grid.id,
                b.grid.id,
                b.x,
                b.v,
                b.psi,
                state.x,
                state.v,
                model.mass,
                state.alive,
                self.rho,
                self.p_over_rho2,
                self.h,
                b.nu,
                self.nu_b > 0.0,
                self.kind,
                self.neighbors(state).near,
                state.f,
            ],
            model.device,
            cost_ns=self._near_frac * COST_BOUNDARY_NS,
        )

    def _pair_forces(self, model, state) -> None:
        """Add the pressure (from ``p_over_rho2``), viscosity and cohesion forces over the
        Verlet list to ``state.f``; solvers that find their own pressures zero
        ``p_over_rho2`` first, which leaves viscosity and cohesion."""
        nbr, count = self.neighbors(state)[:2]
        parallel.launch(
            K.pressure_viscosity_list,
            model.count,
            [
                nbr,
                count,
                state.x,
                state.v,
                model.mass,
                state.alive,
                self.rho,
                self.p_over_rho2,
                self.h,
                self.mu,
                self.alpha * self.c * self.h,
                state.f,
                self.periodic,
                self.cohesion,
                self.rho0,
                self.kind,
            ],
            model.device,
            cost_ns=self._live_frac * COST_FORCES_NS,
        )

    def _count_live(self, model, state) -> None:
        """The live particles for the pressure solves' average error: on CUDA (a true atomic);
        on the CPU :func:`~warpanim.kernels.sim.sph.fluid.converge` counts them in its serial sum."""
        if self._serial:
            return
        self._live.zero_()
        wp.launch(K.count_live, model.count, inputs=[state.alive, self._live], device=model.device)

    def _converge_args(self, state, err) -> list:
        """``converge``'s ``[live, err, alive, serial]`` (see :func:`~warpanim.kernels.sim.sph.fluid.converge`)."""
        return [self._live, err, state.alive, self._serial]

    def non_pressure_forces(self, model, state) -> None:
        """The pair forces without pressure (viscosity and cohesion over the Verlet list) and
        the boundary friction into ``state.f``: the non-pressure forces of the pressure
        solves (PCISPH's ``F^{v,g,ext}``, DFSPH's ``F^adv``). Leaves ``p_over_rho2`` zero."""
        self.p_over_rho2.zero_()  # viscosity and cohesion only: pressures come from the solve
        self._pair_forces(model, state)
        if self.nu_b > 0.0:  # boundary friction (p_over_rho2 = 0: no boundary pressure here)
            self.boundary_forces(model, state)

    def _report_reactions(self, model, state, k1, k2=None, w2: float = 0.0, x=None) -> None:
        """Hand this step's applied ``p / rho^2 = k1 + w2 k2`` to :attr:`reactions`, with the
        fluid positions ``x`` the boundary force was evaluated at (default ``state.x``;
        PCISPH's predicted positions)."""
        for react in self.reactions:
            react(model, state, k1, k1 if k2 is None else k2, w2, state.x if x is None else x)

    def color_field(self, model, state, origin, spacing: float, shape) -> wp.array:
        """The colour field on a grid (for :func:`warpanim.sim.geometry.surface.marching_cubes`, level 0.5)."""
        self.grid.build(state.x, self.h)
        field = wp.zeros(tuple(int(s) for s in shape), dtype=float, device=model.device)
        parallel.launch(
            K.splat_field,
            field.shape,
            [
                self.grid.id,
                state.x,
                model.mass,
                self.rho,
                state.alive,
                self.h,
                wp.vec3(*map(float, origin)),
                float(spacing),
                self.kind,
                field,
            ],
            model.device,
            cost_ns=COST_SPLAT_NS,
        )
        return field


class WCSPH(SPHSolver):
    """The weakly compressible solver (Muller, Charypar & Gross 2003; Becker & Teschner
    2007): each step, after the other forces (gravity and the rest) are in ``state.f``, the
    densities, Tait pressures ``p = B ((rho/rho0)^7 - 1)`` with ``B = rho0 c^2 / 7`` and
    ``c = 10 max_speed``, then the symmetric pressure force (Muller 2003 eq. 10), the
    Laplacian and artificial viscosity, the cohesion and the Akinci 2012 boundary forces,
    and a symplectic Euler step. Give it to a system as its solver
    (``ParticleSystem(x, integrator=WCSPH(...))``, ``system.set_solver(...)``, or
    :func:`make_fluid`). After a step, ``rho`` and ``p`` hold each particle's density
    (kg/m^3) and pressure (Pa). :data:`SPHFluid` is the same class.

    Options: an :class:`~warpanim.sim.sph.options.SPHOptions` or its names as keywords
    (every fluid-model option; the pressure-solve options ``dt``, ``tolerance``, ... are
    refused), or positionally ``h, rho0, max_speed, viscosity, alpha, spacing, skin,
    max_neighbors, boundary, boundary_spacing, periodic, cohesion, kernel,
    boundary_viscosity``. ``max_speed`` defaults to 3 m/s.
    """

    name = "WCSPH"
    positional = (
        "h",
        "rho0",
        "max_speed",
        "viscosity",
        "alpha",
        "spacing",
        "skin",
        "max_neighbors",
        "boundary",
        "boundary_spacing",
        "periodic",
        "cohesion",
        "kernel",
        "boundary_viscosity",
    )
    defaults = {"max_speed": 3.0}

    def max_step(self) -> float:
        """CFL step ``0.4 (h / 2) / (c + v_max)`` (s): the 0.4 of Becker & Teschner is for the
        smoothing length, half of this support radius."""
        return 0.2 * self.h / (self.c + self.max_speed)

    def pressure_forces(self, model, state) -> None:
        """WCSPH: densities, Tait pressures, and the pair and boundary forces into ``state.f``."""
        self.update_density(model, state)
        self._pair_forces(model, state)
        self.boundary_forces(model, state)

    def step(self, model, state, dt: float) -> None:
        """One WCSPH step: the pressure and viscosity forces join the others in ``state.f``,
        then symplectic Euler (with the fused planes, ageing and the NaN check)."""
        self.pressure_forces(model, state)
        self._report_reactions(model, state, self.p_over_rho2)
        self.integrate(model, state, dt)


SPHFluid = WCSPH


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
            raise ValidationError("XSPH: fluid must be an SPH solver (SPHFluid, PCISPHFluid, DFSPHFluid)")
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
    ``frame_dt / n``; WCSPH keeps its acoustic CFL step :meth:`SPHFluid.max_step`.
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
