"""SPH kernels: smoothing kernels, neighbour lists, WCSPH, PCISPH, DFSPH."""
