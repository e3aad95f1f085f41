"""warpanim: computer animation on NVIDIA Warp, with USD caches.

The public API is re-exported here, grouped by area; see README.md for a tour.
usd-core is imported only where files are read or written (``UsdCache`` and the
``*_usd_*`` functions load it on first use), so the kernels and simulations
import on a bare GPU node.
"""

from .anim import (
    Animation,
    BakedClip,
    BlendState,
    Channel,
    Clip,
    ClipSet,
    CrossDissolve,
    MirrorMap,
    Player,
    PlayerState,
    StateMachine,
    StateMachineState,
    add,
    additive,
    clamp,
    combine,
    lerp,
    mirror,
    scale,
    subtract,
)
from .device import resolve_device
from .errors import ConfigError, ParseError, SimulationError, ValidationError, WarpanimError
from .io.cse169 import read_anim, read_morph, read_skel, read_skin
from .rig import DOF, DofMap, Joint, Morph, Rig, Skeleton, Skin, ball_dofs, free_dofs, hinge_dof
from .sim import (
    DFSPH,
    PCISPH,
    WCSPH,
    XSPH,
    AeroTriangles,
    Box,
    Capsule,
    ClothMesh,
    Component,
    ConstantWind,
    Constraint,
    DFSPHFluid,
    Drag,
    Emitter,
    FieldWind,
    Force,
    ForwardEuler,
    Gravity,
    Ground,
    GustWind,
    ImplicitEuler,
    MarchingCubes,
    MeshCollider,
    Model,
    NBodyGravity,
    Nozzle,
    ParticleModel,
    ParticleState,
    ParticleSystem,
    PCISPHFluid,
    PeriodicBox,
    PinTargets,
    Plane,
    SelfCollision,
    Solver,
    Source,
    SpatialHash,
    Sphere,
    SPHFluid,
    SpringDampers,
    State,
    SymplecticEuler,
    System,
    box_boundary,
    calibrated_mass,
    check_step,
    lattice,
    make_cloth,
    make_fluid,
    make_hair,
    marching_cubes,
    mesh_boundary,
    neighbor_lists,
    remove_outside,
    stability_limit,
)

__version__ = "0.1.0"


def __getattr__(name):
    if name == "UsdCache":  # usd-core on first use
        from .io.usd_cache import UsdCache

        return UsdCache
    raise AttributeError(f"module 'warpanim' has no attribute {name!r}")


def write_usd_skel(
    path,
    skeleton,
    skin=None,
    *,
    animation=None,
    morph_animation=None,
    fps: float = 24.0,
    name: str = "Character",
    baked: bool = False,
    start: int = 0,
):
    """Write ``skeleton`` (and ``skin`` with its blend shapes) to ``path`` as UsdSkel, atomically.

    ``animation``: DOF values ``[T, D]`` (time codes ``start ..``) or a clip sampled at
    ``fps``; ``morph_animation``: blend-shape weights ``[T, M]``; ``name``: the prim
    ``/World/<name>``; ``baked``: also a plain Mesh of skinned points. Returns the path.
    See :func:`warpanim.io.usd_skel.write_usd_skel` (imported on use, so that the kernels
    and simulations import without usd-core, e.g. on a bare GPU node).
    """
    from .io.usd_skel import write_usd_skel as impl

    return impl(
        path,
        skeleton,
        skin,
        animation=animation,
        morph_animation=morph_animation,
        fps=fps,
        name=name,
        baked=baked,
        start=start,
    )


def read_usd_skel(path, *, device=None, root: str | None = None):
    """``(skeleton, skin or None)`` rebuilt from a UsdSkel file on ``device``; ``root`` picks a
    SkelRoot when the file holds several characters. See
    :func:`warpanim.io.usd_skel.read_usd_skel` (imported on use)."""
    from .io.usd_skel import read_usd_skel as impl

    return impl(path, device=device, root=root)


__all__ = [
    # errors
    "ConfigError",
    "ParseError",
    "SimulationError",
    "ValidationError",
    "WarpanimError",
    "resolve_device",
    # rig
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
    # animation
    "Animation",
    "BakedClip",
    "BlendState",
    "Channel",
    "Clip",
    "ClipSet",
    "CrossDissolve",
    "MirrorMap",
    "Player",
    "PlayerState",
    "StateMachine",
    "StateMachineState",
    "add",
    "additive",
    "clamp",
    "combine",
    "lerp",
    "mirror",
    "scale",
    "subtract",
    # simulation core
    "Component",
    "Constraint",
    "Force",
    "Model",
    "Solver",
    "Source",
    "State",
    "System",
    # particles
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
    # files
    "UsdCache",
    "read_anim",
    "read_morph",
    "read_skel",
    "read_skin",
    "read_usd_skel",
    "write_usd_skel",
]

# grid fluids (issue 14: MAC grid, PCG projection, smoke, wind from the grid)
from .sim import (  # noqa: E402
    Buoyancy,
    GridDrag,
    GridModel,
    GridSolver,
    GridState,
    GridWind,
    SmokeSource,
    SphereObstacle,
    grid_fluid,
    make_grid_fluid,
)

__all__ += [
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
