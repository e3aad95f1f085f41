"""Semi-implicit backward Euler for stiff spring-damper systems (Baraff & Witkin 1998).

Explicit (symplectic) Euler is stable only while ``h`` stays under about
``2 sqrt(m / k)`` per spring (:func:`warpanim.sim.cloth.cloth.stability_limit`),
so stiff cloth needs many substeps. :class:`ImplicitEuler` linearises
backward Euler around the current state and solves for the velocity change
with a fixed number of preconditioned conjugate-gradient iterations in Warp
kernels (see :mod:`warpanim.kernels.sim.particles.implicit`), which stays stable at steps
many times the explicit limit; it damps more than symplectic Euler (it is
first-order and dissipative), the price of the large step.

Only the springs of one :class:`~warpanim.sim.particles.forces.SpringDampers` force are
treated implicitly; every other force (gravity, aerodynamics, colliders'
penalty forces) enters explicitly through ``f0``. Constraints run after the
step as with the explicit integrators.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.particles import implicit as K
from .integrators import ParticleSolver


class ImplicitEuler(ParticleSolver):
    """Linearised backward Euler on ``springs`` with ``iterations`` CG iterations a step.

    A :class:`~warpanim.sim.core.Solver`: use it with
    :meth:`~warpanim.sim.core.System.set_solver` (or
    ``make_cloth(..., integrator="implicit")``). It reads the springs' public
    grouped layout (:attr:`SpringDampers.csr`). Graph capture works: the
    iteration count is fixed and every reduction stays on the device.
    """

    kernel = K.implicit_finish

    def __init__(self, springs, iterations: int = 20):
        if getattr(springs, "csr", None) is None:
            raise ValidationError("ImplicitEuler: springs must be a SpringDampers force already added to the system")
        self.iterations = int(iterations)
        if self.iterations < 1:
            raise ValidationError(f"ImplicitEuler: iterations must be >= 1, got {iterations}")
        self.springs = springs

    def bind(self, model, state) -> None:
        super().bind(model, state)
        dev, n = model.device, model.count
        self.k_blocks = wp.zeros(max(1, int(self.springs.count)), dtype=wp.mat33, device=dev)
        self.diag = wp.zeros(n, dtype=wp.mat33, device=dev)
        self.pinv = wp.zeros(n, dtype=wp.mat33, device=dev)
        self.b, self.dv, self.r, self.z, self.p, self.ap = (wp.zeros(n, dtype=wp.vec3, device=dev) for _ in range(6))
        self.scal = wp.zeros(3 * (self.iterations + 1) + 2, dtype=float, device=dev)

    def residual(self) -> float:
        """The last step's CG residual relative to its start, ``sqrt(r.P^-1 r / r0.P^-1 r0)``
        (host read; for tests and tuning ``iterations``)."""
        sc = self.scal.numpy()
        return float(np.sqrt(max(0.0, sc[3 * self.iterations]) / sc[0])) if sc[0] > 0 else 0.0

    def kernels(self) -> list:
        return [*super().kernels(), K.spring_jacobians, K.cg_start, K.cg_matvec, K.cg_update, K.cg_direction]

    def step(self, model, state, dt: float) -> None:
        """Solve for dv, then ``v += dv``, ``x += dt v``, planes, ageing and the NaN check."""
        planes = self.planes
        sp, dev, n = self.springs.csr, model.device, model.count
        for a in (self.diag, self.b, self.scal):
            a.zero_()
        if sp.owners:
            wp.launch(
                K.spring_jacobians,
                sp.owners,
                inputs=[state.x, state.v, sp.owner, sp.start, sp.other, sp.params, dt],
                outputs=[self.k_blocks, self.diag, self.b],
                device=dev,
            )
        wp.launch(
            K.cg_start,
            n,
            inputs=[state.f, model.mass, model.inv_mass, state.alive, dt, self.b, self.diag],
            outputs=[self.dv, self.r, self.pinv, self.p, self.ap, self.scal],
            device=dev,
        )
        for k in range(self.iterations):
            if sp.owners:
                wp.launch(
                    K.cg_matvec,
                    sp.owners,
                    inputs=[self.p, sp.owner, sp.start, sp.other, self.k_blocks, k],
                    outputs=[self.ap, self.scal],
                    device=dev,
                )
            wp.launch(
                K.cg_update,
                n,
                inputs=[model.inv_mass, state.alive, self.p, self.ap, self.pinv, k],
                outputs=[self.dv, self.r, self.z, self.scal],
                device=dev,
            )
            if k + 1 < self.iterations:
                wp.launch(
                    K.cg_direction, n, inputs=[model.mass, self.z, k], outputs=[self.p, self.ap, self.scal], device=dev
                )
        wp.launch(
            K.implicit_finish,
            n,
            inputs=[
                state.x,
                state.v,
                self.dv,
                model.inv_mass,
                state.alive,
                dt,
                state.age,
                state.lifetime,
                state.status,
                model.radius,
                planes.planes,
                planes.params,
            ],
            device=dev,
        )
