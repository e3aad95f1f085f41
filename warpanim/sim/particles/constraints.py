"""Contact constraints applied after integration (CSE169 review, "Collisions").

Each resolves penetration by projecting the particle back to the surface
(position correction), then applies an impulse: the normal velocity is
reflected with restitution ``e`` and the tangential velocity loses at most
``mu * j_n`` (Coulomb friction, static and dynamic, ``|J_t| <= mu |J_n|``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.particles import constraints as K
from ...validate import check_scalar, check_vec3, unit_vec3
from ..core import Constraint


class ContactConstraint(Constraint):
    """Base of the particle contacts (planes, boxes, spheres, capsules, meshes, bodies): the
    restitution ``e`` in [0, 1], Coulomb friction ``mu`` (dynamic; ``static_friction`` defaults
    to it) and the normal speed below which a contact rests (m/s)."""

    acts_on = ("particles",)

    def __init__(self, restitution=0.5, friction=0.3, static_friction=None, rest_speed=0.0):
        self.restitution = check_scalar("restitution", restitution, nonnegative=True)
        if self.restitution > 1.0:
            raise ValidationError(f"restitution: must be in [0, 1], got {self.restitution}")
        self.mu_dynamic = check_scalar("friction", friction, nonnegative=True)
        ms = self.mu_dynamic if static_friction is None else static_friction
        self.mu_static = check_scalar("static_friction", ms, nonnegative=True)
        self.rest_speed = check_scalar("rest_speed", rest_speed, nonnegative=True)

    def _params(self):
        return [self.restitution, self.mu_static, self.mu_dynamic, self.rest_speed]

    def hint(self, kind: str) -> str:
        if kind == "bodies":
            return "; rigid bodies meet planes through ContactSolver(planes=[(normal, offset)]) (default: the ground y = 0)"
        return ""


class Plane(ContactConstraint):
    """The half-space ``dot(n, x) >= dot(n, point)``: particles stay on the normal's side.

    Args:
        normal: outward normal (normalised here).
        point: any point on the plane, m.
        restitution: e in [0, 1]; bounce height scales by e^2.
        friction: dynamic Coulomb coefficient mu_d.
        static_friction: mu_s (default mu_d); sliding stops when ``|v_t| <= mu_s j_n``.
        rest_speed: m/s; slower approaches bounce with e = 0 (resting contact).
        toi: place an impact at its time within the step
            (:func:`~warpanim.kernels.sim.particles.constraints.resolve_plane_toi`: the
            penetration is reflected with ``e`` instead of projected away). Use it for
            gradients through bounces: the projection's gradient (the default) is exact for
            the discrete step but ignores how the impact time moves with the inputs, which
            biases fits through a bounce. A ``toi`` plane runs as its own launch (not fused).

    Declares ``fuse_into_integrator`` (unless ``toi``): planes at the head of a system's
    constraint list run inside the integrator's kernel; their parameters are
    read when they are added.
    """

    kernel = K.plane_contact
    fuse_into_integrator = True
    differentiable = True  # in System.rollout, resolved inside the differentiable step

    def __init__(self, normal=(0.0, 1.0, 0.0), point=(0.0, 0.0, 0.0), toi: bool = False, **contact):
        super().__init__(**contact)
        self.toi = bool(toi)
        if self.toi:
            self.kernel = K.plane_contact_toi
            self.fuse_into_integrator = False
        n = unit_vec3("normal", normal)
        self.normal = wp.vec3(*n)
        self.offset = float(np.dot(n, check_vec3("point", point)))

    def fused_row(self):
        """``((n, offset), (e, mu_s, mu_d, rest_speed))`` for the integrator's fused planes
        (and the differentiable step of a rollout, which also reads :attr:`toi`)."""
        return (*self.normal, self.offset), self._params()

    def apply(self, model, state, dt: float) -> None:
        wp.launch(
            self.kernel,
            model.count,
            inputs=[
                state.x,
                state.v,
                model.radius,
                state.alive,
                model.inv_mass,
                self.normal,
                self.offset,
                *self._params(),
                dt,
                *([state.f] if self.toi else []),
            ],
            device=model.device,
        )


class Ground(Plane):
    """The ground plane ``y >= height`` (Y up)."""

    def __init__(self, height: float = 0.0, **contact):
        super().__init__(normal=(0.0, 1.0, 0.0), point=(0.0, check_scalar("height", height), 0.0), **contact)


class Box(ContactConstraint):
    """An axis-aligned container ``lo <= x <= hi`` (m) with six inward walls."""

    kernel = K.box_contact

    def __init__(self, lo, hi, **contact):
        super().__init__(**contact)
        lo, hi = check_vec3("lo", lo), check_vec3("hi", hi)
        if not all(a < b for a, b in zip(lo, hi)):
            raise ValidationError(f"Box: lo {lo} must be below hi {hi} on every axis")
        self.lo, self.hi = wp.vec3(*lo), wp.vec3(*hi)

    def apply(self, model, state, dt: float) -> None:
        wp.launch(
            self.kernel,
            model.count,
            inputs=[state.x, state.v, model.radius, state.alive, model.inv_mass, self.lo, self.hi, *self._params(), dt],
            device=model.device,
        )


class PeriodicBox(Constraint):
    """A periodic domain ``lo <= x < hi`` (m): particles leaving one face re-enter at the
    opposite one with the same velocity (no walls, so no contact parameters)."""

    kernel = K.periodic_wrap
    acts_on = ("particles",)

    def __init__(self, lo, hi):
        lo, hi = check_vec3("lo", lo), check_vec3("hi", hi)
        if not all(a < b for a, b in zip(lo, hi)):
            raise ValidationError(f"PeriodicBox: lo {lo} must be below hi {hi} on every axis")
        self.lo = wp.vec3(*lo)
        self.size = wp.vec3(*(b - a for a, b in zip(lo, hi)))

    def apply(self, model, state, dt: float) -> None:
        wp.launch(self.kernel, model.count, inputs=[state.x, state.alive, self.lo, self.size], device=model.device)
