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


def read_usd_skel(path, *, device=None, root: str | None = None, mesh: str | None = None):
    """``(skeleton, skin or None)`` rebuilt from a UsdSkel file on ``device``; ``root`` picks a
    SkelRoot when the file holds several characters, ``mesh`` a skinned mesh by path. See
    :func:`warpanim.io.usd_skel.read_usd_skel` (imported on use)."""
    from .io.usd_skel import read_usd_skel as impl

    return impl(path, device=device, root=root, mesh=mesh)


def read_usd_skins(path, *, device=None):
    """Every skinned mesh of a UsdSkel file with the skeleton it binds (UsdSkel's rules), as
    :class:`warpanim.io.usd_skel_read.UsdSkinBinding` s. See
    :func:`warpanim.io.usd_skel_read.read_usd_skins` (imported on use)."""
    from .io.usd_skel_read import read_usd_skins as impl

    return impl(path, device=device)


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
    "read_usd_skins",
    "write_usd_skel",
]

# -- rigid bodies (issue 12, the rigid half: bodies, mass properties, body forces, ragdolls) --
from .sim.body_forces import BodyAero, BodyDrag, BodyGravity, BodyParticleSprings, advance_together  # noqa: E402
from .sim.colliders import BodyCollider, BodyPinTargets  # noqa: E402
from .sim.mass import (  # noqa: E402
    MassProperties,
    box_mass,
    capsule_mass,
    compound,
    cylinder_mass,
    mesh_mass,
    parallel_axis,
    principal_axes,
    sphere_mass,
)
from .sim.ragdoll import JointDamping, Ragdoll, fit_boxes_to_skin, ragdoll_from_skel  # noqa: E402
from .sim.rigid import (  # noqa: E402
    RigidBodyBuilder,
    RigidBodyModel,
    RigidBodySolver,
    RigidBodyState,
    RigidBodySystem,
    VelocityStage,
    inv_mass_matrix,
    point_acceleration,
    point_velocity,
)

__all__ += [
    "BodyAero",
    "BodyCollider",
    "BodyDrag",
    "BodyGravity",
    "BodyParticleSprings",
    "BodyPinTargets",
    "JointDamping",
    "MassProperties",
    "Ragdoll",
    "RigidBodyBuilder",
    "RigidBodyModel",
    "RigidBodySolver",
    "RigidBodyState",
    "RigidBodySystem",
    "VelocityStage",
    "advance_together",
    "box_mass",
    "capsule_mass",
    "compound",
    "cylinder_mass",
    "fit_boxes_to_skin",
    "inv_mass_matrix",
    "mesh_mass",
    "parallel_axis",
    "point_acceleration",
    "point_velocity",
    "principal_axes",
    "ragdoll_from_skel",
    "sphere_mass",
]

# rigid contact (branch contact): collision detection, contact and joint solver, primitive tests
from .sim import (  # noqa: E402
    BallJoints,
    Collider,
    ContactSolver,
    closest_point_triangle,
    closest_points_segments,
    ray_box,
    segment_triangle,
)

__all__ += [
    "BallJoints",
    "Collider",
    "ContactSolver",
    "closest_point_triangle",
    "closest_points_segments",
    "ray_box",
    "segment_triangle",
]

# -- locomotion (issue 13, gait branch): analytic two-bone IK, gaits, walkers, built-in creatures
from .gait import Gait, GaitSchedule, Heightfield, Path, Walker, creature_walker, wasp_walker  # noqa: E402
from .gait import preset as gait_preset  # noqa: E402
from .ik.two_bone import TwoBoneIK, two_bone  # noqa: E402
from .rig.creatures import Creature, creature  # noqa: E402

__all__ += [
    "Creature",
    "Gait",
    "GaitSchedule",
    "Heightfield",
    "Path",
    "TwoBoneIK",
    "Walker",
    "creature",
    "creature_walker",
    "gait_preset",
    "two_bone",
    "wasp_walker",
]

# -- inverse kinematics (issue 13: batched Jacobian solvers, CCD, the IK pose layer) --
from . import ik  # noqa: E402
from .ik import FootPlant, Goal, IKLayer, IKResult, IKSolver  # noqa: E402

__all__ += ["FootPlant", "Goal", "IKLayer", "IKResult", "IKSolver", "ik"]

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

# -- batches and sweeps (issue 18, sweep branch): local process pool or Ray; `warpanim sweep` --
from .batch import Manifest, sweep  # noqa: E402

__all__ += ["Manifest", "sweep"]
