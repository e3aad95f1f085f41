"""Particles: the particle system, integrators, forces (gravity, drag, springs), planes and boxes,
emitters and nozzles, sphere/capsule/mesh colliders and pins (CSE169 review, "Particle Systems")."""

from .colliders import Capsule, MeshCollider, PinTargets, SelfCollision, Sphere
from .constraints import Box, Ground, PeriodicBox, Plane
from .emitter import Emitter
from .forces import Drag, Gravity, NBodyGravity, SpringDampers
from .implicit import ImplicitEuler
from .integrators import ForwardEuler, SymplecticEuler
from .nozzle import Nozzle, remove_outside
from .system import ParticleModel, ParticleState, ParticleSystem

__all__ = [
    "Box",
    "Capsule",
    "Drag",
    "Emitter",
    "ForwardEuler",
    "Gravity",
    "Ground",
    "ImplicitEuler",
    "MeshCollider",
    "NBodyGravity",
    "Nozzle",
    "ParticleModel",
    "ParticleState",
    "ParticleSystem",
    "PeriodicBox",
    "PinTargets",
    "Plane",
    "SelfCollision",
    "Sphere",
    "SpringDampers",
    "SymplecticEuler",
    "remove_outside",
]


def __getattr__(name):  # the old module warpanim.sim.particles: its other names, with a DeprecationWarning
    from ..._moved import old_module_attr

    return old_module_attr(__name__, name)
