"""Grid fluid: projection to the solver tolerance, advection, Taylor-Green decay,
implicit diffusion, obstacles, rewind, and refused input."""

import math

import numpy as np
import pytest
import warp as wp

from warpanim.errors import SimulationError, ValidationError
from warpanim.sim.grid.forces import Buoyancy, SmokeSource, SphereObstacle
from warpanim.sim.grid.model import build_grid
from warpanim.sim.grid.solver import GridSolver
from warpanim.sim.grid.system import make_grid_fluid


def _random_velocity(rng, shape):
    nx, ny, nz = (*shape, 1)[:3] if len(shape) == 2 else shape
    vel = [rng.standard_normal((nx + 1, ny, nz)), rng.standard_normal((nx, ny + 1, nz))]
    if len(shape) == 3:
        vel.append(rng.standard_normal((nx, ny, nz + 1)))
    return vel


@pytest.mark.parametrize("solver", ["fused", "multigrid", "warp-cg"])
@pytest.mark.parametrize(
    "shape,boundary",
    [((40, 30), "no-slip"), ((40, 30), {"+y": "open"}), ((14, 12, 10), "free-slip"), ((14, 12, 10), {"+x": "open"})],
)
def test_projection_leaves_divergence_below_the_solver_tolerance(shape, boundary, solver):
    rng = np.random.default_rng(len(shape))
    solid = np.zeros((*shape, 1)[:3] if len(shape) == 2 else shape, dtype=np.int32)
    solid[5:9, 4:8] = 1  # an obstacle inside
    m, s = build_grid(shape, 0.05, boundary=boundary, velocity=_random_velocity(rng, shape), solid=solid, device="cpu")
    sol = GridSolver(tol=1e-5, pressure_solver=solver)
    sol.bind(m, s)
    sol.enforce_boundaries(m, s)
    before = sol.max_divergence(m, s)
    sol.project(m, s)
    iters, resid, tol = sol.pressure_stats()
    after = sol.max_divergence(m, s)
    assert 0 < iters < m.count and resid <= tol
    # max |div| <= ||b - A phi||_2 (div after = the true residual); float32 drift allows 2x
    assert after <= 2.0 * tol, (before, after, tol)
    assert after < 1e-4 * before
    # solid faces keep the solid's (zero) velocity
    u = s.u.numpy()
    assert np.all(u[5:10, 4:8] == 0.0) and np.all(u[0] == 0.0 if boundary != {"+x": "open"} else True)


def test_blob_advected_by_uniform_velocity_moves_its_centroid():
    n, dx = 64, 1.0 / 64
    m0, _ = build_grid((n, n), dx, device="cpu")
    c = m0.cell_centres()
    rho = np.exp(-((c[..., 0] - 0.3) ** 2 + (c[..., 1] - 0.35) ** 2) / (2 * 0.06**2))
    sysm = make_grid_fluid((n, n), dx, boundary="open", velocity=(1.0, 0.5), density=rho, device="cpu")
    sysm.advance(0.3, 20)
    d = sysm.state.density.numpy()
    cen = (d[..., None] * c).sum((0, 1, 2)) / d.sum()
    assert np.allclose(cen[:2], (0.6, 0.5), atol=2e-3), cen
    assert abs(d.sum() / rho.sum() - 1) < 0.01  # MacCormack keeps the mass of a smooth blob
    assert d.max() <= rho.max() + 1e-6  # the clamp: no new extrema


def _taylor_green_error(n, nu=0.5):
    dx = math.pi / n
    m0, _ = build_grid((n, n), dx, device="cpu")
    xu, xv = m0.face_positions(0), m0.face_positions(1)
    u0 = np.sin(xu[..., 0]) * np.cos(xu[..., 1])
    v0 = -np.cos(xv[..., 0]) * np.sin(xv[..., 1])
    # [0, pi]^2 with free-slip walls: the Taylor-Green vortex is an exact Navier-Stokes solution there
    sysm = make_grid_fluid(
        (n, n), dx, solver=GridSolver(viscosity=nu, tol=1e-6), boundary="free-slip", velocity=(u0, v0), device="cpu"
    )
    t_e = 1.0 / (2 * nu)  # one e-folding time of exp(-2 nu k^2 t), k = 1
    sysm.advance(t_e, int(math.ceil(t_e / (0.5 * dx))))
    u, v = sysm.state.u.numpy(), sysm.state.v.numpy()
    amp = ((u * u0).sum() + (v * v0).sum()) / ((u0 * u0).sum() + (v0 * v0).sum())
    return abs(amp / math.exp(-1.0) - 1.0)


