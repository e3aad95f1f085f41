"""Springs between rigid bodies and particles, and stepping coupled systems together."""

from __future__ import annotations

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.coupling import body_springs as K
from ...validate import as_float_array, as_index_array, check_positive, check_scalar
from ..core import Force, System
from ..rigid.bodies import quat_to_matrix


class _SpringSide(Force):
    def __init__(self, owner, kernel, side: str):
        self.owner, self.kernel, self.side = owner, kernel, side

    def bind(self, model, state) -> None:
        super().bind(model, state)
        self.owner._check_side(self.side, model, state)

    def apply(self, model, state) -> None:
        o = self.owner
        b, p = o.bodies.state, o.particles.state
        if self.side == "particles":
            inputs = [o.body, o.r_body, o.particle, o.params, b.body_x, b.body_q, b.body_v, b.body_w, p.x, p.v, p.f,
                      o.exchange]  # fmt: skip
        else:
            inputs = [o.body, o.r_body, b.body_q, o.exchange, b.body_f, b.body_t]
        wp.launch(self.kernel, o.count, inputs=inputs, device=model.device)


class BodyParticleSprings:
    """Spring-dampers between points fixed on bodies and particles of another system.

    ``f_particle = (-k_s (l - l0) - k_d (v_p - v_point).e) e`` with ``e`` from the
    body point to the particle; the body gets ``-f`` at the point (and its torque).
    The two systems stay separate: :attr:`on_particles` is a Force for the particle
    system, reading the body state's named fields (``body_x, body_q, body_v,
    body_w``) and its own ``x, v``; it keeps each spring's force, and
    :attr:`on_bodies`, a Force for the body system, applies the exact reaction, so
    the pair's momentum is conserved. Step them with :func:`advance_together`,
    the particle system first (one substep each in turn).

    Args:
        bodies: the :class:`~warpanim.sim.rigid.bodies.RigidBodySystem`.
        particles: a particle system (cloth, hair, particles).
        body: int ``[M]`` body indices; points: ``[M, 3]`` body-frame offsets (m)
            from each body's centre of mass; particle: int ``[M]`` particle indices.
        ks: N/m; kd: N s/m; rest_length: m (default: the distances now).
    """

    def __init__(self, bodies: System, particles: System, body, points, particle, ks=1000.0, kd=10.0, rest_length=None):
        self.bodies, self.particles = bodies, particles
        b = np.atleast_1d(np.asarray(body))
        m = b.shape[0]
        self._body = as_index_array("body", b, (m,), bodies.model.body_count)
        self._particle = as_index_array("particle", np.atleast_1d(particle), (m,), particles.model.count)
        pts = as_float_array("points", np.asarray(points, float).reshape(-1, 3), (m, 3))
        ks = as_float_array("ks", ks, (m,), broadcast=True)
        kd = as_float_array("kd", kd, (m,), broadcast=True)
        check_positive("ks", ks, allow_zero=True)
        check_positive("kd", kd, allow_zero=True)
        if rest_length is None:
            R = quat_to_matrix(bodies.state.body_q.numpy()[self._body])
            wpts = bodies.state.body_x.numpy()[self._body] + np.einsum("nij,nj->ni", R, pts)
            rest = np.linalg.norm(particles.state.x.numpy()[self._particle] - wpts, axis=1)
        else:
            rest = as_float_array("rest_length", rest_length, (m,), broadcast=True)
            check_positive("rest_length", rest, allow_zero=True)
        self.count = m
        dev = bodies.device
        if particles.device != dev:
            raise ValidationError(f"BodyParticleSprings: bodies on {dev} but particles on {particles.device}")
        self.body = wp.array(self._body, dtype=wp.int32, device=dev)
        self.particle = wp.array(self._particle, dtype=wp.int32, device=dev)
        self.r_body = wp.array(pts.astype(np.float32), dtype=wp.vec3, device=dev)
        self.params = wp.array(np.stack([rest, ks, kd], 1).astype(np.float32), dtype=wp.vec3, device=dev)
        self.exchange = wp.zeros(m, dtype=wp.vec3, device=dev)  # each spring's force on its particle (N)
        self.on_particles = _SpringSide(self, K.body_particle_springs_on_particles, "particles")
        self.on_bodies = _SpringSide(self, K.body_particle_springs_on_bodies, "bodies")

    def _check_side(self, side, model, state) -> None:
        want = self.particles if side == "particles" else self.bodies
        if state is not want.state:
            raise ValidationError(f"BodyParticleSprings.on_{side} must be added to the {side}' system")


def advance_together(systems, dt: float, substeps: int = 1) -> None:
    """Advance coupled systems (e.g. bodies and a cloth joined by
    :class:`BodyParticleSprings`) by ``dt`` in ``substeps`` interleaved substeps: each
    system takes one substep in turn, reading the others' states as they stand."""
    dt = check_scalar("dt", dt, positive=True)
    substeps = int(check_scalar("substeps", substeps, positive=True))
    h = dt / substeps
    for _ in range(substeps):
        for s in systems:
            s.advance(h, 1)
