"""Inverse kinematics: batched Jacobian solvers (transpose, SVD pseudo-inverse, damped
least squares), CCD, and IK as a pose layer after clips and blends."""

from .goals import Chain, Goal
from .solve import METHODS, IKResult, IKSolver, solve

__all__ = ["Chain", "Goal", "IKResult", "IKSolver", "METHODS", "solve"]
