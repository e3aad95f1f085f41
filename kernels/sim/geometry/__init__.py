"""Geometry kernels: primitives, marching cubes."""
