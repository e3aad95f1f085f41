"""Inverse kinematics: batched Jacobian solvers (transpose, SVD pseudo-inverse, damped
least squares), CCD, the analytic two-bone solver, and IK as a pose layer after clips
and blends."""

from .goals import Chain, Goal
from .layer import FootPlant, IKLayer, look_at_goal
from .solve import METHODS, IKResult, IKSolver, solve
from .two_bone import two_bone  # noqa: F401

__all__ = [
    "Chain",
    "FootPlant",
    "Goal",
    "IKLayer",
    "IKResult",
    "IKSolver",
    "METHODS",
    "look_at_goal",
    "solve",
    "two_bone",
]
