"""SPH that holds itself up: the field's kernels and Akinci 2012 boundaries with no contact guard."""

import math

import numpy as np
import pytest
import warp as wp

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.kernels.sim.sph import common as KC
from warpanim.sim.sph import smoothing as KS
from warpanim.sim.sph.dfsph import DFSPHFluid
from warpanim.sim.sph.fluid import SPHFluid, boundary_gap, box_boundary, calibrated_mass, fluid_box_boundary, lattice
from warpanim.sim.sph.pcisph import PCISPHFluid

H = 0.1
G = 9.81


def _device_kernel(kind: int, p: np.ndarray):
    pw = wp.array(p, dtype=wp.vec3, device="cpu")
    w = wp.zeros(len(p), dtype=float, device="cpu")
    g = wp.zeros(len(p), dtype=wp.vec3, device="cpu")
    wp.launch(KC.kernel_pair_samples, len(p), inputs=[pw, H, kind], outputs=[w, g], device="cpu")
    return w.numpy().astype(np.float64), g.numpy().astype(np.float64)


@pytest.mark.parametrize("name", ["muller", "cubic", "wendland"])
def test_each_kernel_integrates_to_one_and_its_gradient_matches_finite_differences(name):
    kind = KS.kernel_kind(name)
    n = 20000
    r = (np.arange(n) + 0.5) / n * H
    shell = 4 * np.pi * r**2 * (H / n)
    w, _ = _device_kernel(kind, np.stack([r, 0 * r, 0 * r], 1))
    assert (w * shell).sum() == pytest.approx(1.0, abs=2e-4)  # the density kernel (poly6 for muller)
    np.testing.assert_allclose(w, KS.w(name, r, H), rtol=1e-5, atol=1e-6 * w.max())  # device = float64 host
    # the pressure kernel W_p: integrate W_p = -int_r^h dW_p/dr from the device gradient
    _, g = _device_kernel(kind, np.stack([r, 0 * r, 0 * r], 1))
    wp_r = np.cumsum(g[::-1, 0])[::-1] * -(H / n)
    assert (wp_r * shell).sum() == pytest.approx(1.0, abs=2e-3)
    # gradients at random offsets against central differences of the float64 pressure kernel
    rng = np.random.default_rng(0)
    p = rng.normal(0, 0.4 * H, (400, 3))
    p = p[(np.linalg.norm(p, axis=1) > 0.05 * H) & (np.linalg.norm(p, axis=1) < 0.95 * H)]
    _, g = _device_kernel(kind, p)
    wfun = {"muller": lambda r: 15 / (np.pi * H**6) * np.maximum(H - r, 0) ** 3}.get(name, lambda r: KS.w(name, r, H))
    eps = 1e-6
    fd = np.stack(
        [
            (wfun(np.linalg.norm(p + eps * e, axis=1)) - wfun(np.linalg.norm(p - eps * e, axis=1))) / (2 * eps)
            for e in np.eye(3)
        ],
        1,
    )
    np.testing.assert_allclose(g, fd, rtol=2e-4, atol=2e-4 * np.abs(fd).max())


def test_an_unknown_kernel_is_refused():
    with pytest.raises(ValidationError, match="'gauss' is not one of"):
        SPHFluid(h=0.1, kernel="gauss")


def _cubic_f64(r, h):
    q = r / h
    w = np.where(q <= 0.5, 6 * q**3 - 6 * q**2 + 1, 2 * (1 - q) ** 3)
    return np.where(q <= 1, 8 / (np.pi * h**3) * w, 0.0)


def _gap_f64(d, h):
    """Height z above one Akinci layer (spacing d/2, psi = 1 / its in-plane kernel sum) where a
    half-space fluid lattice of spacing d (mass from the full lattice's sum) reads rho0 = 1:
    the cubic spline's closed form summed in float64, z by scipy's brentq."""
    from scipy.optimize import brentq

    g = np.arange(-4, 5) * d
    lat = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    m = 1.0 / _cubic_f64(np.linalg.norm(lat, axis=1), h).sum()
    rho_f = m * _cubic_f64(np.linalg.norm(lat[lat[:, 1] >= 0], axis=1), h).sum()
    b = np.arange(-8, 9) * (d / 2)
    r2 = (b[:, None] ** 2 + b[None, :] ** 2).ravel()
    psi = 1.0 / _cubic_f64(np.sqrt(r2), h).sum()
    return brentq(lambda z: rho_f + psi * _cubic_f64(np.sqrt(r2 + z * z), h).sum() - 1.0, 1e-6 * d, h, xtol=1e-15)


