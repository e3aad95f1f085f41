"""Incompressible SPH: predictive-corrective pressure (PCISPH, Solenthaler & Pajarola 2009).

:class:`PCISPHFluid` (alias :data:`PCISPH`) is a
:class:`~warpanim.sim.core.Solver` for a fixed step ``dt``: it takes
``state.f`` (gravity and every other force of the system) plus its own
viscosity (Laplacian and artificial, as :class:`~warpanim.sim.sph.fluid.SPHFluid`)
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
from .fluid import SPHFluid, calibrated_mass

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


class PCISPHFluid(SPHFluid):
    """PCISPH forces for steps of ``dt`` s; ``iterations`` and ``density_error`` report the last step.

    Args:
        h, spacing: support radius and lattice spacing (m); rho0 kg/m^3.
        max_speed: largest expected speed (m/s), for the artificial viscosity's c = 10 v_max.
        tolerance: target average relative density error (0.001 = 0.1%).
        boundary: boundary particle positions (walls, obstacles), as for SPHFluid.
    """

    def __init__(
        self,
        h: float,
        spacing: float,
        dt: float,
        rho0: float = 1000.0,
        max_speed: float = 1.0,
        viscosity: float = 0.01,
        alpha: float = 0.2,
        tolerance: float = 1e-3,
        max_iterations: int = 50,
        min_iterations: int = 3,
        boundary=None,
        boundary_spacing: float | None = None,
        periodic=None,
        cohesion: float = 0.0,
        kernel: str = "cubic",
        boundary_viscosity: float = 0.0,
    ):
        super().__init__(
            h,
            rho0,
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
        self.dt = check_scalar("dt", dt, positive=True)
        self.tolerance = check_scalar("tolerance", tolerance, positive=True)
        self.max_iterations, self.min_iterations = int(max_iterations), int(min_iterations)
        self.delta = pcisph_delta(spacing, h, rho0, self.dt, kernel)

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
        self.p_over_rho2.zero_()  # viscosity only: pressures come from the solve below
        self._pair_forces(model, state)
        if self.nu_b > 0.0:  # boundary friction (p_over_rho2 = 0: no boundary pressure here)
            self.boundary_forces(model, state)
        self._count_live(model, state)
        wp.copy(self.f_other, state.f)
        self.fp.zero_()
        self.p.zero_()
        self._err.zero_()
        self._done.zero_()
        bgrid, xb, psi, ub = self._boundary_args()
        near, x_ref = getattr(state, self._f_near), getattr(state, self._f_ref)
        reach = [near, x_ref, 0.5 * self.skin]  # which particles may skip the boundary query
        nbr, count = getattr(state, self._f_nbr), getattr(state, self._f_count)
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


PCISPH = PCISPHFluid
