"""Grid fluids: the MAC grid model, advection, diffusion, the pressure projection (PCG, multigrid),
smoke sources and obstacles (Bridson, "Fluid Simulation for Computer Graphics")."""

from .forces import Buoyancy, SmokeSource, SphereObstacle
from .model import GridModel, GridState, build_grid
from .solver import GridSolver
from .system import GridSystem, grid_fluid, make_grid_fluid

__all__ = [
    "Buoyancy",
    "GridModel",
    "GridSolver",
    "GridState",
    "GridSystem",
    "build_grid",
    "SmokeSource",
    "SphereObstacle",
    "grid_fluid",
    "make_grid_fluid",
]
