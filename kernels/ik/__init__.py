"""Inverse-kinematics kernels: Jacobian solvers, CCD, the analytic two-bone solve."""
