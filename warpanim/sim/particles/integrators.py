"""Particle solvers: forward and symplectic Euler (CSE169 review, "Integration").

Forward Euler is the course's scheme exactly (position from the old
velocity); symplectic Euler updates velocity first and is the default,
because it keeps orbits and springs bounded in energy. Both are
:class:`~warpanim.sim.core.Solver` objects over a particle model: the clear
pass folds in a leading :class:`~warpanim.sim.particles.forces.Gravity` (it declares
``fuse_into_clear``), and the integration thread resolves the leading plane
contacts (they declare ``fuse_into_integrator``), ages particles, retires
expired ones and flags the first non-finite one, all in one launch. Both
passes go through :func:`warpanim.parallel.launch` and split over CPU threads.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.particles import integrators as K
from ..core import Solver

# Single-core cost per particle (ns), measured on the 2-core build machine (1M particles
# and a 128x128 cloth in captured graphs); it only decides whether a launch splits.
COST_CLEAR_NS = 0.75
COST_INTEGRATE_NS = 5.0  # 6.4 at 1M particles (memory-bound), 3.8 on a 16k-vertex cloth


class FusedPlanes:
    """Plane contacts packed for the integrator kernel: ``planes[p] = (n, offset)``,
    ``params[p] = (restitution, mu_static, mu_dynamic, rest_speed)``."""

    def __init__(self, constraints, device):
        rows = [c.fused_row() for c in constraints]
        self.count = len(rows)
        self.planes = wp.array(
            np.asarray([r[0] for r in rows], dtype=np.float32).reshape(-1, 4), dtype=wp.vec4, device=device
        )
        self.params = wp.array(
            np.asarray([r[1] for r in rows], dtype=np.float32).reshape(-1, 4), dtype=wp.vec4, device=device
        )


class ParticleSolver(Solver):
    """What every particle solver shares: the clear pass (with a fused uniform force and
    the step counter) and the fused plane contacts handed to the integration kernel."""

    kernel = K.integrate_symplectic_checked

    def bind(self, model, state) -> None:
        super().bind(model, state)
        self.configure(model, None, [])

    def configure(self, model, fused_force, fused_constraints) -> None:
        super().configure(model, fused_force, fused_constraints)
        self.g = None if fused_force is None else wp.vec3(*fused_force.fused_value())
        self.planes = FusedPlanes(self.fused_constraints, model.device)

    def accepts_fused_clear(self, force) -> bool:
        return True

    def accepts_fused_constraint(self, constraint) -> bool:
        return True

    def begin_step(self, model, state) -> None:
        """``f = m g`` for live particles with a fused gravity (else 0); ``status[0] += 1``."""
        if self.g is not None:
            parallel.launch(
                K.clear_forces_gravity,
                model.count,
                [state.f, state.status, model.mass, state.alive, self.g],
                device=model.device,
                cost_ns=COST_CLEAR_NS,
            )
        else:
            parallel.launch(
                K.clear_forces, model.count, [state.f, state.status], device=model.device, cost_ns=COST_CLEAR_NS
            )

    def integrate(self, model, state, dt: float) -> None:
        """Integrate with ``self.kernel``, the fused planes, ageing and the NaN check (one launch)."""
        p = self.planes
        parallel.launch(
            self.kernel,
            model.count,
            [
                state.x,
                state.v,
                state.f,
                model.inv_mass,
                state.alive,
                dt,
                state.age,
                state.lifetime,
                state.status,
                model.radius,
                p.planes,
                p.params,
            ],
            device=model.device,
            cost_ns=COST_INTEGRATE_NS,
        )

    def step(self, model, state, dt: float) -> None:
        self.integrate(model, state, dt)

    def kernels(self) -> list:
        return [K.clear_forces, K.clear_forces_gravity, self.kernel]


class SymplecticEuler(ParticleSolver):
    """``v += f/m dt; x += v dt`` (semi-implicit Euler)."""

    kernel = K.integrate_symplectic_checked


class ForwardEuler(ParticleSolver):
    """``x += v dt; v += f/m dt`` (explicit Euler, as the course gives it)."""

    kernel = K.integrate_forward_euler_checked


INTEGRATORS = {"symplectic": SymplecticEuler, "euler": ForwardEuler}


def make_integrator(name: str) -> ParticleSolver:
    """Return the particle solver called ``name`` (``symplectic`` or ``euler``)."""
    try:
        return INTEGRATORS[name]()
    except KeyError:
        raise ValidationError(f"integrator: unknown {name!r}; choose one of {sorted(INTEGRATORS)}") from None
