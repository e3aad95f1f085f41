"""The operator-split incompressible Navier-Stokes step on the MAC grid (Stam 1999,
"Stable Fluids"; Bridson ch. 2-4; CSE169 review, "Fluid dynamics")::

    u += dt f                       forces (gravity, buoyancy) from the Force slots
    u, rho, T <- advect(u)          semi-Lagrangian RK2, trilinear, MacCormack-corrected
    (I - nu dt L) u = u             implicit viscosity (unconditionally stable), CG
    (I - kappa dt L) s = s          implicit scalar diffusion, CG
    u -= grad phi, L phi = div u    pressure projection, Jacobi-preconditioned CG

The viscosity and diffusion solves are Warp's own ``warp.optim.linear.cg`` over
matrix-free operators (:mod:`warpanim.kernels.sim.grid.diffuse`) with
``check_every=0``, so each stops on the device once ``||b - A x|| <= tol ||b||``
and the whole step stays inside the System's graph. The pressure solve is CG
with a geometric-multigrid preconditioner by default (:mod:`warpanim.sim.grid.pcg`;
iterations nearly independent of the grid), or Jacobi-PCG, fused into four launches
an iteration or through Warp's ``cg`` over the :mod:`warpanim.kernels.sim.grid.project`
operators.
"""

from __future__ import annotations

import numpy as np
import warp as wp
from warp.optim.linear import LinearOperator, cg

from ...errors import ValidationError
from ...kernels.sim.grid import advect as KA
from ...kernels.sim.grid import diffuse as KD
from ...kernels.sim.grid import forces as KF
from ...kernels.sim.grid import project as KP
from ...validate import check_scalar, check_vec3
from ..core import Solver
from .pcg import FusedPCG, MultigridPCG

STAGGER = {
    "u": (0.0, 0.5, 0.5),
    "v": (0.5, 0.0, 0.5),
    "w": (0.5, 0.5, 0.0),
    "density": (0.5, 0.5, 0.5),
    "temperature": (0.5, 0.5, 0.5),
}


