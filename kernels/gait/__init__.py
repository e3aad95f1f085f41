"""Gait kernels: foot placement and body motion of the procedural walkers."""
