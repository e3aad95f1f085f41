"""Grid fluids: the MAC grid model, advection, diffusion, the pressure projection (PCG, multigrid),
smoke sources and obstacles (Bridson, "Fluid Simulation for Computer Graphics")."""

from .forces import Buoyancy, SmokeSource, SphereObstacle, grid_fluid
from .model import GridModel, GridState, make_grid_fluid
from .solver import GridSolver

__all__ = [
    "Buoyancy",
    "GridModel",
    "GridSolver",
    "GridState",
    "SmokeSource",
    "SphereObstacle",
    "grid_fluid",
    "make_grid_fluid",
]
