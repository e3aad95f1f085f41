"""Grid-fluid benchmark cases (scripts/bench.py loads this file).

grid_fluid_2d: warpanim's grid fluid against Warp's own ``example_fluid.py`` (shipped
in the warp package, run in this process) on the example's 256 x 128 grid, its
emitter (radius 5 cells, 400 cells/s, swinging direction), its body force
(90.8 cells/s^2 per unit density) and its step (1/120 s). The example projects
with a fixed 100 Jacobi sweeps; warpanim with CG (multigrid-preconditioned by default) to a
relative residual. Rows: time per step at each side's default (with the
relative pressure residual each reaches), warpanim at the example's residual
(equal residual), and Jacobi's residual after 10x more sweeps.

grid_smoke_3d: 128^3 smoke plume, ms per step with the projection's iterations
and residual (a few steps only).
"""

from __future__ import annotations

import importlib
import math
import time

import numpy as np

import bench


def _example_residual(p: np.ndarray, div: np.ndarray) -> float:
    """Relative residual of the example's system ``sum(p_n) - 4 p = div`` (clamped neighbours)."""
    pp = np.pad(p, 1, mode="edge")
    lap = pp[:-2, 1:-1] + pp[2:, 1:-1] + pp[1:-1, :-2] + pp[1:-1, 2:] - 4 * p
    return float(np.linalg.norm(lap - div) / max(np.linalg.norm(div), 1e-30))


class _Peer:
    """Warp's example_fluid.Example, with a mirror of one substep that can stop before the
    velocity update to measure the pressure residual."""

    def __init__(self, device, iterations=100):
        import warp as wp

        self.wp = wp
        self.ex_mod = importlib.import_module("warp.examples.core.example_fluid")
        with wp.ScopedDevice(device):
            self.ex = self.ex_mod.Example()
        self.device = device
        self.iterations = iterations

    def step(self):
        wp = self.wp
        orig = wp.ScopedTimer

        class Silent(orig):
            def __init__(self, *a, **k):
                k["print"] = False
                super().__init__(*a, **k)

        wp.ScopedTimer = Silent
        try:
            with wp.ScopedDevice(self.device):
                self.ex.step()
        finally:
            wp.ScopedTimer = orig

    def residual_after(self, sweeps: int) -> float:
        """Rebuild the example's pressure problem from its current state and run ``sweeps`` sweeps."""
        return self.sweeps_to(0.0, sweeps)[1]

    def sweeps_to(self, target: float, most: int, chunk: int = 100) -> tuple[int, float]:
        """Jacobi sweeps (in ``chunk``s) until the example's relative residual is <= ``target``."""
        wp, m, ex = self.wp, self.ex_mod, self.ex
        with wp.ScopedDevice(self.device):
            wp.launch(m.divergence, dim=ex.div.shape, inputs=[ex.u0, ex.div])
            p0, p1 = wp.zeros_like(ex.p0), wp.zeros_like(ex.p0)
            done, res = 0, math.inf
            while done < most:
                for _ in range(min(chunk, most - done)):
                    wp.launch(m.pressure_solve, dim=p0.shape, inputs=[p0, p1, ex.div])
                    p0, p1 = p1, p0
                done += min(chunk, most - done)
                res = _example_residual(p0.numpy(), ex.div.numpy())
                if res <= target:
                    break
            return done, res

    def set_sweeps(self, sweeps: int) -> None:
        """Recapture the example's pressure graph with ``sweeps`` Jacobi sweeps (an even count)."""
        wp, ex = self.wp, self.ex
        ex.iterations = sweeps + sweeps % 2
        with wp.ScopedDevice(self.device), wp.ScopedCapture() as cap:
            ex.pressure_iterations()
        ex.graph = cap.graph


