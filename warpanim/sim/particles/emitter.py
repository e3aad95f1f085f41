"""Particle emitters: point or disk sources with a rate, spread and lifetime.

An emitter owns a range of slots in a :class:`ParticleSystem` and fills them
in ring order, so the oldest (normally dead) particle is recycled first and a
fountain runs forever at a fixed capacity. For a steady stream the capacity
needed is about ``rate * lifetime * (1 + lifetime_jitter)``.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.particles import emitter as K
from ...validate import check_scalar, check_vec3, unit_vec3
from ..core import Source

ID_STRIDE = 1 << 40  # emitter k's particles have ids (k + 1) * ID_STRIDE + serial


def _basis(n):
    n = np.asarray(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    t = np.cross(n, helper)
    t /= np.linalg.norm(t)
    return t, np.cross(n, t)


class Emitter(Source):
    """Spawns ``rate`` particles per second at ``center``.

    Its cursor (first step, serial offset, step size) lives in the system's
    state, so a state copied and assigned back re-emits the same particles.
    The k-th emitter of a system (k from 0) gives its n-th particle the id
    ``(k + 1) * 2**40 + n``; particles alive when the system was built keep
    ids ``0 .. N-1``. Ids are never reused, so a DCC tool's motion blur and
    instancing follow each particle for life.

    Args:
        center: m. normal: main emission direction (normalised).
        rate: particles per second, > 0.
        speed: m/s along the emission direction; ``speed_jitter`` is relative (0..1).
        spread: half-angle of the emission cone, radians (0 = a jet).
        disk_radius: m; 0 emits from a point, > 0 from a disk facing ``normal``.
        lifetime: s, > 0; ``lifetime_jitter`` relative (0..1).
        slots: ``(start, count)`` of the system's slots it owns (default all).
        seed: random seed; emission is deterministic for a given seed.
    """

    kernel = K.emit

    def __init__(
        self,
        center=(0.0, 0.0, 0.0),
        normal=(0.0, 1.0, 0.0),
        rate: float = 100.0,
        speed: float = 1.0,
        speed_jitter: float = 0.0,
        spread: float = 0.0,
        disk_radius: float = 0.0,
        lifetime: float = 1.0,
        lifetime_jitter: float = 0.0,
        slots=None,
        seed: int = 0,
    ):
        self.center = check_vec3("center", center)
        self.normal = unit_vec3("normal", normal)
        self.rate = check_scalar("rate", rate, positive=True)
        self.speed = check_scalar("speed", speed, nonnegative=True)
        self.speed_jitter = check_scalar("speed_jitter", speed_jitter, nonnegative=True)
        self.spread = check_scalar("spread", spread, nonnegative=True)
        if self.spread > math.pi:
            raise ValidationError(f"spread: half-angle must be <= pi, got {self.spread}")
        self.disk_radius = check_scalar("disk_radius", disk_radius, nonnegative=True)
        self.lifetime = check_scalar("lifetime", lifetime, positive=True)
        self.lifetime_jitter = check_scalar("lifetime_jitter", lifetime_jitter, nonnegative=True)
        if self.lifetime_jitter >= 1.0:
            raise ValidationError("lifetime_jitter: must be < 1 so every lifetime stays positive")
        self._slots = slots
        self.seed = int(seed)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        start, count = (0, model.count) if self._slots is None else map(int, self._slots)
        if start < 0 or count <= 0 or start + count > model.count:
            raise ValidationError(f"slots: ({start}, {count}) outside the system's {model.count} slots")
        self.slot_start, self.slot_count = start, count
        name = state.unique_name("emitter")
        self.index = int(name[len("emitter") : -1])
        self.id_base = (self.index + 1) * ID_STRIDE
        first = state.status.numpy()[0]
        self._cursor = state.add(name + "cursor", wp.array([first, 0], dtype=wp.int64, device=model.device))
        self._cursor_name = name + "cursor"
        self._dt_name = name + "dt"
        state.add(self._dt_name, wp.zeros(1, dtype=wp.float64, device=model.device))

    def before_frame(self, model, state, dt: float) -> None:
        """Rebase the emission count on the device when the step size changes (one launch,
        only then: the step size last set is kept in ``state.host``)."""
        if state.host.get(self._dt_name) == dt:
            return
        state.host[self._dt_name] = dt
        wp.launch(
            K.rebase_cursor,
            1,
            inputs=[
                state.status,
                wp.float64(self.rate),
                wp.float64(dt),
                getattr(state, self._cursor_name),
                getattr(state, self._dt_name),
            ],
            device=model.device,
        )

    def apply(self, model, state, dt: float) -> None:
        """Spawn this step's particles (one launch); ``before_frame`` set the step size."""
        per_step = self.rate * dt
        t, b = _basis(self.normal)
        wp.launch(
            self.kernel,
            int(math.ceil(per_step)) + 1,
            inputs=[
                state.status,
                getattr(state, self._cursor_name),
                wp.int64(self.id_base),
                wp.float64(per_step),
                self.slot_start,
                self.slot_count,
                wp.vec3(*self.center),
                wp.vec3(*self.normal),
                wp.vec3(*t),
                wp.vec3(*b),
                self.disk_radius,
                self.speed,
                self.speed_jitter,
                math.cos(self.spread),
                self.lifetime,
                self.lifetime_jitter,
                self.seed,
                state.x,
                state.v,
                state.age,
                state.lifetime,
                state.alive,
                state.ids,
            ],
            device=model.device,
        )
