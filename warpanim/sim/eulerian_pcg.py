"""A fused Jacobi-PCG for the grid fluid's pressure (kernels in
:mod:`warpanim.kernels.eulerian_pcg`): the alternative to Warp's
``warp.optim.linear.cg`` that :class:`~warpanim.sim.eulerian_solver.GridSolver`
uses by default. Same operator, preconditioner and stopping rule
(``||r|| <= max(tol ||b||, atol)`` from ``x = 0``), four launches an iteration
instead of about seven, float64 dot products; the loop is a ``wp.capture_while``
so it stops on the device inside captured graphs. ``scripts/bench_grid.py``
measures both.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels import eulerian_pcg as K


class FusedPCG:
    """Solve the Poisson rows described by ``flags``/``diag`` (see
    :func:`warpanim.kernels.eulerian_project.classify_cells`) for ``x`` given ``b``."""

    def __init__(self, n_cells: int, shape: wp.vec3i, dx: float, tol: float, atol: float, maxiter: int, device):
        self.n = n_cells
        self.shape = shape
        self.dx2 = dx * dx
        self.inv_dx2 = 1.0 / (dx * dx)
        self.tol, self.atol = float(tol), float(atol)
        self.device = device
        self.r, self.z, self.p, self.q = (wp.zeros(n_cells, dtype=float, device=device) for _ in range(4))
        self.s = wp.zeros(8, dtype=wp.float64, device=device)
        self.state = wp.array([0, 0, int(maxiter)], dtype=wp.int32, device=device)
        self.go = self.state[1:2]

    def kernels(self) -> list:
        return [K.pcg_start]

    def solve(self, b, x, flags, diag) -> None:
        dev, n = self.device, self.n
        self.s.zero_()
        wp.launch(K.pcg_start, dim=n, device=dev, inputs=[b, diag, self.dx2, x, self.r, self.z, self.p, self.s])
        wp.launch(K.pcg_tolerance, dim=1, device=dev, inputs=[self.s, self.state, self.tol, self.atol])

        def body():
            wp.launch(
                K.pcg_apply, dim=n, device=dev, inputs=[self.p, flags, diag, self.shape, self.inv_dx2, self.q, self.s]
            )
            wp.launch(
                K.pcg_update, dim=n, device=dev, inputs=[self.p, self.q, diag, self.dx2, x, self.r, self.z, self.s]
            )
            wp.launch(K.pcg_scalars, dim=1, device=dev, inputs=[self.s, self.state])
            wp.launch(K.pcg_direction, dim=n, device=dev, inputs=[self.z, self.s, self.p])

        wp.capture_while(self.go, body)

    def stats(self) -> tuple[int, float, float]:
        """(iterations, residual ``||r||`` as CG tracks it, tolerance) of the last solve."""
        s = self.s.numpy()
        return int(self.state.numpy()[0]), float(np.sqrt(max(s[3], 0.0))), float(np.sqrt(s[6]))
