"""Coupling kernels: particles against bodies, SPH with bodies, wind from a grid."""
