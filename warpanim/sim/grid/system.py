"""The grid-fluid system: one factory, :func:`make_grid_fluid`, as ``make_fluid`` and ``make_cloth``
are for SPH and cloth."""

from __future__ import annotations

import warnings

from ..core import System
from .model import build_grid
from .solver import GridSolver


class GridSystem(System):
    """A grid fluid's :class:`~warpanim.sim.core.System` (model, state, :class:`GridSolver`).

    Unpacking it as ``model, state = build_grid(...)`` (what ``make_grid_fluid`` returned
    before it built the system) still works for one release, with a DeprecationWarning
    naming :func:`~warpanim.sim.grid.model.build_grid`."""

    def __iter__(self):
        warnings.warn(
            "make_grid_fluid now returns the System; for (model, state) call build_grid (same arguments); "
            "unpacking goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return iter((self.model, self.state))


def make_grid_fluid(shape, dx: float, solver: GridSolver | None = None, **kwargs) -> GridSystem:
    """A grid fluid ready to step: :func:`~warpanim.sim.grid.model.build_grid` (same arguments:
    ``shape`` cells, cell size ``dx`` in m, ``origin``, boundaries, initial fields, ``device``) with
    ``solver`` (default :class:`GridSolver`)."""
    model, state = build_grid(shape, dx, **kwargs)
    return GridSystem(model, state, solver or GridSolver())


def grid_fluid(shape, dx: float, solver: GridSolver | None = None, **kwargs) -> GridSystem:
    """Deprecated name of :func:`make_grid_fluid` (goes in the next release)."""
    warnings.warn("grid_fluid is now make_grid_fluid", DeprecationWarning, stacklevel=2)
    return make_grid_fluid(shape, dx, solver, **kwargs)
