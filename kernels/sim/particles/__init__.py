"""Particle kernels: integrators, forces, planes, colliders, emitters."""