def _ours(device, tol, pressure_solver="multigrid"):
    from warpanim.sim.grid.forces import Buoyancy, SmokeSource
    from warpanim.sim.grid.solver import GridSolver
    from warpanim.sim.grid.system import make_grid_fluid

    sysm = make_grid_fluid(
        (256, 128),
        1.0,
        solver=GridSolver(tol=tol, advection="semi-lagrangian", scalars=("density",), pressure_solver=pressure_solver),
        boundary="no-slip",
        device=device,
    )
    src = sysm.add_source(SmokeSource((128.0, 64.0, 0.0), 5.0, density=1.0, temperature=0.0, velocity=(400, 0, 0)))
    sysm.add_force(Buoyancy(alpha=90.8, beta=0.0))  # the example's body force, along y here
    clock = {"t": 0.0}

    def step():  # one example frame: 2 substeps of 1/120 s, the emitter swinging as in the example
        for _ in range(2):
            a = math.sin(clock["t"] * 4.0) * 1.5
            src.set_velocity((math.cos(a) * 400.0, math.sin(a) * 400.0, 0.0))
            sysm.advance(1 / 120, 1)
            clock["t"] += 1 / 120

    return sysm, step


def _our_residual(sysm) -> float:
    it, r, tol = sysm.solver.pressure_stats()
    b = np.linalg.norm(sysm.solver._b.numpy())
    return r / max(b, 1e-30), it


@bench.case
def grid_fluid_2d(device):
    """2D grid fluid, 256x128, one frame (2 substeps): PCG projection vs Warp example_fluid (100 Jacobi)."""
    import warp as wp

    try:
        peer = _Peer(device)
    except ModuleNotFoundError as exc:
        raise ImportError(f"warp.examples.core.example_fluid: {exc}") from None
    sync = lambda: wp.synchronize_device(device)
    for _ in range(30):  # a developed flow (half a second) on both sides
        peer.step()
    t_peer = bench.timeit(peer.step, repeat=5, sync=sync)
    res_peer = peer.residual_after(100)
    res_peer_10x = peer.residual_after(1000)

    rows = []
    sysm, step = _ours(device, 1e-4)
    for _ in range(30):
        step()
    t_ours = bench.timeit(step, repeat=5, sync=sync)
    r_ours, it = _our_residual(sysm)
    rows.append(
        bench.Row(
            "grid_fluid_2d",
            "256x128 frame (2 steps), each side's default projection",
            t_ours,
            t_peer,
            "warp example_fluid (100 Jacobi sweeps)",
            note=f"PCG {it} it to rel. residual {r_ours:.1e}; Jacobi-100 reaches {res_peer:.2f}, "
            f"Jacobi-1000 {res_peer_10x:.2f}",
        )
    )
    sysm, step = _ours(device, res_peer)
    for _ in range(30):
        step()
    t_eq = bench.timeit(step, repeat=5, sync=sync)
    r_eq, it_eq = _our_residual(sysm)
    rows.append(
        bench.Row(
            "grid_fluid_2d_equal_res",
            "same, warpanim stopping at the example's residual",
            t_eq,
            t_peer,
            "warp example_fluid (100 Jacobi sweeps)",
            note=f"PCG {it_eq} it to {r_eq:.2f} (example: {res_peer:.2f})",
        )
    )
    sysm, step = _ours(device, res_peer, pressure_solver="fused")
    for _ in range(30):
        step()
    t_eqf = bench.timeit(step, repeat=5, sync=sync)
    r_eqf, it_eqf = _our_residual(sysm)
    rows.append(
        bench.Row(
            "grid_fluid_2d_equal_res_jacobi",
            "same, fused Jacobi-PCG (cheaper at loose residuals)",
            t_eqf,
            t_peer,
            "warp example_fluid (100 Jacobi sweeps)",
            note=f"PCG {it_eqf} it to {r_eqf:.2f} (example: {res_peer:.2f})",
        )
    )
    # equal residual 1e-2: as many Jacobi sweeps as the example needs for it (capped at 20k)
    target = 1e-2
    k, res_k = peer.sweeps_to(target, 20000, chunk=500)
    peer.set_sweeps(k)
    t_peer_k = bench.timeit(peer.step, repeat=3, sync=sync)
    sysm, step = _ours(device, target)
    for _ in range(30):
        step()
    t_k = bench.timeit(step, repeat=5, sync=sync)
    r_k, it_k = _our_residual(sysm)
    reached = "" if res_k <= target else f" (not reached: {res_k:.3f} after {k})"
    rows.append(
        bench.Row(
            "grid_fluid_2d_res_1e-2",
            "same, both to relative residual 1e-2",
            t_k,
            t_peer_k,
            f"warp example_fluid ({k} Jacobi sweeps)",
            note=f"PCG {it_k} it to {r_k:.1e}; Jacobi {k} sweeps to {res_k:.1e}{reached}",
        )
    )
    return rows


