"""Rig kernels: forward kinematics, DOF mapping, linear and dual-quaternion skinning."""
