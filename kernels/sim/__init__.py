"""Simulation kernels, one folder per domain, mirroring ``warpanim/sim/``."""
