"""Grid-fluid kernels: MAC grid, advection, diffusion, projection, multigrid."""
