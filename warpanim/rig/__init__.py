"""Rigging: skeletons and FK, smooth skinning, blend shapes, DOF mapping, rigs."""

from .skeleton import DOF, Joint, Skeleton, ball_dofs, free_dofs, hinge_dof

__all__ = ["DOF", "Joint", "Skeleton", "ball_dofs", "free_dofs", "hinge_dof"]