def test_fluid_rests_at_the_boundary_gap_from_an_akinci_wall():
    # a lattice slab started boundary_gap above a one-layer Akinci floor reads rho0 at the floor
    d, W = 0.04, 0.48
    gap = boundary_gap(d, 2 * d, "cubic")
    assert gap / d == pytest.approx(1.1005, abs=1e-3)  # a fixed multiple of d: no per-resolution tuning
    assert gap == pytest.approx(_gap_f64(d, 2 * d), rel=1e-9)  # the float64 closed-form reference
    x = lattice((0, 0, 0), (W, 0.32, W), d)
    bnd, wlo, _ = fluid_box_boundary((0, 0, 0), (W, 0.32, W), d, kernel="cubic")
    assert x[:, 1].min() - wlo[1] == pytest.approx(gap, rel=1e-9)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0, "cubic"), radius=0.5 * d, device="cpu")
    fluid = s.set_solver(SPHFluid(2 * d, spacing=d, boundary=bnd, kernel="cubic"))
    assert fluid.gamma == 1.0  # Akinci's psi_b = rho0 / sum_k W_bk, uncalibrated
    fluid.update_density(s.model, s.state)
    rho = fluid.rho.numpy()
    floor = (x[:, 1] < d) & (np.abs(x[:, 0] - W / 2) < 0.1) & (np.abs(x[:, 2] - W / 2) < 0.1)
    wall = (x[:, 0] < d) & (x[:, 1] > 0.1) & (x[:, 1] < 0.22) & (np.abs(x[:, 2] - W / 2) < 0.1)
    interior = np.all(np.abs(x - [W / 2, 0.16, W / 2]) < [W / 2 - 2.5 * d, 0.16 - 2.5 * d, W / 2 - 2.5 * d], axis=1)
    for sel in (floor, wall, interior):
        assert sel.sum() > 4 and np.abs(rho[sel] / 1000.0 - 1).max() < 2e-3


COL_D, COL_W, COL_H, COL_DT = 0.04, 0.32, 0.48, 2e-3


def _column(solver: str, kernel: str = "cubic"):
    """A 0.32 x 0.48 x 0.32 m water column standing on boundary particles alone (no contact)."""
    d, W = COL_D, COL_W
    x = lattice((0, 0, 0), (W, COL_H, W), d)
    bnd, wlo, whi = fluid_box_boundary((0, 0, 0), (W, 1.0, W), d, kernel=kernel)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0, kernel), radius=0.5 * d, device="cpu")
    s.add_force(wa.Gravity())
    common = dict(viscosity=1.0, boundary=bnd, kernel=kernel)
    if solver == "wcsph":
        fluid = s.set_solver(SPHFluid(2 * d, spacing=d, max_speed=math.sqrt(2 * G * COL_H), **common))
    else:
        cls = PCISPHFluid if solver == "pcisph" else DFSPHFluid
        fluid = s.set_solver(cls(2 * d, d, COL_DT, **common))
    return s, fluid, wlo, whi


