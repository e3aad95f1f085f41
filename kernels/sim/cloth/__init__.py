"""Cloth kernels: aerodynamic triangles."""
