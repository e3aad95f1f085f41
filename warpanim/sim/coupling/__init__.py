"""Coupling: the only domain that joins two others (particles on bodies, SPH around bodies, wind
from a grid fluid), through the named fields of their states."""

from .body_colliders import BodyCollider, BodyPinTargets
from .body_springs import BodyParticleSprings, advance_together
from .grid_wind import GridDrag, GridWind
from .sph_rigid import RigidBoundary, body_surface_samples

__all__ = [
    "BodyCollider",
    "BodyParticleSprings",
    "BodyPinTargets",
    "GridDrag",
    "GridWind",
    "RigidBoundary",
    "advance_together",
    "body_surface_samples",
]
