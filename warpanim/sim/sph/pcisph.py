"""Incompressible SPH: predictive-corrective pressure (PCISPH, Solenthaler & Pajarola 2009).

:class:`PCISPH` (alias :data:`PCISPHFluid`) is a
:class:`~warpanim.sim.core.Solver` for a fixed step ``dt``: it takes
``state.f`` (gravity and every other force of the system) plus its own
viscosity (Laplacian and artificial, as :class:`~warpanim.sim.sph.wcsph.WCSPH`) and cohesion
as the non-pressure forces. Then, starting from zero pressure each step, it
predicts positions, measures the predicted compression (fluid and boundary
particles), raises pressures by ``delta * error`` and recomputes the
pressure forces, until the average density error is below ``tolerance``
(0.1% by default) or ``max_iterations`` pass (at least ``min_iterations``),
then takes the symplectic step. The convergence test runs on the device (one
thread after each pass sets a flag that makes the remaining passes return at
once), so the loop is a fixed sequence of launches that a graph can capture;
uncaptured, the host looks at the flag every ``check_every`` passes to stop early.

``delta = -1 / (beta (-sum grad W_rho . sum grad W_p - sum grad W_rho . grad W_p))`` with
``beta = 2 (dt m / rho0)^2``, evaluated once for a full lattice neighbourhood;
``W_rho`` is the density kernel (poly6 for ``kernel="muller"``) and ``W_p`` the
pressure kernel (spiky); the cubic spline and Wendland C2 use one kernel for both.
Walls are Akinci boundary particles (:func:`~warpanim.sim.sph.fluid.fluid_box_boundary`),
in the predicted density and the pressure force; they hold a resting column
with no contact guard.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...kernels.sim.sph import fluid as K
from ...kernels.sim.sph import pcisph as KP
from ...validate import check_scalar
from . import smoothing as KS
from .fluid import calibrated_mass
from .model import SPHSolver

# Measured single-core cost per particle (ns), 9k-particle dam break with walls (cubic spline);
# only whether parallel.launch splits a launch depends on them.
COST_PREDICT_NS = 10.0  # pcisph_predict, add_vec3
COST_CORRECT_NS = 600.0  # pcisph_correct (fluid and boundary density)
COST_FORCE_NS = 650.0  # pcisph_pressure_force


def pcisph_delta(spacing: float, h: float, rho0: float, dt: float, kernel: str = "cubic") -> float:
    """PCISPH's pressure-correction factor for a particle with a full lattice neighbourhood
    (Solenthaler & Pajarola 2009 eq. 8), with the density kernel's and the pressure
    kernel's gradients of ``kernel``."""
    m = calibrated_mass(spacing, h, rho0, kernel)
    d = KS.lattice_offsets(spacing, h)
    rr = np.linalg.norm(d, axis=1)
    keep = rr > 0
    d, rr = d[keep], rr[keep]
    g_p = (KS.dw(kernel, rr, h) / rr)[:, None] * d
    g_rho = (KS.dw_density(kernel, rr, h) / rr)[:, None] * d
    beta = 2.0 * (dt * m / rho0) ** 2
    return -1.0 / (beta * (-(g_rho.sum(0) @ g_p.sum(0)) - (g_rho * g_p).sum()))