def test_taylor_green_vortex_decays_as_exp_minus_2_nu_k2_t_and_converges():
    errs = [_taylor_green_error(n) for n in (16, 32, 64)]
    assert errs[1] < 0.02 and errs[2] < 0.02, errs
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[1] / errs[2] > 1.6, errs  # first order in dx (dt ~ dx, backward Euler)


def test_implicit_diffusion_is_stable_and_exact_at_100x_the_explicit_step():
    n, dx, kappa = 32, 1.0 / 32, 0.01
    m0, _ = build_grid((n, n), dx, device="cpu")
    c = m0.cell_centres()
    mode = np.cos(math.pi * c[..., 0]) * np.cos(2 * math.pi * c[..., 1])  # a Neumann eigenvector of the 5-point L
    dt = 100 * dx**2 / (4 * kappa)  # 100x the explicit (FTCS) limit
    sysm = make_grid_fluid((n, n), dx, solver=GridSolver(diffusion=kappa), density=mode, device="cpu")
    sysm.advance(dt, 1)
    lam = sum(4 / dx**2 * math.sin(k * dx / 2) ** 2 for k in (math.pi, 2 * math.pi))
    amp = (sysm.state.density.numpy() * mode).sum() / (mode * mode).sum()
    assert abs(amp - 1 / (1 + kappa * dt * lam)) < 1e-4, amp
    rng = np.random.default_rng(0)
    rough = rng.uniform(0, 1, (n, n, 1))
    sysm = make_grid_fluid((n, n), dx, solver=GridSolver(diffusion=kappa), density=rough, device="cpu")
    for _ in range(5):
        sysm.advance(dt, 1)
    d = sysm.state.density.numpy()
    assert d.max() <= rough.max() + 1e-6 and d.min() >= rough.min() - 1e-6  # the maximum principle
    assert abs(d.sum() / rough.sum() - 1) < 1e-4  # zero flux at the walls
    vel = _random_velocity(rng, (n, n))
    sysm = make_grid_fluid((n, n), dx, solver=GridSolver(viscosity=kappa), velocity=vel, device="cpu")
    energy = [float((sysm.state.u.numpy() ** 2).sum() + (sysm.state.v.numpy() ** 2).sum())]
    for _ in range(5):
        sysm.advance(dt, 1)
        energy.append(float((sysm.state.u.numpy() ** 2).sum() + (sysm.state.v.numpy() ** 2).sum()))
    assert all(b < a for a, b in zip(energy, energy[1:])), energy  # viscosity only dissipates


def test_moving_obstacle_pushes_fluid_at_its_velocity():
    n = 48
    sysm = make_grid_fluid((n, n), 1.0 / n, solver=GridSolver(), boundary="open", device="cpu")
    ball = sysm.add_source(SphereObstacle((0.3, 0.5, 0.0), 0.1, velocity=(1.0, 0.0, 0.0)))
    sysm.advance(0.1, 5)
    assert np.allclose(ball.center(sysm.state), (0.4, 0.5, 0.0), atol=1e-6)
    u = sysm.state.u.numpy()[:, :, 0]
    i, j = int(0.4 * n), int(0.5 * n)
    assert abs(u[i, j] - 1.0) < 1e-6  # inside the ball: its velocity
    assert 0.2 < u[i + 8, j] < 1.0  # ahead of it the fluid is pushed along
    assert sysm.solver.max_divergence(sysm.model, sysm.state) < 1e-3


