"""SPH fluids: the fluid model, neighbour search, smoothing kernels, WCSPH, PCISPH and DFSPH
(CSE169 review, "Fluids"; Muller 2003, Solenthaler 2009, Bender 2015).

One model, three solvers: :class:`SPHOptions` (every option, checked once),
:class:`SPHSolver` (the shared fluid model: boundary particles :class:`SPHBoundary`, the
Verlet list :class:`VerletList` in the state, densities and the non-pressure forces) and
its solvers :class:`WCSPH` (= ``SPHFluid``), :class:`PCISPH` (= ``PCISPHFluid``) and
:class:`DFSPH` (= ``DFSPHFluid``)."""

from .boundary import SPHBoundary
from .dfsph import DFSPH, DFSPHFluid
from .fluid import (
    XSPH,
    boundary_gap,
    box_boundary,
    calibrated_mass,
    cfl_substeps,
    fluid_box_boundary,
    lattice,
    make_fluid,
    mesh_boundary,
)
from .model import SPHSolver, VerletList
from .neighbors import SpatialHash, grid_query, neighbor_lists, verlet_lists
from .options import SPHOptions
from .pcisph import PCISPH, PCISPHFluid
from .wcsph import WCSPH, SPHFluid

__all__ = [
    "DFSPH",
    "DFSPHFluid",
    "PCISPH",
    "PCISPHFluid",
    "SPHBoundary",
    "SPHFluid",
    "SPHOptions",
    "SPHSolver",
    "SpatialHash",
    "VerletList",
    "WCSPH",
    "XSPH",
    "boundary_gap",
    "box_boundary",
    "calibrated_mass",
    "cfl_substeps",
    "fluid_box_boundary",
    "grid_query",
    "lattice",
    "make_fluid",
    "mesh_boundary",
    "neighbor_lists",
    "verlet_lists",
]


def __getattr__(name):  # the old module warpanim.sim.sph: its other names, with a DeprecationWarning
    from ..._moved import old_module_attr

    return old_module_attr(__name__, name)
