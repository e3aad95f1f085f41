"""Geometry: closest points, ray and segment tests, marching-cubes surfaces."""

from .primitives import closest_point_triangle, closest_points_segments, ray_box, segment_triangle
from .surface import MarchingCubes, marching_cubes

__all__ = [
    "MarchingCubes",
    "closest_point_triangle",
    "closest_points_segments",
    "marching_cubes",
    "ray_box",
    "segment_triangle",
]
