"""Rigid bodies: bodies, mass properties, body forces, collision detection, the contact and joint
solver, ragdolls (CSE169 review, "Rigid Bodies"; Baraff 1997)."""

from .bodies import (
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
from .collide import Collider
from .contact import ContactSolver
from .forces import BodyAero, BodyDrag, BodyGravity
from .joints import BallJoints
from .mass import (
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
from .ragdoll import JointDamping, Ragdoll, fit_boxes_to_skin, ragdoll_from_skel

__all__ = [
    "BallJoints",
    "BodyAero",
    "BodyDrag",
    "BodyGravity",
    "Collider",
    "ContactSolver",
    "JointDamping",
    "MassProperties",
    "Ragdoll",
    "RigidBodyBuilder",
    "RigidBodyModel",
    "RigidBodySolver",
    "RigidBodyState",
    "RigidBodySystem",
    "VelocityStage",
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


def __getattr__(name):  # the old module warpanim.sim.rigid: its other names, with a DeprecationWarning
    from ..._moved import old_module_attr

    return old_module_attr(__name__, name)