@pytest.mark.parametrize("solver", ["wcsph", "pcisph", "dfsph"])
def test_a_column_rests_on_boundary_particles_alone_with_hydrostatic_pressure(solver):
    d, W = COL_D, COL_W
    s, fluid, wlo, whi = _column(solver)
    dt = fluid.max_step()
    T, frame = 2.0, 0.05
    n = math.ceil(frame / dt)
    fits, errs = [], []
    for k in range(round(T / frame)):
        s.advance(n * dt, n)
        x = s.positions()
        assert x[:, 1].min() > wlo[1] + 0.5 * d  # nothing reaches, let alone passes, the floor
        assert x[:, [0, 2]].min() > wlo[0] + 0.5 * d and x[:, [0, 2]].max() < whi[0] - 0.5 * d
        if k * frame >= 1.0:  # the second second: time-average the per-step pressure noise
            rho, p = fluid.rho.numpy().astype(np.float64), fluid.p.numpy().astype(np.float64)
            top = np.sort(x[:, 1])[-16:].mean() + 0.5 * d  # the free surface: half a spacing above the top layer
            depth = top - x[:, 1]
            core = (np.abs(x[:, 0] - W / 2) < 1.6 * d) & (np.abs(x[:, 2] - W / 2) < 1.6 * d)
            deep = core & (depth > 2 * fluid.h) & (x[:, 1] > wlo[1] + 2 * fluid.h)  # away from surface and floor
            slope, p0 = np.polyfit(depth[deep], p[deep], 1)  # p = p0 + slope depth
            fits.append((slope / (1000.0 * G), -p0 / slope))  # (dp/d depth / rho0 g, depth where p = 0)
            e = rho[depth > fluid.h] / 1000.0 - 1  # the particles below the surface layer
            errs.append((np.maximum(rho / 1000.0 - 1, 0).mean(), e.mean()))
    (ratio, zero), (err, mean_err) = np.mean(fits, axis=0), np.mean(errs, axis=0)
    tol = 9e-3 if solver == "wcsph" else fluid.tolerance  # WCSPH (c = 10 v_max): measured 0.30% compression
    if solver != "wcsph":
        assert fluid.density_error <= fluid.tolerance  # the solver's own average compression
    assert err < tol, err  # mean compression max(rho/rho0 - 1, 0) over all particles (the solvers' measure)
    assert abs(mean_err) < 2 * tol, mean_err  # mean rho/rho0 - 1 below the surface layer
    print(
        solver,
        "dp/dz / rho0 g",
        ratio,
        "p = 0 at depth",
        zero,
        "compression",
        err,
        "mean error below the surface",
        mean_err,
    )
    assert ratio == pytest.approx(1.0, abs=0.05), ratio  # dp/d depth = rho0 g, within 5%
    assert abs(zero) < fluid.h, zero  # and p vanishes at the free surface (within the support)
    assert np.abs(s.velocities()).max() < 0.3  # at rest


def _energy(s):
    m = s.model.mass_host.astype(np.float64)
    x, v = s.positions().astype(np.float64), s.velocities().astype(np.float64)
    return float((m * (0.5 * (v * v).sum(1) + G * x[:, 1])).sum())


def test_a_closed_box_sloshed_by_a_moving_wall_keeps_every_particle_inside_without_contacts():
    d, dt = 0.04, 2e-3
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([0.48, 0.32, 0.24])
    gap = boundary_gap(d, 2 * d, "cubic")
    x = lattice(lo + gap - 0.5 * d, (0.4, 0.2, hi[2] - gap + 1e-9), d)
    A, omega = 0.06, 2 * np.pi / 0.6  # the x = 0 wall swings 6 cm at 1.7 Hz, near the sloshing mode
    x0 = -A - 2 * d  # the floor, lid and side walls reach past the moving wall's stroke
    walls = box_boundary((x0, 0, 0), hi, d / 2, open_top=False)
    static = walls[walls[:, 0] > x0 + 1e-6]
    moving = walls[walls[:, 0] <= x0 + 1e-6]
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0, "cubic"), radius=0.5 * d, device="cpu")
    s.add_force(wa.Gravity())
    fluid = s.set_solver(
        DFSPHFluid(2 * d, d, dt, max_speed=1.5, viscosity=1.0, boundary=np.vstack([static, moving]), kernel="cubic")
    )
    ns = len(static)
    xb = np.vstack([static, moving])
    peak = 0.0
    for k in range(int(1.2 / dt)):
        t = k * dt
        wall = A * np.sin(omega * t)
        xb[ns:, 0] = wall
        vb = np.zeros_like(xb)
        vb[ns:, 0] = A * omega * np.cos(omega * t)
        fluid.move_boundary(xb, vb)
        s.step(dt)
        p = s.positions()
        assert p[:, 0].min() > wall and np.all(p[:, 1:] > lo[1:]) and np.all(p < hi), k
        peak = max(peak, float(np.abs(s.velocities()).max()))
    assert peak > 0.3  # it did slosh
    assert fluid.density_error <= fluid.tolerance


