"""Aerodynamic triangles and wind fields (CSE169 review, "Aerodynamic drag" on cloth).

``f = -1/2 rho |v|^2 c_d a n`` per triangle with ``v = v_surface - v_air`` and
the exposed area ``a = a0 (v . n) / |v|``, split equally to the three
vertices. Wind is a field: :class:`ConstantWind`, :class:`GustWind` (smooth
noise in time) or :class:`FieldWind` (a callable sampled at every triangle
centre each frame). Fields are sampled before each frame (outside captured
graphs) into a device array the kernel reads.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.cloth import aero as K
from ...kernels.sim.cloth import aero_grad as KG
from ...validate import as_index_array, check_scalar, check_vec3
from ..core import Force
from ..particles.forces import banded_rank, colour_runs, group_by_owner

COST_TRIANGLE_NS = 9.3  # single-core cost per triangle (ns), 128x128 cloth, build machine


class ConstantWind:
    """A uniform air velocity (m/s)."""

    uniform = True

    def __init__(self, velocity=(0.0, 0.0, 0.0)):
        self.velocity = np.asarray(check_vec3("wind", velocity))

    def sample(self, t: float, centres=None) -> np.ndarray:
        return self.velocity[None]


class GustWind:
    """``base + gust(t)``: smooth noise in time, a sum of sines with random phases
    per axis, so the wind rises and falls without jumps. ``amplitude`` m/s,
    ``frequency`` Hz (the fastest component)."""

    uniform = True

    def __init__(self, base=(5.0, 0.0, 0.0), amplitude=(3.0, 1.0, 2.0), frequency: float = 0.5, seed: int = 0):
        self.base = np.asarray(check_vec3("base", base))
        self.amplitude = np.asarray(check_vec3("amplitude", amplitude))
        self.frequency = check_scalar("frequency", frequency, positive=True)
        rng = np.random.default_rng(seed)
        self.freqs = self.frequency * np.array([0.23, 0.41, 0.67, 1.0])
        self.phase = rng.uniform(0, 2 * math.pi, (3, 4))

    def sample(self, t: float, centres=None) -> np.ndarray:
        g = np.sin(2 * math.pi * self.freqs[None, :] * t + self.phase).mean(1) * 2.0
        return (self.base + self.amplitude * g)[None]


class FieldWind:
    """Wind from ``fn(points [K, 3], t) -> velocities [K, 3]``, sampled at triangle centres."""

    uniform = False

    def __init__(self, fn):
        if not callable(fn):
            raise ValidationError("FieldWind: fn must be callable")
        self.fn = fn

    def sample(self, t: float, centres) -> np.ndarray:
        v = np.asarray(self.fn(centres, t), dtype=np.float64)
        if v.shape != centres.shape or not np.all(np.isfinite(v)):
            raise ValidationError(f"FieldWind: fn returned shape {v.shape} (want {centres.shape}) or non-finite values")
        return v


class AeroTriangles(Force):
    """Aerodynamic force on every triangle of a cloth.

    Args:
        triangles: ``[T, 3]`` vertex indices.
        density: air density kg/m^3; cd: drag coefficient (flat plate ~1.0-1.3).
        wind: a wind field (default still air).

    On the CPU the triangles run in two launches over two-coloured vertex blocks
    (:func:`~warpanim.sim.particles.forces.colour_runs`), which split over CPU threads with
    bit-identical results.

    Differentiable in :meth:`~warpanim.sim.core.System.rollout` with a :class:`ConstantWind`
    (a field re-sampled on the host between steps would change an array the tape has
    recorded, so gusts and wind fields are refused there); on a system built with
    ``requires_grad``, ``cd_array`` (``[1]``) and ``wind`` (``[1]`` vec3) carry gradients.
    """

    kernel = K.aero_triangles

    def __init__(self, triangles, density: float = 1.225, cd: float = 1.0, wind=None):
        self._tris = triangles
        self.density = check_scalar("density", density, nonnegative=True)
        self.cd = check_scalar("cd", cd, nonnegative=True)
        self.field = wind if wind is not None else ConstantWind()

    def bind(self, model, state) -> None:
        super().bind(model, state)
        t = as_index_array("triangles", self._tris, (None, 3), model.count)
        self.count = len(t)
        self.tris_host = t
        self.tris = wp.array(t, dtype=wp.vec3i, device=model.device)
        # group by the lowest-ranked vertex (banded_rank: the lowest index on a grid; a
        # cyclic rotation keeps the winding) for the kernel and its colour blocks
        rank = banded_rank(state.x.numpy(), np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [0, 2]]]))
        first = np.argmin(rank[t], axis=1) if len(t) else np.zeros(0, dtype=int)
        rows = np.arange(len(t))
        rot = np.stack([t[rows, (first + r) % 3] for r in range(3)], axis=1).reshape(-1, 3)
        order, self._owner, self._start = group_by_owner(rot[:, 0], model.device, rank)
        self._owners = self._owner.shape[0]
        self._packed_host = rot[order]
        self._others = wp.array(self._packed_host[:, 1:].astype(np.int32).copy(), dtype=wp.vec2i, device=model.device)
        self.plan = colour_runs(
            rank[self._owner.numpy()],
            self._start.numpy(),
            rank[self._packed_host].max(axis=1),
            COST_TRIANGLE_NS,
            model.device,
        )
        n = 1 if self.field.uniform else self.count
        g = bool(getattr(model, "requires_grad", False)) and isinstance(self.field, ConstantWind)
        self.wind = wp.zeros(n, dtype=wp.vec3, device=model.device, requires_grad=g)
        self.cd_array = wp.array([self.cd], dtype=float, device=model.device, requires_grad=g)
        self._tris_packed = None  # one triangle a thread, made on the first rollout
        self.before_frame(model, state, 0.0)

    @property
    def differentiable(self) -> bool:
        return isinstance(self.field, ConstantWind)

    def apply_rollout(self, model, state_in, state_out) -> None:
        if self._tris_packed is None:
            self._tris_packed = wp.array(self._packed_host.astype(np.int32), dtype=wp.vec3i, device=model.device)
        if self.count:
            wp.launch(
                KG.aero_triangles,
                self.count,
                inputs=[state_in.x, state_in.v, self._tris_packed, self.wind, 0.5 * self.density, self.cd_array],
                outputs=[state_out.f],
                device=model.device,
            )

    def before_frame(self, model, state, dt: float) -> None:
        """Sample the wind field at the state's time for the coming frame (host, outside
        captured graphs)."""
        t = state.time
        centres = None
        if not self.field.uniform:
            x = state.x.numpy()
            centres = x[self._packed_host].mean(1)  # the kernel's triangle order
        w = self.field.sample(t, centres)
        self.wind.assign(np.asarray(w, dtype=np.float32).reshape(-1, 3))

    def apply(self, model, state) -> None:
        self.plan.launch(
            self.kernel,
            [
                state.x,
                state.v,
                self._owner,
                self._start,
                self._others,
                self.wind,
                int(not self.field.uniform),
                0.5 * self.density * self.cd,
                state.f,
            ],
            model.device,
        )
