"""Incompressible SPH: divergence-free SPH (DFSPH, Bender & Koschier 2015, 2017).

:class:`DFSPH` (alias :data:`DFSPHFluid`) is a
:class:`~warpanim.sim.core.Solver` for a fixed step ``dt``; it runs after
every force of the system is in ``state.f``. DFSPH's loop, rotated to fit the
"forces, then integrate" step:

1. neighbours, densities (fluid and boundary particles) and the factors ``D_i``;
2. the divergence-free solve: correct the current velocities until the average
   ``max(drho/dt, 0) dt / rho0`` is below ``divergence_tolerance`` (this is
   DFSPH's step 8 for the previous step's new positions);
3. the non-pressure forces already in ``state.f`` (gravity and the rest) plus
   this solver's viscosity and cohesion give predicted velocities ``v*``;
4. the constant-density solve: correct ``v*`` until the average predicted
   compression ``max(rho + dt drho*/dt - rho0, 0) / rho0`` is below
   ``tolerance`` (0.1% by default; at least ``min_iterations``);
5. the symplectic step from ``v*``: ``v = v*``, ``x += dt v*``.

Both solves test convergence on the device (as :mod:`warpanim.sim.sph.pcisph`):
a fixed sequence of launches, with the host looking at the flag every
``check_every`` passes when not captured. The last density solve's ``k``
(the warm start) is a field of the state, so a rewound state replays exactly.

Both solves use the symmetric pressure form (see
:mod:`warpanim.kernels.sim.sph.dfsph`), the fluid's kernel (``kernel=``: poly6 densities
with spiky gradients, or the cubic spline or Wendland C2 for both), and a
Jacobi relaxation of 0.5; the density solve starts from the previous step's
solution where a particle is compressed now (SPlisHSPlasH's warm start).
``p = rho^2 (sum k_density + sum k_divergence)`` is the pressure (``self.p``).
Walls are Akinci boundary particles (``psi_b = rho0 / sum W``), which hold the
fluid with no contact guard (started :func:`~warpanim.sim.sph.fluid.boundary_gap` from
them); moving ones (``move_boundary``) enter both sources through ``v_b``. On a
dam break with h = 2d it takes steps up to about ``0.3 d / v_max`` (1.5-2x
PCISPH's); :func:`~warpanim.sim.sph.fluid.cfl_substeps` adapts the step.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...kernels.sim.sph import dfsph as K
from ...kernels.sim.sph import fluid as SK
from ...validate import check_scalar
from . import smoothing as KS
from .fluid import calibrated_mass
from .model import SPHSolver

# Measured single-core cost per particle (ns), 9k-particle dam break with walls (cubic spline);
# only whether parallel.launch splits a launch depends on them.
COST_FACTOR_NS = 750.0  # dfsph_factor (with the boundary-grid query)
COST_SOURCE_NS = 140.0  # dfsph_source
COST_CORRECT_NS = 130.0  # dfsph_correct
COST_POINTWISE_NS = 8.0  # predict_velocity, force_from_velocity, pressure_from_k, warm_start_mask


def lattice_denominator(spacing: float, h: float, rho0: float, kernel: str = "cubic") -> float:
    """``sum_j |m grad W_ij|^2`` (the fluid's pressure kernel) for a particle with a full lattice
    neighbourhood, where the other term of D, ``|sum_j m grad W_ij|^2``, is 0: DFSPH's D
    for an interior particle."""
    m = calibrated_mass(spacing, h, rho0, kernel)
    d = KS.lattice_offsets(spacing, h)
    rr = np.linalg.norm(d, axis=1)
    keep = rr > 0
    g = (KS.dw(kernel, rr[keep], h) / rr[keep])[:, None] * d[keep]
    return float(((m * g) ** 2).sum())


class DFSPH(SPHSolver):
    """DFSPH (Bender & Koschier 2015, 2017) for steps of ``dt`` s. :data:`DFSPHFluid` is
    the same class.

    After each step: ``iterations`` and ``density_error`` (the density solve),
    ``divergence_iterations`` and ``divergence_error``.

    Options: an :class:`~warpanim.sim.sph.options.SPHOptions` or its names as keywords
    (every option), or positionally ``h, spacing, dt, rho0, max_speed, viscosity, alpha,
    tolerance, divergence_tolerance, max_iterations, min_iterations, warm_start,
    boundary, boundary_spacing, periodic, kernel, boundary_viscosity`` (``cohesion`` by
    keyword). ``spacing`` (m) and ``dt`` (s) are required; ``max_speed`` (m/s, the
    artificial viscosity's c) defaults to 1, ``tolerance`` (average relative density
    error) and ``divergence_tolerance`` (average ``drho/dt dt / rho0``) to 1e-3, the
    passes to 2..100, ``warm_start`` to True. Viscosity and cohesion (Akinci 2013) are
    non-pressure forces: they enter the predicted velocity ``v*`` (2015, Algorithm 1's
    ``F^adv``) before the constant-density solve.
    """

    name = "DFSPH"
    positional = (
        "h",
        "spacing",
        "dt",
        "rho0",
        "max_speed",
        "viscosity",
        "alpha",
        "tolerance",
        "divergence_tolerance",
        "max_iterations",
        "min_iterations",
        "warm_start",
        "boundary",
        "boundary_spacing",
        "periodic",
        "kernel",
        "boundary_viscosity",
    )
    defaults = {
        "max_speed": 1.0,
        "tolerance": 1e-3,
        "divergence_tolerance": 1e-3,
        "max_iterations": 100,
        "min_iterations": 2,
        "warm_start": True,
    }
    required = ("spacing", "dt")

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        o = self.options
        self.dt = float(o.dt)
        self.tolerance = float(o.tolerance)
        self.divergence_tolerance = float(o.divergence_tolerance)
        self.max_iterations, self.min_iterations = int(o.max_iterations), int(o.min_iterations)
        self.warm_start = bool(o.warm_start)
        # D never below half an interior particle's
        self.floor = 0.5 * lattice_denominator(float(o.spacing), self.h, self.rho0, o.kernel)

    def max_step(self) -> float:
        """The step this solver was built for (s)."""
        return self.dt

    def set_step(self, dt: float) -> None:
        """Change the step (s), e.g. from the CFL condition (:func:`~warpanim.sim.sph.fluid.cfl_substeps`).
        The warm start (k = p / rho^2) carries over unchanged."""
        self.dt = check_scalar("dt", dt, positive=True)

    # passes between host looks at the convergence flag (uncaptured; CUDA: a read syncs the
    # device). On the CPU the flag is read after every pass: a host view, free, and the
    # passes after convergence (which return at once) no longer cost a launch and hand-off
    check_every = 4
    divergence_in_pressure = 1.0  # weight of the divergence solve's k in the reported p

    def bind(self, model, state) -> None:
        super().bind(model, state)
        dev, n = model.device, model.count
        self.denom = wp.zeros(n, dtype=float, device=dev)
        self.k = wp.zeros(n, dtype=float, device=dev)
        # the density solve's k (its warm start) is changing data: a field of the state
        self.k_total_field = state.unique_name("dfsph") + "k_total"
        state.add(self.k_total_field, wp.zeros(n, dtype=float, device=dev))
        self.k_prev = wp.zeros(n, dtype=float, device=dev)
        self.k_div = wp.zeros(n, dtype=float, device=dev)
        self.vs = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.gb = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.gvb = wp.zeros(n, dtype=float, device=dev)
        self.grad = None  # grad W_ij per Verlet-list entry, [n, max_neighbors] (dfsph_factor)
        self._err = wp.zeros(self.max_iterations + 1, dtype=float, device=dev)
        self._err_i = wp.zeros(n, dtype=float, device=dev)  # a pass's per-particle error (converge sums it)
        self._done = wp.zeros(1, dtype=wp.int32, device=dev)
        self._report = wp.zeros(4, dtype=float, device=dev)  # density (passes, error), divergence (passes, error)
        self._no_done = wp.zeros(1, dtype=wp.int32, device=dev)
        self._report_density = wp.zeros(2, dtype=float, device=dev)
        self._report_div = wp.zeros(2, dtype=float, device=dev)

    @property
    def k_total(self) -> wp.array:
        """The last density solve's summed k (``p / rho^2``, m^5/(kg s^2)) in the bound state."""
        return getattr(self._state, self.k_total_field)

    iterations = property(lambda self: int(self._report.numpy()[0]), doc="density-solve passes of the last step")
    density_error = property(lambda self: float(self._report.numpy()[1]), doc="the last step's average density error")
    divergence_iterations = property(
        lambda self: int(self._report.numpy()[2]), doc="divergence-solve passes of the last step"
    )
    divergence_error = property(
        lambda self: float(self._report.numpy()[3]), doc="the last step's average divergence error"
    )

    def _solve(self, model, state, v, density_mode: bool, tolerance: float, k_total, warm: bool, report) -> None:
        """Correct ``v`` until the average error is below ``tolerance``; ``k_total`` sums the
        k applied; ``report`` (2 floats) gets the passes and the final error. With
        ``warm``, last step's ``k_total`` is first applied once where a particle is
        compressed now."""
        dev, n, dt = model.device, model.count, self.dt
        nbr, count = self.neighbors(state)[:2]

        def source(slot: int, done) -> None:  # k and the error sum for slot
            parallel.launch(
                K.dfsph_source,
                n,
                [
                    nbr,
                    count,
                    self.grad,
                    v,
                    model.mass,
                    state.alive,
                    self.gb,
                    self.gvb,
                    self.rho,
                    self.denom,
                    self.rho0,
                    dt,
                    int(density_mode),
                    20,
                    self.k,
                    self._err,
                    self._err_i,
                    1 - self._serial,
                    slot,
                    done,
                ],
                dev,
                cost_ns=self._live_frac * COST_SOURCE_NS,
            )

        def correct(done) -> None:  # v -= dt (...) with k; k_total += k
            parallel.launch(
                K.dfsph_correct,
                n,
                [
                    nbr,
                    count,
                    self.grad,
                    model.mass,
                    state.alive,
                    model.inv_mass,
                    self.gb,
                    self.k,
                    dt,
                    v,
                    k_total,
                    done,
                ],
                dev,
                cost_ns=self._live_frac * COST_CORRECT_NS,
            )

        self._err.zero_()
        self._done.zero_()
        if warm:
            wp.copy(self.k_prev, k_total)
            source(0, self._no_done)
            parallel.launch(K.warm_start_mask, n, [self.k_prev, self.k, self.k], dev, cost_ns=COST_POINTWISE_NS)
            k_total.zero_()
            correct(self._no_done)
            self._err.zero_()
        else:
            k_total.zero_()
        scale = (1.0 if density_mode else dt) / self.rho0
        capturing = wp.get_device(dev).is_capturing
        every = 1 if self._serial else self.check_every
        for it in range(self.max_iterations):
            source(it, self._done)
            wp.launch(  # one thread: the pass's error sum (serial on the CPU, see kernels.sph.converge)
                SK.converge,
                1,
                inputs=[self._err, it, *self._converge_args(state, self._err_i), scale, tolerance]
                + [self.min_iterations, 0],
                outputs=[self._done, report],
                device=dev,
            )
            correct(self._done)
            if not capturing and (it + 1) % every == 0 and self._done.numpy()[0]:
                break

    def step(self, model, state, dt: float) -> None:
        """Divergence-free and constant-density solves, then the symplectic step from ``v*``."""
        dev, n, dt = model.device, model.count, self.dt
        self.update_density(model, state)
        nbr, count = self.neighbors(state)[:2]
        bgrid, xb, psi, ub = self._boundary_args()
        if self.grad is None or self.grad.shape != nbr.shape:  # the list's rows may have grown
            self.grad = wp.zeros(nbr.shape, dtype=wp.vec3, device=dev)
        parallel.launch(
            K.dfsph_factor,
            n,
            [
                self.grid.id,
                nbr,
                count,
                state.x,
                model.mass,
                state.alive,
                bgrid,
                xb,
                self.vb if ub else self._no_xb,
                psi,
                ub,
                self.h,
                self.floor,
                self.periodic,
                self.kind,
                self.neighbors(state).near,
                self.denom,
                self.gb,
                self.gvb,
                self.grad,
            ],
            dev,
            cost_ns=self._live_frac * COST_FACTOR_NS,
        )
        self._count_live(model, state)
        # 2. divergence-free velocities at the current positions
        self._solve(model, state, state.v, False, self.divergence_tolerance, self.k_div, False, self._report_div)
        # 3. non-pressure forces (state.f has the system's forces) and viscosity -> v*
        self.non_pressure_forces(model, state)  # viscosity, cohesion, boundary friction
        parallel.launch(K.predict_velocity, n, [state.v, state.f, model.inv_mass, dt, self.vs], dev, COST_POINTWISE_NS)
        # 4. constant density
        self._solve(
            model,
            state,
            self.vs,
            True,
            self.tolerance,
            getattr(state, self.k_total_field),
            self.warm_start,
            self._report_density,
        )
        wp.copy(self._report, self._report_density, dest_offset=0, count=2)
        wp.copy(self._report, self._report_div, dest_offset=2, count=2)
        # 5. the force that lands the symplectic step on v*
        parallel.launch(
            K.force_from_velocity,
            n,
            [state.v, self.vs, model.mass, model.inv_mass, dt, state.f],
            dev,
            COST_POINTWISE_NS,
        )
        parallel.launch(
            K.pressure_from_k,
            n,
            [self.rho, getattr(state, self.k_total_field), self.k_div, self.divergence_in_pressure, self.p],
            dev,
            cost_ns=COST_POINTWISE_NS,
        )
        self._report_reactions(model, state, getattr(state, self.k_total_field), self.k_div, 1.0)
        self.integrate(model, state, self.dt)


DFSPHFluid = DFSPH