def test_a_dam_break_keeps_its_mass_and_its_energy_never_grows_after_the_impact():
    import warpanim.scenes.dam_break as D

    sc = D.build(D.Config(frames=24, spacing=0.05, surface=False, device="cpu"))
    s = sc.system
    mass = s.model.mass_host.sum()
    energies, impact = [], None
    for f in range(24):
        sc.advance(f)
        x = s.positions()
        assert s.alive_mask().all() and s.model.mass_host.sum() == mass  # no particle lost or added
        assert x.min() > 0.0 and x[:, 0].max() < D.BOX[1][0] and x[:, 2].max() < D.BOX[1][2]  # no leaks
        energies.append(_energy(s))
        if impact is None and x[:, 0].max() > D.BOX[1][0] - 0.1:
            impact = f
    assert impact is not None and impact < 12  # the front reaches the far wall (about 0.4 s)
    e = np.array(energies[impact:])
    drop = energies[0] - e.min()
    assert np.all(np.diff(e) < 0.01 * drop), np.diff(e).max() / drop  # never grows (by 1% of what it lost)
    assert sc.steps > 24 and sc.iterations >= 2 * sc.steps  # the adaptive step, and DFSPH's passes


def test_moving_boundaries_and_scene_options_refuse_bad_input_and_the_cfl_step_adapts():
    from warpanim.errors import ConfigError
    from warpanim.sim.sph.fluid import cfl_substeps

    d = 0.04
    x = lattice((0, 0, 0), (0.16, 0.16, 0.16), d)
    bnd, _, _ = fluid_box_boundary((0, 0, 0), (0.16, 0.4, 0.16), d, kernel="cubic")
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0, "cubic"), radius=0.5 * d, device="cpu")
    fluid = s.set_solver(DFSPHFluid(2 * d, d, 2e-3, max_speed=1.0, boundary=bnd, kernel="cubic"))
    with pytest.raises(ValidationError, match="boundary positions"):
        fluid.move_boundary(bnd[:-1])
    bad = bnd.copy()
    bad[2, 0] = np.nan
    with pytest.raises(ValidationError, match="not finite"):
        fluid.move_boundary(bad)
    with pytest.raises(ValidationError, match="no boundary particles"):
        s2 = wa.ParticleSystem(x, device="cpu")
        s2.set_solver(DFSPHFluid(2 * d, d, 2e-3)).move_boundary(bnd)
    import warpanim.scenes.dam_break as D

    with pytest.raises(ConfigError, match="solver=implicit"):
        D.build(D.Config(frames=1, spacing=0.1, surface=False, solver="implicit", device="cpu"))
    # CFL: 0.3 (h/2) / v_max per step; a faster particle asks for proportionally more substeps
    assert cfl_substeps(s, fluid, 1 / 24) == math.ceil((1 / 24) / (0.3 * d / 1.0))
    v = np.zeros_like(x)
    v[0] = (0.0, -4.0, 0.0)
    s.state.v.assign(v.astype(np.float32))
    n = cfl_substeps(s, fluid, 1 / 24)
    assert n == math.ceil((1 / 24) / (0.3 * d / 4.0)) and fluid.dt == pytest.approx(1 / 24 / n)


def test_a_finer_spacing_changes_only_the_spacing_and_the_dam_break_front_converges():
    # Martin & Moyce's column (a = 0.2 m, n^2 = 2, a 3a/8 slice) at d = a/8 and a/16, every other
    # parameter identical (h = 2d, the gap, the mass, the CFL step all follow from d alone)
    from warpanim.scenes.dam_break import martin_moyce_front

    a, at = 0.2, np.array([1.0, 1.5, 2.0])
    (T1, z1), (T2, z2) = (martin_moyce_front(a, a / c, 3 * a / 8, 2.02, reach=4 * a) for c in (8, 16))
    f1, f2 = np.interp(at, T1, z1), np.interp(at, T2, z2)
    assert np.all(f2 > [1.45, 1.9, 2.5])  # it did collapse and run (z/a)
    np.testing.assert_allclose(
        f1, f2, rtol=0.035
    )  # measured 2.0%, 2.6%, 2.5% (first order in d: the front is d/2 ahead of a particle)