def _smoke(n=24):
    sysm = make_grid_fluid(
        (n, 2 * n, n // 2),
        1.0 / n,
        solver=GridSolver(viscosity=1e-3, diffusion=1e-4),
        boundary={"+y": "open"},
        device="cpu",
    )
    sysm.add_source(SmokeSource((0.5, 0.2, 0.25), 0.12, density=1.0, temperature=2.0))
    sysm.add_force(Buoyancy(alpha=0.1, beta=1.0))
    sysm.add_source(SphereObstacle((0.5, 0.9, 0.25), 0.15, velocity=(0.2, 0.0, 0.0)))
    return sysm


def _frames(sysm, k):
    out = []
    for _ in range(k):
        sysm.advance(1 / 24, 2)
        s = sysm.state
        out.append([a.numpy().copy() for a in (s.u, s.v, s.w, s.density, s.solid)])
    return out


def test_smoke_rises_and_replays_bit_identically_after_assign():
    sysm = _smoke()
    _frames(sysm, 2)
    snap = sysm.state.copy()
    first = _frames(sysm, 4)
    sysm.state.assign(snap)
    again = _frames(sysm, 4)
    assert all(np.array_equal(a, b) for fa, fb in zip(first, again) for a, b in zip(fa, fb))
    v = sysm.state.v.numpy()
    assert v.max() > 0.05  # heat lifts the smoke
    d = sysm.state.density.numpy()
    ys = (np.arange(d.shape[1]) + 0.5) / 24
    assert (d.sum((0, 2)) * ys).sum() / d.sum() > 0.2  # its centroid above the source


def test_bad_input_is_refused_with_a_clear_message():
    with pytest.raises(ValidationError, match="positive"):
        build_grid((0, 8), 0.1, device="cpu")
    with pytest.raises(ValidationError, match="positive"):
        build_grid((8, 8, -2), 0.1, device="cpu")
    with pytest.raises(ValidationError, match="dx"):
        build_grid((8, 8), 0.0, device="cpu")
    rho = np.zeros((8, 8, 1))
    rho[3, 4, 0] = np.nan
    with pytest.raises(ValidationError, match=r"density\[3\]: not finite"):
        build_grid((8, 8), 0.1, density=rho, device="cpu")
    with pytest.raises(ValidationError, match="velocity.u: expected shape"):
        build_grid((8, 8), 0.1, velocity=(np.zeros((8, 8, 1)), np.zeros((8, 9, 1))), device="cpu")
    with pytest.raises(ValidationError, match=r"obstacle mask has shape \(8, 7\)"):
        build_grid((8, 8), 0.1, solid=np.zeros((8, 7)), device="cpu")
    with pytest.raises(ValidationError, match="boundary"):
        build_grid((8, 8), 0.1, boundary={"top": "open"}, device="cpu")
    with pytest.raises(ValidationError, match="viscosity"):
        GridSolver(viscosity=-1.0)


def test_a_step_that_goes_non_finite_stops_naming_the_step_and_cell():
    sysm = make_grid_fluid((8, 8), 0.1, device="cpu")
    sysm.add_force(Buoyancy())
    sysm.advance(0.01, 1)
    t = sysm.state.temperature.numpy()
    t[3, 2, 0] = np.inf  # a heat source gone wrong: buoyancy then pressure go non-finite
    sysm.state.temperature.assign(wp.array(t, dtype=float, device="cpu"))
    with pytest.raises(SimulationError, match=r"step 1: grid cell \(\d, \d, 0\)"):
        sysm.advance(0.01, 1)


def test_free_slip_plate_leaves_the_flow_and_no_slip_grows_a_stokes_layer():
    nx, ny, dx, nu, t = 64, 32, 1 / 32, 0.01, 0.5
    solid = np.zeros((nx, ny, 1), np.int32)
    solid[16:48, 16] = 1  # a thin plate along the flow
    near = {}
    for slip in ("free-slip", "no-slip"):
        sysm = make_grid_fluid(
            (nx, ny),
            dx,
            solver=GridSolver(viscosity=nu),
            boundary="open",
            obstacle_slip=slip,
            velocity=(1.0, 0.0),
            solid=solid,
            device="cpu",
        )
        sysm.advance(t, 16)
        near[slip] = sysm.state.u.numpy()[28:36, 17, 0].mean()  # the row above the plate's middle
    assert near["free-slip"] > 0.97
    # Stokes' first problem u / U = erf(d / 2 sqrt(nu t)); an obstacle's no-slip velocity sits at
    # its cell centre (first order), so d = 1 dx from that row's faces
    assert abs(near["no-slip"] - math.erf(dx / (2 * math.sqrt(nu * t)))) < 0.03, near
