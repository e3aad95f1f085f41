"""Physics: particle systems, forces, integrators, constraints and emitters."""

from .constraints import Box, Ground, Plane
from .emitter import Emitter
from .forces import Drag, Force, Gravity, NBodyGravity, SpringDampers
from .integrators import ForwardEuler, SymplecticEuler
from .particles import ParticleModel, ParticleState, ParticleSystem

__all__ = [
    "Box",
    "Drag",
    "Emitter",
    "Force",
    "ForwardEuler",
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
