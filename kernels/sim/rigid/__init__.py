"""Rigid-body kernels: integration, shapes, collision, contact and joint solve."""
