"""Physics: particle systems, forces, integrators, constraints and emitters."""

from .aero import AeroTriangles, ConstantWind, FieldWind, GustWind
from .cloth import ClothMesh, check_step, make_cloth, stability_limit
from .colliders import Capsule, MeshCollider, PinTargets, SelfCollision, Sphere
from .constraints import Box, Ground, PeriodicBox, Plane
from .hair import make_hair
from .emitter import Emitter
from .forces import Drag, Force, Gravity, NBodyGravity, SpringDampers
from .implicit import ImplicitEuler
from .integrators import ForwardEuler, SymplecticEuler
from .particles import ParticleModel, ParticleState, ParticleSystem

__all__ = [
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
    "Box",
    "PeriodicBox",
    "Drag",
    "Emitter",
    "Force",
    "ForwardEuler",
    "ImplicitEuler",
    "Gravity",
    "Ground",
    "NBodyGravity",
    "ParticleModel",
    "ParticleState",
    "ParticleSystem",
    "Plane",
    "SpringDampers",
    "SymplecticEuler",
]