def test_pour_fills_its_container_on_boundary_particles_alone():
    # the nozzle's jet (3.5 m/s at the floor) lands beside a ball: walls, floor and ball are
    # Akinci particles only (no Box, no MeshCollider), and nothing passes any of them
    import warpanim.scenes.pour as P

    sc = P.build(P.Config(frames=30, spacing=0.05, capacity=1000, surface=False, device="cpu"))
    s = sc.system
    assert s.constraints == [] and isinstance(sc.fluid, DFSPHFluid)
    ball = np.array([0.3, 0.12, 0.3])
    for f in range(30):
        sc.advance(f)
        p = s.positions()[s.alive_mask()]
        assert p[:, 1].min() > 0.25 * sc.d  # above the floor's particles (measured >= 0.52 d)
        low = p[p[:, 1] < P.HI[1]][:, [0, 2]]  # below the walls' top: between them
        assert len(low) == 0 or low.min() > 0.25 * sc.d and low.max() < P.HI[0] - 0.25 * sc.d
        assert np.linalg.norm(p - ball, axis=1).min() > 0.12  # outside the ball's particles (measured 0.33 d off)
    assert sc.emitted * len(sc.layer) == s.alive_mask().sum() > 100  # every particle emitted is still there
    assert sc.steps >= 30 * 16 and sc.fluid.density_error <= sc.fluid.tolerance
    from warpanim.errors import ConfigError

    with pytest.raises(ConfigError, match="solver=sph"):
        P.build(P.Config(frames=1, spacing=0.1, capacity=10, surface=False, solver="sph", device="cpu"))
    guarded = P.build(P.Config(frames=1, spacing=0.1, capacity=10, surface=False, guard=True, device="cpu"))
    assert len(guarded.system.constraints) == 2  # guard=true: the Box and the ball's MeshCollider back


def test_the_dam_break_column_falls_on_the_experiments_clock_while_its_front_runs_ahead():
    # a/d = 14 at the experiment's scale, T <= 3.4 (scripts/dam_break_validation.py runs the whole
    # range), t = 0 at the release, no shift: the column's height is within 5% of Martin &
    # Moyce's table to tau = 1.84 (measured 3.7%), while the front runs 5-17% ahead of it
    # from T = 0.84 on (measured 5.5-16.3%): the 5% front criterion is not met
    from warpanim.scenes.dam_break import MARTIN_MOYCE_TABLE_FRONT, MARTIN_MOYCE_TABLE_HEIGHT, martin_moyce_front

    a = 0.05715
    T, z, H = martin_moyce_front(a, a / 14, 4 * a / 14, 3.4, reach=6 * a, column=True)
    te, he = MARTIN_MOYCE_TABLE_HEIGHT[MARTIN_MOYCE_TABLE_HEIGHT[:, 0] <= 1.84].T
    height = np.interp(te, T / np.sqrt(2.0), H) / he - 1
    Te, ze = MARTIN_MOYCE_TABLE_FRONT[(MARTIN_MOYCE_TABLE_FRONT[:, 0] >= 0.8)].T
    front = np.interp(Te, T, z) / ze - 1
    assert len(te) == 8 and np.abs(height).max() < 0.05
    assert len(Te) == 14 and np.all(front > 0.04) and front.max() < 0.2


def test_move_boundary_recomputes_the_volumes_of_the_particles_that_moved_only():
    d = 0.04
    plate = np.stack(np.meshgrid(np.arange(0, 0.4, d / 2), np.arange(0, 0.4, d / 2), [0.0]), -1).reshape(-1, 3)
    near = plate + (0.0, 0.0, d / 2)  # a second plate half a spacing above: the two share their volumes

    def bound(boundary):  # a fluid's volumes exist once it is bound to a system
        s = wa.ParticleSystem(lattice((1, 1, 1), (1.08, 1.08, 1.08), d), mass=1.0, radius=d / 2, device="cpu")
        return s.set_solver(DFSPHFluid(2 * d, d, 2e-3, boundary=boundary))

    alone = bound(plate).psi.numpy().copy()
    fluid = bound(np.vstack([plate, near]))
    before = fluid.psi.numpy().copy()
    n = len(plate)
    assert np.all(before[n:] < 0.8 * alone)  # the neighbour plate covers part of each support
    fluid.move_boundary(np.vstack([plate, near + (0.0, 0.0, 1.0)]))  # the second plate 1 m away
    after = fluid.psi.numpy()
    np.testing.assert_allclose(after[n:], alone, rtol=1e-5)  # moved: its volume alone
    np.testing.assert_array_equal(after[:n], before[:n])  # unmoved: kept