class GridSolver(Solver):
    """Advances a grid fluid (:func:`~warpanim.sim.grid.model.make_grid_fluid`) one step.

    Args:
        viscosity: kinematic viscosity nu (m^2/s), solved implicitly.
        diffusion: scalar diffusivity kappa (m^2/s) of density and temperature, implicit.
        gravity: uniform acceleration (m/s^2) folded into the force clear.
        advection: ``"maccormack"`` (default) or ``"semi-lagrangian"``.
        tol: relative residual the pressure solve reaches (``||r|| <= tol ||b||``).
        atol: absolute residual floor (1/s), so a still fluid stops at once.
        maxiter: iteration cap per solve (default: the cell count).
        viscosity_tol: relative residual of the viscosity / diffusion solves.
        scalars: the cell fields advected and diffused (a subset of density, temperature).
        pressure_solver: ``"multigrid"`` (default: CG preconditioned by a geometric multigrid
            V-cycle, :class:`~warpanim.sim.grid.pcg.MultigridPCG`), ``"fused"`` (Jacobi-PCG in
            four launches an iteration, :class:`~warpanim.sim.grid.pcg.FusedPCG`) or
            ``"warp-cg"`` (the same Jacobi-PCG through Warp's ``warp.optim.linear.cg``); all stop at
            ``||r|| <= max(tol ||b||, atol)`` from ``phi = 0``. ``scripts/bench_grid.py`` measures them.
    """

    def __init__(
        self,
        viscosity: float = 0.0,
        diffusion: float = 0.0,
        gravity=(0.0, 0.0, 0.0),
        advection: str = "maccormack",
        tol: float = 1e-5,
        atol: float = 1e-7,
        maxiter: int | None = None,
        viscosity_tol: float = 1e-6,
        scalars=("density", "temperature"),
        pressure_solver: str = "multigrid",
    ):
        self.viscosity = check_scalar("viscosity", viscosity, nonnegative=True)
        self.diffusion = check_scalar("diffusion", diffusion, nonnegative=True)
        self.gravity = wp.vec3(*check_vec3("gravity", gravity))
        if advection not in ("maccormack", "semi-lagrangian"):
            raise ValidationError(f"advection: expected 'maccormack' or 'semi-lagrangian', got {advection!r}")
        self.advection = advection
        self.tol = check_scalar("tol", tol, positive=True)
        self.atol = check_scalar("atol", atol, positive=True)
        self.maxiter = None if maxiter is None else int(check_scalar("maxiter", maxiter, positive=True))
        self.viscosity_tol = check_scalar("viscosity_tol", viscosity_tol, positive=True)
        self._s = 0.0
        bad = set(scalars) - {"density", "temperature"}
        if bad:
            raise ValidationError(f"scalars: unknown field(s) {sorted(bad)}; choose from density, temperature")
        self.scalars = tuple(scalars)
        if pressure_solver not in ("warp-cg", "fused", "multigrid"):
            raise ValidationError(
                f"pressure_solver: expected 'fused', 'multigrid' or 'warp-cg', got {pressure_solver!r}"
            )
        self.pressure_solver = pressure_solver

    # -- setup -------------------------------------------------------------------
    def bind(self, model, state) -> None:
        super().bind(model, state)
        self.model = model
        self._state = state
        dev = model.device
        nx, ny, nz = model.shape
        self._cells = model.count
        self._faces = (nx + 1, ny + 1, nz + 1)
        self._inv_dx = 1.0 / model.dx
        self._inv_dx2 = 1.0 / model.dx**2
        self._fields = ["u", "v", "w"][: model.dim] + list(self.scalars)
        self._tmp = {f: (wp.empty_like(getattr(state, f)), wp.empty_like(getattr(state, f))) for f in self._fields}
        self._b = wp.zeros(model.count, dtype=float, device=dev)
        self._kind = wp.zeros((nx + 2, ny + 2, nz + 2), dtype=wp.int32, device=dev)
        self._flags = wp.zeros(model.count, dtype=wp.int32, device=dev)
        self._diag = wp.ones(model.count, dtype=float, device=dev)
        self._total = wp.zeros(2, dtype=float, device=dev)
        self._maxdiv = wp.zeros(1, dtype=float, device=dev)
        n = model.count
        self._A = LinearOperator((n, n), float, dev, self._poisson)
        self._M = LinearOperator((n, n), float, dev, self._jacobi)
        it = self.maxiter or n
        self._pcg = cg(
            self._A, self._b, state.phi, tol=self.tol, atol=self.atol, maxiter=it, M=self._M, check_every=0, run=False
        )
        self._vcg = {}
        self._vb = {}
        for axis, name in enumerate("uvw"[: model.dim]):
            m = getattr(state, name).size
            self._vb[name] = wp.zeros(m, dtype=float, device=dev)
            op = LinearOperator((m, m), float, dev, self._velocity_op(axis))
            self._vcg[name] = (
                op,
                cg(
                    op,
                    self._vb[name],
                    getattr(state, name).flatten(),
                    tol=self.viscosity_tol,
                    atol=1e-9,
                    maxiter=self.maxiter or m,
                    check_every=0,
                    run=False,
                ),
            )
        sop = LinearOperator((n, n), float, dev, self._scalar_op)
        self._scg = (
            sop,
            cg(
                sop,
                self._b,
                state.density.flatten(),
                tol=self.viscosity_tol,
                atol=1e-9,
                maxiter=self.maxiter or n,
                check_every=0,
                run=False,
            ),
        )
        self._stats = None
        self._fused = None
        if self.pressure_solver == "fused":
            self._fused = FusedPCG(n, model.n, model.dx, self.tol, self.atol, it, dev)
        elif self.pressure_solver == "multigrid":
            self._fused = MultigridPCG(
                n, model.n, model.dx, self.tol, self.atol, it, dev, model.dim, model.bc, closed=model.closed
            )
        self.update_kinds(model, state)
        # load every module (ours and Warp's CG) outside any graph capture, on a scratch copy
        # so that binding leaves the state as given
        scratch = state.copy()
        self.project(model, scratch, 1.0)
        if self.viscosity > 0.0:
            self.diffuse_velocity(model, scratch, 1e-3)
        if self.diffusion > 0.0:
            self.diffuse_scalars(model, scratch, 1e-3)
        self._state = state

    def kernels(self) -> list:
        return [KP.poisson_matvec, KA.advect, KD.velocity_matvec, KF.clear_face_forces]

    # -- matrix-free operators (z = alpha A x + beta y) -------------------------------
    def _poisson(self, x, y, z, alpha, beta):
        m = self.model
        wp.launch(
            KP.poisson_matvec,
            dim=self._cells,
            device=m.device,
            inputs=[x, y, z, float(alpha), float(beta), self._flags, self._diag, m.n, self._inv_dx2],
        )

    def _jacobi(self, x, y, z, alpha, beta):
        m = self.model
        wp.launch(
            KP.poisson_jacobi,
            dim=self._cells,
            device=m.device,
            inputs=[x, y, z, float(alpha), float(beta), self._diag, m.dx**2],
        )

    def _velocity_op(self, axis):
        def matvec(x, y, z, alpha, beta):
            m = self.model
            wp.launch(
                KD.velocity_matvec,
                dim=x.shape[0],
                device=m.device,
                inputs=[
                    x,
                    y,
                    z,
                    float(alpha),
                    float(beta),
                    self._kind,
                    m.bc,
                    m.wall_vel,
                    m.n,
                    axis,
                    m.dim,
                    self._s,
                    m.obstacle_slip,
                ],
            )

        return matvec

    def _scalar_op(self, x, y, z, alpha, beta):
        m = self.model
        wp.launch(
            KD.scalar_matvec,
            dim=self._cells,
            device=m.device,
            inputs=[x, y, z, float(alpha), float(beta), self._kind, m.bc, m.n, m.dim, self._s],
        )

    # -- the step ----------------------------------------------------------------------
    def begin_step(self, model, state) -> None:
        wp.launch(
            KF.clear_face_forces,
            dim=self._faces,
            device=model.device,
            inputs=[state.fu, state.fv, state.fw, self.gravity, state.status],
        )

    def step(self, model, state, dt: float) -> None:
        self._state = state
        m = model
        if state.host.get("moving_solids"):  # a source rewrites state.solid each step
            self.update_kinds(m, state)
        wp.launch(
            KF.apply_face_forces,
            dim=self._faces,
            device=m.device,
            inputs=[state.u, state.v, state.w, state.fu, state.fv, state.fw, self._kind, m.bc, m.n, m.dim, dt],
        )
        self.enforce_boundaries(m, state)
        self.advect(m, state, dt)
        self.enforce_boundaries(m, state)
        if self.viscosity > 0.0:
            self.diffuse_velocity(m, state, dt)
        if self.diffusion > 0.0:
            self.diffuse_scalars(m, state, dt)
        self.project(m, state, dt)
        wp.launch(
            KF.check_finite_cells,
            dim=m.shape,
            device=m.device,
            inputs=[state.u, state.v, state.w, state.density, state.temperature, state.phi, state.status],
        )

    def update_kinds(self, model, state) -> None:
        """Classify every cell (fluid / solid / air, ghost layer included) and build the Poisson
        rows' neighbour flags, from ``state.solid``: at bind, and each step while a source moves
        obstacles (``state.host["moving_solids"]``); call it after editing ``state.solid`` by hand."""
        wp.launch(
            KP.fill_kinds,
            dim=self._kind.shape,
            device=model.device,
            inputs=[state.solid, model.bc, model.n, self._kind],
        )
        wp.launch(
            KP.classify_cells,
            dim=self._cells,
            device=model.device,
            inputs=[self._kind, model.bc, model.n, model.dim, self._flags, self._diag],
        )
        if isinstance(self._fused, MultigridPCG):
            self._fused.update(state.solid, self._flags, self._diag)

    def enforce_boundaries(self, model, state) -> None:
        """Set every face touching a solid (wall or obstacle) to the solid's normal velocity."""
        m = model
        wp.launch(
            KP.enforce_solid_faces,
            dim=self._faces,
            device=m.device,
            inputs=[state.u, state.v, state.w, self._kind, state.solid_vel, m.wall_vel, m.bc, m.n, m.dim],
        )

    def advect(self, model, state, dt: float) -> None:
        """Advect velocity, density and temperature through the (old) velocity."""
        m = model
        h = dt / m.dx
        vel = [state.u, state.v, state.w]
        for name in self._fields:
            src = getattr(state, name)
            fwd, back = self._tmp[name]
            off = wp.vec3(*STAGGER[name])
            wp.launch(KA.advect, dim=src.shape, device=m.device, inputs=[*vel, src, fwd, off, h, m.dim])
            if self.advection == "maccormack":
                wp.launch(KA.advect, dim=src.shape, device=m.device, inputs=[*vel, fwd, back, off, -h, m.dim])
                wp.launch(KA.maccormack, dim=src.shape, device=m.device, inputs=[*vel, src, fwd, back, off, h, m.dim])
        for name in self._fields:
            fwd, back = self._tmp[name]
            wp.copy(getattr(state, name), back if self.advection == "maccormack" else fwd)

    def diffuse_velocity(self, model, state, dt: float) -> None:
        """Backward-Euler viscosity ``(I - nu dt L) u' = u`` per component (CG)."""
        m = model
        self._s = self.viscosity * dt / m.dx**2
        for axis, name in enumerate("uvw"[: m.dim]):
            x = getattr(state, name).flatten()
            b = self._vb[name]
            wp.launch(
                KD.velocity_rhs,
                dim=x.shape[0],
                device=m.device,
                inputs=[x, b, self._kind, m.bc, m.wall_vel, m.n, axis, m.dim, self._s, m.obstacle_slip],
            )
            op, solve = self._vcg[name]
            solve(op, b, x)

    def diffuse_scalars(self, model, state, dt: float) -> None:
        """Backward-Euler diffusion of density and temperature (zero flux at solids)."""
        self._s = self.diffusion * dt / model.dx**2
        op, solve = self._scg
        for name in self.scalars:
            x = getattr(state, name).flatten()
            wp.copy(self._b, x)
            solve(op, self._b, x)

    def project(self, model, state, dt: float = 1.0) -> None:
        """Make ``u`` divergence-free: solve ``L phi = div u`` (Jacobi-PCG to ``tol``), ``u -= grad phi``.

        ``phi = p dt / rho``, so ``dt`` only scales the pressure reported by :meth:`pressure`.
        """
        m = model
        self._state = state
        self._total.zero_()
        wp.launch(
            KP.divergence_rhs,
            dim=self._cells,
            device=m.device,
            inputs=[state.u, state.v, state.w, self._kind, m.bc, m.n, m.dim, self._inv_dx, self._b, self._total],
        )
        if m.closed:
            wp.launch(
                KP.remove_mean, dim=self._cells, device=m.device, inputs=[self._b, self._kind, m.bc, m.n, self._total]
            )
        # a zero start: r0 = b, so the relative tolerance is reachable in float32 (a warm start's
        # ||A phi_old|| round-off can exceed tol ||b|| when the new divergence is small)
        if self._fused is not None:
            self._fused.solve(self._b, state.phi, self._flags, self._diag)  # starts from phi = 0 too
        else:
            state.phi.zero_()
            self._stats = self._pcg(self._A, self._b, state.phi, self._M)
        wp.launch(
            KP.subtract_gradient,
            dim=self._faces,
            device=m.device,
            inputs=[state.u, state.v, state.w, state.phi, self._kind, m.bc, m.n, m.dim, self._inv_dx],
        )

    # -- diagnostics ---------------------------------------------------------------------
    def pressure_stats(self) -> tuple[int, float, float]:
        """The last pressure solve: (iterations, residual ``||b - A x||`` (1/s, as CG tracks it), tolerance)."""
        if self._fused is not None:
            return self._fused.stats()
        it, r2, a2 = self._stats
        return int(it.numpy()[0]), float(np.sqrt(max(r2.numpy()[0], 0.0))), float(np.sqrt(a2.numpy()[0]))

    def max_divergence(self, model, state) -> float:
        """``max |div u|`` (1/s) over fluid cells (a device reduction, read back)."""
        self._maxdiv.zero_()
        wp.launch(
            KP.max_divergence,
            dim=model.shape,
            device=model.device,
            inputs=[state.u, state.v, state.w, self._kind, model.bc, model.n, model.dim, self._inv_dx, self._maxdiv],
        )
        return float(self._maxdiv.numpy()[0])
