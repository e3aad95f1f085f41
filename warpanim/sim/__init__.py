"""Physics on one simulation core (:mod:`warpanim.sim.core`): particles, forces,
constraints, emitters, cloth, hair, SPH fluids, grid fluids and marching-cubes surfaces."""

from .aero import AeroTriangles, ConstantWind, FieldWind, GustWind
from .cloth import ClothMesh, check_step, make_cloth, stability_limit
from .colliders import Capsule, MeshCollider, PinTargets, SelfCollision, Sphere
from .constraints import Box, Ground, PeriodicBox, Plane
from .core import Component, Constraint, Force, Model, Solver, Source, State, System
from .dfsph import DFSPH, DFSPHFluid
from .emitter import Emitter
from .eulerian import GridModel, GridState, make_grid_fluid
from .eulerian_forces import Buoyancy, SmokeSource, SphereObstacle, grid_fluid
from .eulerian_solver import GridSolver
from .field_wind import GridDrag, GridWind
from .forces import Drag, Gravity, NBodyGravity, SpringDampers
from .hair import make_hair
from .implicit import ImplicitEuler
from .integrators import ForwardEuler, SymplecticEuler
from .neighbors import SpatialHash, neighbor_lists
from .nozzle import Nozzle, remove_outside
from .particles import ParticleModel, ParticleState, ParticleSystem
from .pcisph import PCISPH, PCISPHFluid
from .sph import WCSPH, XSPH, SPHFluid, box_boundary, calibrated_mass, lattice, make_fluid, mesh_boundary
from .surface import MarchingCubes, marching_cubes

__all__ = [
    # core
    "Component",
    "Constraint",
    "Force",
    "Model",
    "Solver",
    "Source",
    "State",
    "System",
    # particles, forces, constraints, solvers
    "Box",
    "Drag",
    "Emitter",
    "ForwardEuler",
    "Gravity",
    "Ground",
    "ImplicitEuler",
    "NBodyGravity",
    "ParticleModel",
    "ParticleState",
    "ParticleSystem",
    "PeriodicBox",
    "Plane",
    "SpringDampers",
    "SymplecticEuler",
    # cloth and hair
    "AeroTriangles",
    "Capsule",
    "ClothMesh",
    "ConstantWind",
    "FieldWind",
    "GustWind",
    "MeshCollider",
    "PinTargets",
    "SelfCollision",
    "Sphere",
    "check_step",
    "make_cloth",
    "make_hair",
    "stability_limit",
    # fluids and surfaces
    "DFSPH",
    "DFSPHFluid",
    "MarchingCubes",
    "Nozzle",
    "PCISPH",
    "PCISPHFluid",
    "SPHFluid",
    "SpatialHash",
    "WCSPH",
    "XSPH",
    "box_boundary",
    "calibrated_mass",
    "lattice",
    "make_fluid",
    "marching_cubes",
    "mesh_boundary",
    "neighbor_lists",
    "remove_outside",
    # grid fluids
    "Buoyancy",
    "GridDrag",
    "GridModel",
    "GridSolver",
    "GridState",
    "GridWind",
    "SmokeSource",
    "SphereObstacle",
    "grid_fluid",
    "make_grid_fluid",
]
