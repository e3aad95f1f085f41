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
from ...errors import GradientError, ValidationError
from ...kernels.sim.particles import grad as G
from ...kernels.sim.particles import integrators as K
from ..core import NO_FAULT, Solver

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
        # 1 where a plane places the impact at its time in the step (Plane(toi=True)); read by
        # the differentiable step only (the fused planes of advance never have toi)
        self.toi = wp.array([int(getattr(c, "toi", False)) for c in constraints], dtype=wp.int32, device=device)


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


class ExplicitParticleSolver(ParticleSolver):
    """The explicit Euler schemes, which also step in the two-state differentiable form of
    :meth:`~warpanim.sim.core.System.rollout` (plain launches of
    :mod:`warpanim.kernels.sim.particles.grad`).

    The gradient of a plane contact is that of the step as computed: the derivative of the
    contact response in the branch the forward pass took (contact or not, bouncing or resting,
    sliding or sticking). With the default projection
    (:func:`~warpanim.kernels.sim.particles.constraints.resolve_plane`) the impact sits at the
    step's end, so the gradient misses how the impact time moves with the inputs; a plane
    built with ``toi=True`` (:func:`~warpanim.kernels.sim.particles.constraints.resolve_plane_toi`)
    reflects the penetration instead, and its gradient follows the continuous bounce
    (Hu et al. 2020, DiffTaichi). Either is exact for its own discrete rollout away from
    the steps where a contact starts, ends or changes branch."""

    differentiable = True
    symplectic = 1

    def rollout_step(self, model, forces, constraints, state_in, dt):
        n = model.count
        dev = model.device
        g = bool(getattr(model, "requires_grad", False))
        fresh = {
            "x": wp.empty(n, dtype=wp.vec3, device=dev, requires_grad=g),
            "v": wp.empty(n, dtype=wp.vec3, device=dev, requires_grad=g),
            "f": wp.zeros(n, dtype=wp.vec3, device=dev, requires_grad=g),
            "alive": wp.empty(n, dtype=wp.int32, device=dev),
            "age": wp.empty(n, dtype=float, device=dev),
        }
        extra = [k for k in state_in.fields if k not in (*fresh, "status", "lifetime", "ids")]
        if extra:
            raise GradientError(f"rollout: the state holds fields {extra} that no differentiable step updates")
        count = state_in.host.get("rollout_steps")
        if count is None:
            count = int(state_in.status.numpy()[0])
        fresh["status"] = wp.array([count + 1, NO_FAULT, NO_FAULT], dtype=wp.int32, device=dev)
        out = state_in.fork(fresh)
        out.host["rollout_steps"] = count + 1
        out.time = state_in.time + dt
        for f in forces:
            f.apply_rollout(model, state_in, out)
        p = self._rollout_planes(model, constraints)
        wp.launch(
            G.integrate,
            n,
            inputs=[
                state_in.x,
                state_in.v,
                out.f,
                model.inv_mass,
                state_in.alive,
                state_in.age,
                state_in.lifetime,
                model.radius,
                p.planes,
                p.params,
                p.toi,
                dt,
                self.symplectic,
            ],
            outputs=[out.x, out.v, out.alive, out.age],
            device=dev,
        )
        return out

    def _rollout_planes(self, model, constraints) -> FusedPlanes:
        key = tuple(id(c) for c in constraints)
        cached = getattr(self, "_rollout_cache", None)
        if cached is None or cached[0] != key:
            for c in constraints:
                if not (c.differentiable and hasattr(c, "fused_row")):
                    raise GradientError(f"rollout: {type(c).__name__} has no differentiable form")
            if len(constraints) > G.MAX_PLANES:
                raise GradientError(f"rollout: {len(constraints)} planes, at most {G.MAX_PLANES} are differentiable")
            cached = self._rollout_cache = (key, FusedPlanes(constraints, model.device))
        return cached[1]


class SymplecticEuler(ExplicitParticleSolver):
    """``v += f/m dt; x += v dt`` (semi-implicit Euler)."""

    kernel = K.integrate_symplectic_checked


class ForwardEuler(ExplicitParticleSolver):
    """``x += v dt; v += f/m dt`` (explicit Euler, as the course gives it)."""

    kernel = K.integrate_forward_euler_checked
    symplectic = 0


INTEGRATORS = {"symplectic": SymplecticEuler, "euler": ForwardEuler}


def make_integrator(name: str) -> ParticleSolver:
    """Return the particle solver called ``name`` (``symplectic`` or ``euler``)."""
    try:
        return INTEGRATORS[name]()
    except KeyError:
        raise ValidationError(f"integrator: unknown {name!r}; choose one of {sorted(INTEGRATORS)}") from None
