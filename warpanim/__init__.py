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


def write_usd_skel(path, skeleton, skin=None, *, animation=None, morph_animation=None, fps: float = 24.0, name: str = "Character", baked: bool = False, start: int = 0):
    """Write ``skeleton`` (and ``skin`` with its blend shapes) to ``path`` as UsdSkel, atomically.

    ``animation``: DOF values ``[T, D]`` (time codes ``start ..``) or a clip sampled at
    ``fps``; ``morph_animation``: blend-shape weights ``[T, M]``; ``name``: the prim
    ``/World/<name>``; ``baked``: also a plain Mesh of skinned points. Returns the path.
    See :func:`warpanim.io.usd_skel.write_usd_skel` (imported on use, so that the kernels
    and simulations import without usd-core, e.g. on a bare GPU node).
    """
    from .io.usd_skel import write_usd_skel as impl

    return impl(path, skeleton, skin, animation=animation, morph_animation=morph_animation, fps=fps, name=name, baked=baked, start=start)


def read_usd_skel(path, *, device=None, root: str | None = None):
    """``(skeleton, skin or None)`` rebuilt from a UsdSkel file on ``device``; ``root`` picks a
    SkelRoot when the file holds several characters. See
    :func:`warpanim.io.usd_skel.read_usd_skel` (imported on use)."""
    from .io.usd_skel import read_usd_skel as impl

    return impl(path, device=device, root=root)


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
