"""warpanim: computer animation on NVIDIA Warp, with USD caches.

The public API is re-exported here; see README.md for a tour.
"""

from .errors import ConfigError, ParseError, SimulationError, ValidationError, WarpanimError
from .device import resolve_device
from .sim import (
    Box,
    Drag,
    Emitter,
    Force,
    ForwardEuler,
    Gravity,
    Ground,
    NBodyGravity,
    ParticleModel,
    ParticleState,
    ParticleSystem,
    Plane,
    SpringDampers,
    SymplecticEuler,
)

__version__ = "0.1.0"

__all__ = [
    "Box",
    "ConfigError",
    "Drag",
    "Emitter",
    "Force",
    "ForwardEuler",
    "Gravity",
    "Ground",
    "NBodyGravity",
    "ParseError",
    "ParticleModel",
    "ParticleState",
    "ParticleSystem",
    "Plane",
    "SimulationError",
    "SpringDampers",
    "SymplecticEuler",
    "ValidationError",
    "WarpanimError",
    "resolve_device",
]
