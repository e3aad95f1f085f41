"""The multigrid preconditioner is a symmetric operator (CG needs one): <M a, b> = <a, M b>.

Equal pre- and post-smoothing sweeps of a symmetric (Jacobi) smoother around a Galerkin-like
restrict/prolong pair make the V-cycle symmetric; a skipped post-smoothing sweep does not."""

import numpy as np
import pytest
import warp as wp

from warpanim.sim.grid.model import build_grid
from warpanim.sim.grid.solver import GridSolver


@pytest.mark.parametrize("shape", [(40, 30), (14, 12, 10)])
def test_the_v_cycle_preconditioner_is_symmetric(shape):
    full = (*shape, 1)[:3] if len(shape) == 2 else shape
    solid = np.zeros(full, dtype=np.int32)
    solid[5:9, 4:8] = 1
    m, s = build_grid(shape, 0.05, boundary="free-slip", solid=solid, device="cpu")
    sol = GridSolver(tol=1e-5, pressure_solver="multigrid")
    sol.bind(m, s)
    mg = sol._fused
    rng = np.random.default_rng(5)
    fluid = (solid.reshape(-1) == 0).astype(np.float64)  # the solver's flat cell order, solids zero

    def apply(vec):
        b = wp.array(vec.astype(np.float32), dtype=float, device="cpu")
        return mg._vcycle(0, b).numpy().astype(np.float64).copy()

    a = rng.standard_normal(fluid.size) * fluid
    b = rng.standard_normal(fluid.size) * fluid
    Ma, Mb = apply(a), apply(b)
    asym = abs(Ma @ b - a @ Mb) / np.sqrt((Ma @ a) * (Mb @ b))
    # measured 3.4e-9 (3D) and 2.0e-10 (2D); one post-smoothing sweep short is 2e-3 .. 7e-3
    assert asym < 1e-8, asym
