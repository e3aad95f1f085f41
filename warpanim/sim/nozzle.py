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

from ..errors import ValidationError
from ..validate import check_scalar, check_vec3, unit_vec3


class Nozzle:
    """A disk nozzle of ``radius`` m at ``center`` jetting along ``direction`` at ``speed`` m/s.

    Call :meth:`emit` (host side, between frames) with the current time.
    """

    def __init__(self, system, center, direction=(0.0, -1.0, 0.0), radius: float = 0.05, speed: float = 1.0, spacing: float = 0.04):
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
        self.emitted = 0

    def emit(self, t: float) -> int:
        """Emit every layer due by time ``t`` (s) that fits in free slots; returns the layers added."""
        s = self.system
        x, v, alive = s.positions(), s.velocities(), s.alive_mask()
        due = int(math.floor(t / self.period)) + 1
        free = np.flatnonzero(~alive)
        added = 0
        while self.emitted < due and len(free) >= len(self.layer):
            k, free = free[: len(self.layer)], free[len(self.layer):]
            lag = max(0.0, t - self.emitted * self.period)
            x[k] = self.layer + self.direction * (self.speed * lag)
            v[k] = self.direction * self.speed
            alive[k] = True
            self.emitted += 1
            added += 1
        if added:
            s.state.x.assign(x.astype(np.float32))
            s.state.v.assign(v.astype(np.float32))
            s.state.alive.assign(alive.astype(np.int32))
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
