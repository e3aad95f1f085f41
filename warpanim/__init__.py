"""warpanim: computer animation on NVIDIA Warp, with USD caches.

The public API is re-exported here; see README.md for a tour.
"""

from .anim import BakedClip, BlendState, Channel, Clip, ClipSet, CrossDissolve, MirrorMap, Player, StateMachine
from .errors import ConfigError, ParseError, SimulationError, ValidationError, WarpanimError
from .device import resolve_device
from .io.cse169 import read_anim, read_morph, read_skel, read_skin
from .rig import DOF, DofMap, Joint, Morph, Rig, Skeleton, Skin, ball_dofs, free_dofs, hinge_dof
from .sim import (
    AeroTriangles,
    Capsule,
    ClothMesh,
    ConstantWind,
    FieldWind,
    GustWind,
    MeshCollider,
    PinTargets,
    SelfCollision,
    Sphere,
    check_step,
    make_cloth,
    make_hair,
    stability_limit,
    Box,
    PeriodicBox,
    Drag,
    Emitter,
    Force,
    ForwardEuler,
    ImplicitEuler,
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


def write_usd_skel(*args, **kwargs):
    """See :func:`warpanim.io.usd_skel.write_usd_skel` (imported on use, so that the kernels
    and simulations import without usd-core, e.g. on a bare GPU node)."""
    from .io.usd_skel import write_usd_skel as impl

    return impl(*args, **kwargs)


def read_usd_skel(*args, **kwargs):
    """See :func:`warpanim.io.usd_skel.read_usd_skel` (imported on use)."""
    from .io.usd_skel import read_usd_skel as impl

    return impl(*args, **kwargs)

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
    "BakedClip",
    "BlendState",
    "Channel",
    "Clip",
    "ClipSet",
    "CrossDissolve",
    "MirrorMap",
    "Player",
    "StateMachine",
    "DOF",
    "DofMap",
    "Joint",
    "Morph",
    "Rig",
    "Skeleton",
    "Skin",
    "ball_dofs",
    "free_dofs",
    "hinge_dof",
    "read_anim",
    "read_morph",
    "read_skel",
    "read_skin",
    "read_usd_skel",
    "write_usd_skel",
    "Box",
    "PeriodicBox",
    "ConfigError",
    "Drag",
    "Emitter",
    "Force",
    "ForwardEuler",
    "ImplicitEuler",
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
