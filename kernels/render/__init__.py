"""Render kernels: ray marching of grid-fluid volumes."""
