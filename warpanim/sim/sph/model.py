"""The fluid model every SPH solver shares (:class:`SPHSolver`).

One model, three solvers. :class:`SPHSolver` is the shared fluid model: its options
(:class:`~warpanim.sim.sph.options.SPHOptions`, checked once), the boundary particles
(:class:`~warpanim.sim.sph.boundary.SPHBoundary`, ``fluid.boundary``), the Verlet list
(named fields of the system's state, :meth:`SPHSolver.neighbors`, :class:`VerletList`),
densities and pressures, and the passes the solvers share (densities, viscosity, cohesion,
boundary forces, the colour field). :class:`~warpanim.sim.sph.wcsph.WCSPH` (alias
``SPHFluid``), :class:`~warpanim.sim.sph.pcisph.PCISPH` and
:class:`~warpanim.sim.sph.dfsph.DFSPH` are its solvers; each takes the same options (or
refuses one by name), so no solver forwards another's arguments. Components of other
domains (XSPH, the rigid coupling) use only this public surface.

Neighbours come from a Verlet list: one ``wp.HashGrid`` query within ``h + skin``, reused
until some particle has moved half the skin (the list grows rather than drop a
neighbour). Walls and obstacles are Akinci 2012 boundary particles with
``psi_b = rho0 / sum_k W_bk``.

CPU threads (:mod:`warpanim.parallel`): every per-particle pass (densities, pressures, pair and boundary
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
import warnings
from typing import Any, NamedTuple

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.sph import common as KC
from ...kernels.sim.sph import fluid as K
from ...kernels.sim.sph import neighbors as KN
from ...validate import as_float_array, check_vec3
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
COST_SPLAT_NS = 300.0  # splat_field, per grid node
BLOCK = 256  # particles per block of the blocked reductions (max displacement, rigid reactions)
COST_DISP_NS = 8.0 * BLOCK  # max_displacement_blocks, per block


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
            raise ValidationError("SPH update_boundary_volumes: this fluid has no boundary particles")
        self.boundary.update_volumes(first, count)

    def move_boundary(self, positions, velocities=None) -> None:
        """Move the boundary particles (a moving wall, a rigid body) to ``positions`` (m) with
        ``velocities`` (m/s, default 0), each shaped like the boundary given at construction
        (:meth:`SPHBoundary.move`). The boundary grid is rebuilt, and the volumes psi_b of
        the particles that moved are recomputed where they now stand. The velocities enter
        DFSPH's divergence and density sources ``(v_i - v_b) . grad W_ib`` and the boundary
        friction. From then on the fluid treats its boundary as moving (:attr:`moving_boundary`)."""
        if self.boundary is None:
            raise ValidationError("SPH move_boundary: this fluid has no boundary particles")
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
