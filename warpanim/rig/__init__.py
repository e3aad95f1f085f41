"""Rigging: skeletons and FK, smooth skinning, blend shapes, DOF mapping, rigs."""

from .dofmap import DofMap
from .morph import Morph
from .rig import Rig
from .skeleton import DOF, Joint, Skeleton, ball_dofs, free_dofs, hinge_dof
from .skin import Skin

__all__ = ["DOF", "DofMap", "Joint", "Morph", "Rig", "Skeleton", "Skin", "ball_dofs", "free_dofs", "hinge_dof"]
