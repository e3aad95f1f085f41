"""Fluid emission and removal for SPH: a nozzle of lattice layers, and a domain that culls.

A random emitter would drop particles closer than the fluid's spacing and
spike the pressure, so :class:`Nozzle` emits whole layers (the lattice
points of a disk at spacing d) every ``d / speed`` seconds, each already
moved down the jet by how late it is, into the system's free slots.
:func:`remove_outside` retires particles that leave a box, freeing their
slots for the nozzle.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...validate import check_scalar, check_vec3, unit_vec3
from .emitter import ID_STRIDE


class Nozzle:
    """A disk nozzle of ``radius`` m at ``center`` jetting along ``direction`` at ``speed`` m/s.

    Call :meth:`emit` (host side, between frames) with the current time.
    """

    def __init__(
        self,
        system,
        center,
        direction=(0.0, -1.0, 0.0),
        radius: float = 0.05,
        speed: float = 1.0,
        spacing: float = 0.04,
    ):
        self.system = system
        self.center = np.asarray(check_vec3("center", center))
        self.direction = np.asarray(unit_vec3("direction", direction))
        self.speed = check_scalar("speed", speed, positive=True)
        self.spacing = check_scalar("spacing", spacing, positive=True)
        radius = check_scalar("radius", radius, positive=True)
        helper = np.array([1.0, 0.0, 0.0]) if abs(self.direction[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        u = np.cross(self.direction, helper)
        u /= np.linalg.norm(u)
        w = np.cross(self.direction, u)
        g = np.arange(-radius, radius + 1e-9, self.spacing)
        A, B = np.meshgrid(g, g, indexing="ij")
        keep = A**2 + B**2 <= radius * radius
        if not keep.any():
            raise ValidationError("Nozzle: the radius holds no lattice point at this spacing")
        self.layer = self.center + A[keep, None] * u + B[keep, None] * w
        self.period = self.spacing / self.speed
        # the layer count is changing data: a field of the system's state (it rewinds)
        name = system.state.unique_name("nozzle")
        self._field = name + "emitted"
        system.state.add(self._field, wp.zeros(1, dtype=wp.int64, device=system.device))
        self.id_base = (1024 + int(name[len("nozzle") : -1])) * ID_STRIDE

    @property
    def emitted(self) -> int:
        """Layers emitted so far."""
        return int(getattr(self.system.state, self._field).numpy()[0])

    def emit(self, t: float) -> int:
        """Emit every layer due by time ``t`` (s) that fits in free slots; returns the layers added.

        Layer n's particles get ids ``(1024 + k) * 2**40 + n * L + i`` (nozzle k of the
        system, L particles a layer): new ids for life, as for emitters."""
        s = self.system
        x, v, alive, ids = s.positions(), s.velocities(), s.alive_mask(), s.ids()
        emitted = self.emitted
        due = int(math.floor(t / self.period)) + 1
        free = np.flatnonzero(~alive)
        added = 0
        L = len(self.layer)
        while emitted < due and len(free) >= L:
            k, free = free[:L], free[L:]
            lag = max(0.0, t - emitted * self.period)
            x[k] = self.layer + self.direction * (self.speed * lag)
            v[k] = self.direction * self.speed
            alive[k] = True
            ids[k] = self.id_base + emitted * L + np.arange(L)
            emitted += 1
            added += 1
        if added:
            s.state.x.assign(x.astype(np.float32))
            s.state.v.assign(v.astype(np.float32))
            s.state.alive.assign(alive.astype(np.int32))
            s.state.ids.assign(ids)
            getattr(s.state, self._field).assign(np.array([emitted], dtype=np.int64))
        return added


def remove_outside(system, lo, hi) -> int:
    """Retire live particles outside the box ``lo..hi`` (m); returns how many."""
    lo, hi = np.asarray(check_vec3("lo", lo)), np.asarray(check_vec3("hi", hi))
    x, alive = system.positions(), system.alive_mask()
    gone = alive & np.any((x < lo) | (x > hi), axis=1)
    if gone.any():
        alive[gone] = False
        system.state.alive.assign(alive.astype(np.int32))
    return int(gone.sum())
