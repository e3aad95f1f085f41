"""warpanim: computer animation on NVIDIA Warp, with USD caches.

The public names, grouped by area, each listed once in :data:`EXPORTS` as
``name: "module"`` (or ``"module:attribute"``). They load on first use, so
``import warpanim`` is fast and imports neither usd-core (``pxr``) nor a
domain until one is used: the kernels and simulations run on a bare GPU node.
"""

from __future__ import annotations

import importlib

from . import _moved
from .device import resolve_device as resolve_device  # also quiets Warp's start-up chatter
from .errors import ConfigError as ConfigError
from .errors import GradientError as GradientError
from .errors import ParseError as ParseError
from .errors import SimulationError as SimulationError
from .errors import ValidationError as ValidationError
from .errors import WarpanimError as WarpanimError

__version__ = "0.1.0"

_moved.install()

SUBPACKAGES = ("anim", "batch", "gait", "ik", "io", "kernels", "parallel", "render", "rig", "scenes", "sim")
# errors and devices are imported above; everything else loads on first use
EXPORTS = {
    # rig: skeletons, DOFs, skins, blend shapes, creatures
    "DOF": "warpanim.rig",
    "DofMap": "warpanim.rig",
    "Joint": "warpanim.rig",
    "Morph": "warpanim.rig",
    "Rig": "warpanim.rig",
    "Skeleton": "warpanim.rig",
    "Skin": "warpanim.rig",
    "ball_dofs": "warpanim.rig",
    "free_dofs": "warpanim.rig",
    "hinge_dof": "warpanim.rig",
    "Creature": "warpanim.rig.creatures",
    "creature": "warpanim.rig.creatures",
    # animation: channels, clips, player, blending, state machines
    "Animation": "warpanim.anim",
    "BakedClip": "warpanim.anim",
    "BlendLayer": "warpanim.anim",
    "BlendState": "warpanim.anim",
    "Channel": "warpanim.anim",
    "Clip": "warpanim.anim",
    "ClipSet": "warpanim.anim",
    "CrossDissolve": "warpanim.anim",
    "MirrorMap": "warpanim.anim",
    "Player": "warpanim.anim",
    "PlayerState": "warpanim.anim",
    "RootMotionPlayer": "warpanim.anim",
    "RootTrack": "warpanim.anim",
    "StateMachine": "warpanim.anim",
    "StateMachineState": "warpanim.anim",
    "add": "warpanim.anim",
    "additive": "warpanim.anim",
    "blend_poses": "warpanim.anim",
    "clamp": "warpanim.anim",
    "combine": "warpanim.anim",
    "extract_root_motion": "warpanim.anim",
    "lerp": "warpanim.anim",
    "match_joints": "warpanim.anim",
    "mirror": "warpanim.anim",
    "retarget": "warpanim.anim",
    "root_motion_pose": "warpanim.anim",
    "scale": "warpanim.anim",
    "slerp": "warpanim.anim",
    "subtract": "warpanim.anim",
    # inverse kinematics
    "ik": "warpanim.ik:",
    "FootPlant": "warpanim.ik",
    "Goal": "warpanim.ik",
    "IKLayer": "warpanim.ik",
    "IKResult": "warpanim.ik",
    "IKSolver": "warpanim.ik",
    "TwoBoneIK": "warpanim.ik.two_bone",
    "two_bone": "warpanim.ik.two_bone",
    # gaits and walkers
    "Gait": "warpanim.gait",
    "GaitSchedule": "warpanim.gait",
    "Heightfield": "warpanim.gait",
    "Path": "warpanim.gait",
    "Walker": "warpanim.gait",
    "creature_walker": "warpanim.gait",
    "gait_preset": "warpanim.gait:preset",
    "wasp_walker": "warpanim.gait",
    # simulation core: Model / State / Solver / System
    "Component": "warpanim.sim.core",
    "Constraint": "warpanim.sim.core",
    "Force": "warpanim.sim.core",
    "Model": "warpanim.sim.core",
    "Solver": "warpanim.sim.core",
    "Source": "warpanim.sim.core",
    "State": "warpanim.sim.core",
    "System": "warpanim.sim.core",
    # particles
    "Capsule": "warpanim.sim.particles.colliders",
    "MeshCollider": "warpanim.sim.particles.colliders",
    "PinTargets": "warpanim.sim.particles.colliders",
    "SelfCollision": "warpanim.sim.particles.colliders",
    "Sphere": "warpanim.sim.particles.colliders",
    "Box": "warpanim.sim.particles.constraints",
    "Ground": "warpanim.sim.particles.constraints",
    "PeriodicBox": "warpanim.sim.particles.constraints",
    "Plane": "warpanim.sim.particles.constraints",
    "Emitter": "warpanim.sim.particles.emitter",
    "Drag": "warpanim.sim.particles.forces",
    "Gravity": "warpanim.sim.particles.forces",
    "NBodyGravity": "warpanim.sim.particles.forces",
    "SpringDampers": "warpanim.sim.particles.forces",
    "ImplicitEuler": "warpanim.sim.particles.implicit",
    "ForwardEuler": "warpanim.sim.particles.integrators",
    "SymplecticEuler": "warpanim.sim.particles.integrators",
    "Nozzle": "warpanim.sim.particles.nozzle",
    "remove_outside": "warpanim.sim.particles.nozzle",
    "ParticleModel": "warpanim.sim.particles.system",
    "ParticleState": "warpanim.sim.particles.system",
    "ParticleSystem": "warpanim.sim.particles.system",
    # cloth and hair
    "AeroTriangles": "warpanim.sim.cloth.aero",
    "ConstantWind": "warpanim.sim.cloth.aero",
    "FieldWind": "warpanim.sim.cloth.aero",
    "GustWind": "warpanim.sim.cloth.aero",
    "ClothMesh": "warpanim.sim.cloth.cloth",
    "check_step": "warpanim.sim.cloth.cloth",
    "make_cloth": "warpanim.sim.cloth.cloth",
    "stability_limit": "warpanim.sim.cloth.cloth",
    "make_hair": "warpanim.sim.cloth.hair",
    # rigid bodies
    "RigidBodyBuilder": "warpanim.sim.rigid.bodies",
    "RigidBodyModel": "warpanim.sim.rigid.bodies",
    "RigidBodySolver": "warpanim.sim.rigid.bodies",
    "RigidBodyState": "warpanim.sim.rigid.bodies",
    "RigidBodySystem": "warpanim.sim.rigid.bodies",
    "VelocityStage": "warpanim.sim.rigid.bodies",
    "inv_mass_matrix": "warpanim.sim.rigid.bodies",
    "point_acceleration": "warpanim.sim.rigid.bodies",
    "point_velocity": "warpanim.sim.rigid.bodies",
    "Collider": "warpanim.sim.rigid.collide",
    "ContactSolver": "warpanim.sim.rigid.contact",
    "BodyAero": "warpanim.sim.rigid.forces",
    "BodyDrag": "warpanim.sim.rigid.forces",
    "BodyGravity": "warpanim.sim.rigid.forces",
    "BallJoints": "warpanim.sim.rigid.joints",
    "MassProperties": "warpanim.sim.rigid.mass",
    "box_mass": "warpanim.sim.rigid.mass",
    "capsule_mass": "warpanim.sim.rigid.mass",
    "compound": "warpanim.sim.rigid.mass",
    "cylinder_mass": "warpanim.sim.rigid.mass",
    "mesh_mass": "warpanim.sim.rigid.mass",
    "parallel_axis": "warpanim.sim.rigid.mass",
    "principal_axes": "warpanim.sim.rigid.mass",
    "sphere_mass": "warpanim.sim.rigid.mass",
    "JointDamping": "warpanim.sim.rigid.ragdoll",
    "Ragdoll": "warpanim.sim.rigid.ragdoll",
    "fit_boxes_to_skin": "warpanim.sim.rigid.ragdoll",
    "ragdoll_from_skel": "warpanim.sim.rigid.ragdoll",
    # SPH fluids
    "SPHBoundary": "warpanim.sim.sph.boundary",
    "DFSPH": "warpanim.sim.sph.dfsph",
    "DFSPHFluid": "warpanim.sim.sph.dfsph",
    "XSPH": "warpanim.sim.sph.fluid",
    "boundary_gap": "warpanim.sim.sph.fluid",
    "box_boundary": "warpanim.sim.sph.fluid",
    "calibrated_mass": "warpanim.sim.sph.fluid",
    "cfl_substeps": "warpanim.sim.sph.fluid",
    "fluid_box_boundary": "warpanim.sim.sph.fluid",
    "lattice": "warpanim.sim.sph.fluid",
    "make_fluid": "warpanim.sim.sph.fluid",
    "mesh_boundary": "warpanim.sim.sph.fluid",
    "SPHSolver": "warpanim.sim.sph.model",
    "VerletList": "warpanim.sim.sph.model",
    "SpatialHash": "warpanim.sim.sph.neighbors",
    "grid_query": "warpanim.sim.sph.neighbors",
    "neighbor_lists": "warpanim.sim.sph.neighbors",
    "verlet_lists": "warpanim.sim.sph.neighbors",
    "SPHOptions": "warpanim.sim.sph.options",
    "PCISPH": "warpanim.sim.sph.pcisph",
    "PCISPHFluid": "warpanim.sim.sph.pcisph",
    "SPHFluid": "warpanim.sim.sph.wcsph",
    "WCSPH": "warpanim.sim.sph.wcsph",
    # grid fluids
    "Buoyancy": "warpanim.sim.grid.forces",
    "SmokeSource": "warpanim.sim.grid.forces",
    "SphereObstacle": "warpanim.sim.grid.forces",
    "grid_fluid": "warpanim.sim.grid.system",
    "GridModel": "warpanim.sim.grid.model",
    "GridState": "warpanim.sim.grid.model",
    "build_grid": "warpanim.sim.grid.model",
    "GridSystem": "warpanim.sim.grid.system",
    "make_grid_fluid": "warpanim.sim.grid.system",
    "GridSolver": "warpanim.sim.grid.solver",
    # geometry and surfaces
    "closest_point_triangle": "warpanim.sim.geometry.primitives",
    "closest_points_segments": "warpanim.sim.geometry.primitives",
    "ray_box": "warpanim.sim.geometry.primitives",
    "segment_triangle": "warpanim.sim.geometry.primitives",
    "MarchingCubes": "warpanim.sim.geometry.surface",
    "marching_cubes": "warpanim.sim.geometry.surface",
    # coupling between domains
    "BodyCollider": "warpanim.sim.coupling.body_colliders",
    "BodyPinTargets": "warpanim.sim.coupling.body_colliders",
    "BodyParticleSprings": "warpanim.sim.coupling.body_springs",
    "advance_together": "warpanim.sim.coupling.body_springs",
    "GridDrag": "warpanim.sim.coupling.grid_wind",
    "GridWind": "warpanim.sim.coupling.grid_wind",
    "RigidBoundary": "warpanim.sim.coupling.sph_rigid",
    "body_surface_samples": "warpanim.sim.coupling.sph_rigid",
    # files: course formats and USD (usd-core loads on first use)
    "read_anim": "warpanim.io.cse169",
    "read_bvh": "warpanim.io.bvh",
    "write_bvh": "warpanim.io.bvh",
    "read_morph": "warpanim.io.cse169",
    "read_skel": "warpanim.io.cse169",
    "read_skin": "warpanim.io.cse169",
    "read_usd_anim": "warpanim.io.usd_anim",
    "UsdCache": "warpanim.io.usd_cache",
    "read_usd_skel": "warpanim.io.usd_skel",
    "write_usd_skel": "warpanim.io.usd_skel",
    "read_usd_skins": "warpanim.io.usd_skel_read",
    # batches and sweeps
    "Manifest": "warpanim.batch",
    "sweep": "warpanim.batch",
}
__all__ = sorted(
    [
        *EXPORTS,
        "ConfigError",
        "GradientError",
        "ParseError",
        "SimulationError",
        "ValidationError",
        "WarpanimError",
        "resolve_device",
    ]
)


def __getattr__(name: str):
    target = EXPORTS.get(name)
    if target is None and name in SUBPACKAGES:
        return importlib.import_module(f"warpanim.{name}")
    if target is None:
        raise AttributeError(f"module 'warpanim' has no attribute {name!r}")
    module, colon, attr = target.partition(":")
    value = importlib.import_module(module)  # "module:" names the module itself
    if not colon or attr:
        value = getattr(value, attr or name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(EXPORTS))
