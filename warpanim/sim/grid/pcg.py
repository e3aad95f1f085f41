"""A fused Jacobi-PCG for the grid fluid's pressure (kernels in
:mod:`warpanim.kernels.sim.grid.pcg`): the alternative to Warp's
``warp.optim.linear.cg`` that :class:`~warpanim.sim.grid.solver.GridSolver`
uses by default. Same operator, preconditioner and stopping rule
(``||r|| <= max(tol ||b||, atol)`` from ``x = 0``), four launches an iteration
instead of about seven, float64 dot products; the loop is a ``wp.capture_while``
so it stops on the device inside captured graphs. ``scripts/bench_grid.py``
measures both.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...kernels.sim.grid import pcg as K


class FusedPCG:
    """Solve the Poisson rows described by ``flags``/``diag`` (see
    :func:`warpanim.kernels.sim.grid.project.classify_cells`) for ``x`` given ``b``."""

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


class MultigridPCG(FusedPCG):
    """CG preconditioned by a geometric multigrid V-cycle (:mod:`warpanim.kernels.sim.grid.multigrid`):
    far fewer iterations than Jacobi-PCG on large grids, each one a V-cycle dearer."""

    def __init__(
        self,
        n_cells,
        shape,
        dx,
        tol,
        atol,
        maxiter,
        device,
        dim,
        bc,
        closed=False,
        sweeps=2,
        omega=2.0 / 3.0,
        coarse_sweeps=40,
        coarsest=512,
    ):
        super().__init__(n_cells, shape, dx, tol, atol, maxiter, device)
        self.closed = closed
        self.acc = wp.zeros(2, dtype=wp.float64, device=device)
        self.dim, self.bc, self.sweeps, self.omega, self.coarse_sweeps = dim, bc, sweeps, omega, coarse_sweeps
        self.levels = []  # (shape vec3i, cells, coef, solid, kind, flags, diag, x, tmp, b)
        s = tuple(int(c) for c in (shape[0], shape[1], shape[2]))
        coef = self.inv_dx2
        while True:
            cells = s[0] * s[1] * s[2]
            arrays = [
                wp.zeros(s, dtype=wp.int32, device=device),
                wp.zeros((s[0] + 2, s[1] + 2, s[2] + 2), dtype=wp.int32, device=device),
            ]
            arrays += [wp.zeros(cells, dtype=wp.int32, device=device), wp.ones(cells, dtype=float, device=device)]
            arrays += [wp.zeros(cells, dtype=float, device=device) for _ in range(3)]
            self.levels.append((wp.vec3i(*s), cells, coef, *arrays))
            if cells <= coarsest or min(c for c in s[:dim]) <= 2:
                break
            s = tuple((c + 1) // 2 for c in s[:dim]) + ((1,) if dim == 2 else ())
            coef *= 2.0 ** (dim - 1)

    def update(self, solid, flags, diag) -> None:
        """Rebuild every level's rows from the fine obstacle mask (at bind and when solids move)."""
        from ...kernels.sim.grid import multigrid as M
        from ...kernels.sim.grid import project as KP

        dev = self.device
        self.flags0, self.diag0 = flags, diag
        prev = solid
        for lvl, (n, cells, _coef, sol, kind, fl, dg, *_rest) in enumerate(self.levels):
            if lvl == 0:
                wp.copy(sol, solid)
                continue
            wp.launch(M.coarsen_solid, dim=sol.shape, device=dev, inputs=[prev, sol])
            wp.launch(KP.fill_kinds, dim=kind.shape, device=dev, inputs=[sol, self.bc, n, kind])
            wp.launch(KP.classify_cells, dim=cells, device=dev, inputs=[kind, self.bc, n, self.dim, fl, dg])
            prev = sol

    def _rows(self, lvl):
        n, cells, coef, sol, kind, fl, dg, x, tmp, b = self.levels[lvl]
        if lvl == 0:
            fl, dg = self.flags0, self.diag0
        return n, cells, coef, fl, dg, x, tmp, b

    def _vcycle(self, lvl, b):
        """``x_lvl = M b`` (returns the buffer holding it)."""
        from ...kernels.sim.grid import multigrid as M

        dev = self.device
        n, cells, coef, fl, dg, x, tmp, _ = self._rows(lvl)
        last = lvl == len(self.levels) - 1
        count = self.coarse_sweeps if last else self.sweeps
        wp.launch(M.smooth_from_zero, dim=cells, device=dev, inputs=[b, dg, coef, self.omega, x])
        cur, other = x, tmp
        for _ in range(count - 1):
            wp.launch(M.smooth, dim=cells, device=dev, inputs=[cur, b, fl, dg, n, coef, self.omega, other])
            cur, other = other, cur
        if last:
            return cur
        nc, _, _, _, _, _, _, bc = self._rows(lvl + 1)
        bc.zero_()
        wp.launch(M.residual_restrict, dim=cells, device=dev, inputs=[cur, b, fl, dg, n, coef, nc, bc])
        xc = self._vcycle(lvl + 1, bc)
        wp.launch(M.prolong_add, dim=cells, device=dev, inputs=[xc, nc, fl, n, cur])
        for _ in range(self.sweeps):
            wp.launch(M.smooth, dim=cells, device=dev, inputs=[cur, b, fl, dg, n, coef, self.omega, other])
            cur, other = other, cur
        return cur

    def _precondition(self):
        from ...kernels.sim.grid import multigrid as M

        z = self._vcycle(0, self.r)
        if z is not self.z:
            wp.copy(self.z, z)
        if self.closed:
            self.acc.zero_()
            wp.launch(M.fluid_sum, dim=self.n, device=self.device, inputs=[self.z, self.flags0, self.acc])
            wp.launch(M.remove_fluid_mean, dim=self.n, device=self.device, inputs=[self.z, self.flags0, self.acc])

    def solve(self, b, x, flags, diag) -> None:
        from ...kernels.sim.grid import multigrid as M

        dev, n = self.device, self.n
        self.flags0, self.diag0 = flags, diag
        self.s.zero_()
        wp.launch(K.pcg_start, dim=n, device=dev, inputs=[b, diag, self.dx2, x, self.r, self.z, self.p, self.s])
        wp.launch(K.pcg_tolerance, dim=1, device=dev, inputs=[self.s, self.state, self.tol, self.atol])
        self.s[0:1].zero_()
        self._precondition()
        wp.launch(M.dot_rz0, dim=n, device=dev, inputs=[self.r, self.z, self.p, self.s])

        def body():
            wp.launch(
                K.pcg_apply, dim=n, device=dev, inputs=[self.p, flags, diag, self.shape, self.inv_dx2, self.q, self.s]
            )
            wp.launch(K.pcg_update_r, dim=n, device=dev, inputs=[self.p, self.q, x, self.r, self.s])
            self._precondition()
            wp.launch(M.dot_rz, dim=n, device=dev, inputs=[self.r, self.z, self.s])
            wp.launch(K.pcg_scalars, dim=1, device=dev, inputs=[self.s, self.state])
            wp.launch(K.pcg_direction, dim=n, device=dev, inputs=[self.z, self.s, self.p])

        wp.capture_while(self.go, body)
