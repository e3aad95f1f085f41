"""Inverse kinematics: batched Jacobian solvers (transpose, SVD pseudo-inverse, damped
least squares), CCD, and IK as a pose layer after clips and blends."""

from .goals import Chain, Goal
from .layer import FootPlant, IKLayer, look_at_goal
from .solve import METHODS, IKResult, IKSolver, solve

__all__ = ["Chain", "FootPlant", "Goal", "IKLayer", "IKResult", "IKSolver", "METHODS", "look_at_goal", "solve"]
