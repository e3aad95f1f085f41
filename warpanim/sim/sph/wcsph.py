"""The weakly compressible SPH solver (WCSPH; Muller, Charypar & Gross 2003; Becker & Teschner 2007).

(CSE169 review, "Particle fluids".) :class:`WCSPH` (alias :data:`SPHFluid`) is a
:class:`~warpanim.sim.core.Solver` of a particle system over the shared fluid model
(:class:`~warpanim.sim.sph.model.SPHSolver`): each step, after the other forces (gravity
and the rest) are in ``state.f``, it computes densities and Tait pressures
``p = B ((rho/rho0)^7 - 1)`` with ``B = rho0 c^2 / 7``, then the symmetric pressure
force and Laplacian viscosity. The speed of sound c is chosen from the largest expected
speed (``c = 10 v_max``, so density errors stay near 1%), and :meth:`WCSPH.max_step` is
the CFL step ``0.4 (h/2) / (c + v_max)``.
"""

from __future__ import annotations

from .model import SPHSolver

__all__ = ["SPHFluid", "WCSPH"]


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