class PCISPH(SPHSolver):
    """PCISPH (Solenthaler & Pajarola 2009) for steps of ``dt`` s; ``iterations`` and
    ``density_error`` report the last step. :data:`PCISPHFluid` is the same class.

    Options: an :class:`~warpanim.sim.sph.options.SPHOptions` or its names as keywords
    (every fluid-model option, with ``dt``, ``tolerance``, ``max_iterations`` and
    ``min_iterations``; ``divergence_tolerance`` and ``warm_start`` are DFSPH's and
    refused), or positionally ``h, spacing, dt, rho0, max_speed, viscosity, alpha,
    tolerance, max_iterations, min_iterations, boundary, boundary_spacing, periodic,
    cohesion, kernel, boundary_viscosity``. ``spacing`` (m) and ``dt`` (s) are required;
    ``max_speed`` (m/s, only the artificial viscosity's c = 10 v_max) defaults to 1,
    ``tolerance`` (average relative density error) to 1e-3, the passes to 3..50.
    The viscosity and cohesion are non-pressure forces (eq. 1's F^{v,g,ext}).
    """

    name = "PCISPH"
    positional = (
        "h",
        "spacing",
        "dt",
        "rho0",
        "max_speed",
        "viscosity",
        "alpha",
        "tolerance",
        "max_iterations",
        "min_iterations",
        "boundary",
        "boundary_spacing",
        "periodic",
        "cohesion",
        "kernel",
        "boundary_viscosity",
    )
    defaults = {"max_speed": 1.0, "tolerance": 1e-3, "max_iterations": 50, "min_iterations": 3}
    required = ("spacing", "dt")

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        o = self.options
        self.dt = float(o.dt)
        self.tolerance = float(o.tolerance)
        self.max_iterations, self.min_iterations = int(o.max_iterations), int(o.min_iterations)
        self.delta = pcisph_delta(float(o.spacing), self.h, self.rho0, self.dt, o.kernel)

    def max_step(self) -> float:
        """The step this solver was built for (s)."""
        return self.dt

    def set_step(self, dt: float) -> None:
        """Change the step (s), e.g. from the CFL condition (:func:`~warpanim.sim.sph.fluid.cfl_substeps`);
        delta scales with 1 / dt^2."""
        dt = check_scalar("dt", dt, positive=True)
        self.delta *= (self.dt / dt) ** 2
        self.dt = dt

    # passes between host looks at the convergence flag (uncaptured; CUDA: a read syncs the
    # device). On the CPU the flag is read after every pass: a host view, free, and the
    # passes after convergence (which return at once) no longer cost a launch and hand-off
    check_every = 4

    def bind(self, model, state) -> None:
        super().bind(model, state)
        dev, n = model.device, model.count
        self.f_other = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.fp = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.xp = wp.zeros(n, dtype=wp.vec3, device=dev)
        self._err = wp.zeros(self.max_iterations, dtype=float, device=dev)
        self._err_i = wp.zeros(n, dtype=float, device=dev)  # a pass's per-particle error (converge sums it)
        self._done = wp.zeros(1, dtype=wp.int32, device=dev)
        self._report = wp.zeros(2, dtype=float, device=dev)

    @property
    def iterations(self) -> int:
        """Passes the last step took (a device read)."""
        return int(self._report.numpy()[0])

    @property
    def density_error(self) -> float:
        """The last step's average relative density error (a device read)."""
        return float(self._report.numpy()[1])

    def step(self, model, state, dt: float) -> None:
        """Viscosity, the predictive-corrective pressure loop, then the symplectic step."""
        dev, n = model.device, model.count
        self.update_density(model, state)
        self.non_pressure_forces(model, state)  # viscosity, cohesion, friction: pressures come from the solve
        self._count_live(model, state)
        wp.copy(self.f_other, state.f)
        self.fp.zero_()
        self.p.zero_()
        self._err.zero_()
        self._done.zero_()
        bgrid, xb, psi, ub = self._boundary_args()
        nbr, count, x_ref, _, near = self.neighbors(state)
        reach = [near, x_ref, 0.5 * self.skin]  # which particles may skip the boundary query
        capturing = wp.get_device(dev).is_capturing
        every = 1 if self._serial else self.check_every
        for it in range(self.max_iterations):
            parallel.launch(
                KP.pcisph_predict,
                n,
                [state.x, state.v, self.f_other, self.fp, model.inv_mass, state.alive, self.dt, self.xp, self._done],
                dev,
                cost_ns=self._live_frac * COST_PREDICT_NS,
            )
            parallel.launch(
                KP.pcisph_correct,
                n,
                [
                    nbr,
                    count,
                    self.xp,
                    model.mass,
                    state.alive,
                    bgrid,
                    xb,
                    psi,
                    ub,
                    *reach,
                    self.h,
                    self.rho0,
                    self.delta,
                    self.rho,
                    self.p,
                    self._err,
                    self._err_i,
                    1 - self._serial,
                    self.periodic,
                    it,
                    self._done,
                    self.kind,
                ],
                dev,
                cost_ns=self._live_frac * COST_CORRECT_NS,
            )
            parallel.launch(
                KP.pcisph_pressure_force,
                n,
                [nbr, count, self.xp, model.mass, state.alive, bgrid, xb, psi, ub, *reach, self.p, self.h, self.rho0]
                + [self.fp, self.periodic, self._done, self.kind],
                dev,
                cost_ns=self._live_frac * COST_FORCE_NS,
            )
            wp.launch(  # one thread: the pass's error sum (serial on the CPU, see kernels.sph.converge)
                K.converge,
                1,
                inputs=[self._err, it, *self._converge_args(state, self._err_i)]
                + [1.0 / self.rho0, self.tolerance, self.min_iterations, 1],
                outputs=[self._done, self._report],
                device=dev,
            )
            if not capturing and (it + 1) % every == 0 and self._done.numpy()[0]:
                break
        parallel.launch(KP.add_vec3, n, [state.f, self.fp], dev, cost_ns=COST_PREDICT_NS)
        if self.reactions:  # two-way bodies: the final force's boundary part, where it was taken
            parallel.launch(KP.pcisph_k, n, [self.p, 1.0 / self.rho0**2, self.p_over_rho2], dev, COST_PREDICT_NS)
            self._report_reactions(model, state, self.p_over_rho2, x=self.xp)
        self.integrate(model, state, dt)


PCISPHFluid = PCISPH
