"""Wind from a grid fluid: other systems (particles, cloth, hair) feel the grid's air.

Coupling goes through the named fields of the grid's state (``u``, ``v``, ``w``),
never through the solver's internals:

- :func:`sample_velocity` samples the MAC velocity at any points (trilinear,
  clamped to the grid);
- :class:`GridWind` is a wind field for :class:`~warpanim.sim.cloth.aero.AeroTriangles`
  (cloth, flags): sampled at the triangle centres before each frame;
- :class:`GridDrag` is a particle :class:`~warpanim.sim.core.Force`: quadratic drag
  against the grid air, sampled in the kernel every step (graph-safe: it reads the
  grid state's arrays in place).

One-way: the grid does not feel the cloth or particles.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.coupling import grid_wind as K
from ...validate import as_float_array, check_positive, check_scalar
from ..core import Force


def _grid(grid):
    """``(model, state)`` of a grid fluid given as a System or a (model, state) pair."""
    model, state = (grid.model, grid.state) if hasattr(grid, "model") else grid
    for name in ("u", "v", "w"):
        if name not in state.fields:
            raise ValidationError(f"grid wind: the state has no {name!r} field (not a grid fluid)")
    return model, state


def sample_velocity(grid, points) -> np.ndarray:
    """Grid velocity (m/s) ``[K, 3]`` at world points ``[K, 3]`` (m)."""
    model, state = _grid(grid)
    p = as_float_array("points", points, (None, 3))
    out = wp.zeros(len(p), dtype=wp.vec3, device=model.device)
    if len(p):
        wp.launch(
            K.sample_points,
            dim=len(p),
            device=model.device,
            inputs=[
                state.u,
                state.v,
                state.w,
                wp.array(p.astype(np.float32), dtype=wp.vec3, device=model.device),
                wp.vec3(*model.origin),
                1.0 / model.dx,
                model.dim,
                out,
            ],
        )
    return out.numpy().astype(np.float64)


class GridWind:
    """A wind field (the :class:`~warpanim.sim.cloth.aero.ConstantWind` interface) that samples a
    grid fluid's velocity at the cloth's triangle centres; ``scale`` multiplies it."""

    uniform = False

    def __init__(self, grid, scale: float = 1.0):
        self.grid = grid
        _grid(grid)
        self.scale = check_scalar("scale", scale)

    def sample(self, t: float, centres) -> np.ndarray:
        return self.scale * sample_velocity(self.grid, centres)


class GridDrag(Force):
    """Drag of particles in the grid fluid's air: ``f = -1/2 rho c_d a |r| r``,
    ``r = v - v_air(x)`` (m/s), with ``rho`` the air density (kg/m^3), ``c_d`` the drag
    coefficient and ``a`` the cross-section (m^2, default ``pi r^2``)."""

    kernel = K.grid_drag

    def __init__(self, grid, density: float = 1.225, cd: float = 0.47, area=None):
        self.grid_model, self.grid_state = _grid(grid)
        self.density = check_scalar("density", density, nonnegative=True)
        self.cd = check_scalar("cd", cd, nonnegative=True)
        self._area = area

    def bind(self, model, state) -> None:
        super().bind(model, state)
        if self.grid_model.device != model.device:
            raise ValidationError(f"GridDrag: the grid is on {self.grid_model.device}, the particles on {model.device}")
        if self._area is None:
            a = math.pi * model.radius_host**2
        else:
            a = as_float_array("area", self._area, (model.count,), broadcast=True)
            check_positive("area", a, allow_zero=True)
        self.area = wp.array(np.broadcast_to(a, (model.count,)).astype(np.float32), dtype=float, device=model.device)

    def apply(self, model, state) -> None:
        g, gs = self.grid_model, self.grid_state
        wp.launch(
            K.grid_drag,
            dim=model.count,
            device=model.device,
            inputs=[
                gs.u,
                gs.v,
                gs.w,
                wp.vec3(*g.origin),
                1.0 / g.dx,
                g.dim,
                state.x,
                state.v,
                self.area,
                state.alive,
                0.5 * self.density * self.cd,
                state.f,
            ],
        )