@bench.case
def grid_pcg(device):
    """Pressure solve, 256x128 and 64^3 random divergence to 1e-4: multigrid and fused PCG vs warp.optim.linear.cg."""
    import warp as wp

    from warpanim.sim.grid.model import build_grid
    from warpanim.sim.grid.solver import GridSolver

    rows = []
    rng = np.random.default_rng(0)
    for shape in ((256, 128, 1), (64, 64, 64)):
        n = shape
        vel = [rng.standard_normal((n[0] + 1, n[1], n[2])), rng.standard_normal((n[0], n[1] + 1, n[2]))]
        if n[2] > 1:
            vel.append(rng.standard_normal((n[0], n[1], n[2] + 1)))
        runs = {}
        for ps in ("multigrid", "fused", "warp-cg"):
            m, s = build_grid(
                shape if n[2] > 1 else shape[:2], 1.0 / n[0], velocity=vel, boundary={"+y": "open"}, device=device
            )
            sol = GridSolver(tol=1e-4, pressure_solver=ps)
            sol.bind(m, s)
            u0, v0 = wp.clone(s.u), wp.clone(s.v)

            def solve(s=s, sol=sol, m=m, u0=u0, v0=v0):
                wp.copy(s.u, u0)
                wp.copy(s.v, v0)
                sol.project(m, s)

            t = bench.timeit(solve, repeat=3, sync=lambda: wp.synchronize_device(device))
            runs[ps] = (t, sol.pressure_stats())
        name = "x".join(str(c) for c in (shape if n[2] > 1 else shape[:2]))
        tw, (itw, rw, _) = runs["warp-cg"]
        for ps in ("multigrid", "fused"):
            t, (it, r, _) = runs[ps]
            rows.append(
                bench.Row(
                    f"grid_pcg_{ps}_{name}",
                    f"pressure solve to 1e-4, {name} cells, {ps} PCG",
                    t,
                    tw,
                    "warp.optim.linear.cg (same operator, Jacobi)",
                    note=f"{it} vs {itw} iterations, residual {r:.2e} vs {rw:.2e}",
                )
            )
    return rows


@bench.case
def grid_smoke_3d(device):
    """3D smoke plume, 128^3, ms per step with the projection's iterations and residual."""
    import warp as wp

    from warpanim.sim.grid.forces import Buoyancy, SmokeSource
    from warpanim.sim.grid.solver import GridSolver
    from warpanim.sim.grid.system import make_grid_fluid

    n = 128
    sysm = make_grid_fluid((n, n, n), 1.0 / n, solver=GridSolver(tol=1e-4), boundary={"+y": "open"}, device=device)
    sysm.add_source(SmokeSource((0.5, 0.1, 0.5), 0.08, density=1.0, temperature=1.0, velocity=(0.0, 0.5, 0.0)))
    sysm.add_force(Buoyancy(alpha=0.1, beta=3.0))
    dt = 1 / 48
    steps = 1 if wp.get_device(device).is_cpu else 30  # ~90 s a step on one loaded CPU core
    sysm.advance(dt, 1)  # compile, capture
    t = time.perf_counter()
    for _ in range(steps):
        sysm.advance(dt, 1)
    wp.synchronize_device(device)
    per = (time.perf_counter() - t) / steps
    it, r, tol = sysm.solver.pressure_stats()
    rel = r / max(np.linalg.norm(sysm.solver._b.numpy()), 1e-30)
    return [
        bench.Row(
            "grid_smoke_3d",
            f"128^3 smoke, one step ({steps} timed)",
            (per, per),
            note=f"PCG {it} it, rel. residual {rel:.1e}",
        )
    ]
