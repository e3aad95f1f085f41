"""SPH on several CPU threads gives bit-identical results (issue 16).

WCSPH (a periodic box with XSPH and cohesion; the guard-free dam break on Akinci
boundary particles), PCISPH and DFSPH (the same dam break, with their iteration
counts), the pour (an emitter: mostly dead particles) and a two-way rigid-coupled
ball (DFSPH, moving boundary particles, the reaction summed into the body by fixed
blocks) run at 1, 2 and 4 threads, through
``System.advance`` and through ``System.step``. Every position, velocity, density,
pressure, iteration count and body wrench must match bit for bit. (SPH solvers are
not graph-safe, their HashGrid rebuild is not captured, so ``advance`` steps with
direct launches: the split comes from ``parallel.launch``.) Each case also checks
that its passes really split at 2 threads, so it cannot pass unsplit.
"""

import numpy as np
import pytest
import warp as wp

import warpanim as wa
from warpanim import parallel
from warpanim.kernels.sim.sph import fluid as K
from warpanim.scene import load_scene_module
from warpanim.sim.coupling.body_springs import advance_together
from warpanim.sim.coupling.sph_rigid import RigidBoundary
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.sph import fluid as S
from warpanim.sim.sph.dfsph import DFSPHFluid
from warpanim.sim.sph.fluid import XSPH, calibrated_mass, lattice, make_fluid

THREADS = (1, 2, 4)


class _Split:
    """Records, while active, the kernels whose launches ``parallel.launch`` really split
    (more than one chunk at the current thread count) and the worker hand-offs."""

    def __init__(self, monkeypatch):
        self.split, self.handoffs = set(), 0
        launch, run = parallel.launch, parallel.pool.POOL.run

        def counted_launch(kernel, dim, inputs, device=None, cost_ns=20.0):
            if parallel.plan_chunks(dim, cost_ns, parallel.threads(), parallel.MIN_CHUNK_US) > 1:
                self.split.add(kernel.key)
            return launch(kernel, dim, inputs, device, cost_ns)

        def counted_run(fns):
            fns = list(fns)
            self.handoffs += len(fns) > 1
            return run(fns)

        team_run = parallel.native.TEAM.run

        def counted_team_run(cmd0, chunks):
            self.handoffs += len(chunks) > 1
            return team_run(cmd0, chunks)

        monkeypatch.setattr(parallel, "launch", counted_launch)
        monkeypatch.setattr(parallel.pool.POOL, "run", counted_run)
        monkeypatch.setattr(parallel.native.TEAM, "run", counted_team_run)


def _run(build, threads: int, graph: bool, steps: int, substeps: int = 1):
    """Build at ``threads`` threads and take ``steps`` advances of ``substeps`` (or as many
    single steps); returns every array the run produced (host copies)."""
    with parallel.using_threads(threads):
        s, fluid, dt, extra = build()
        for _ in range(steps):
            if graph:
                s.advance(dt * substeps, substeps)
            else:
                for _ in range(substeps):
                    s.step(dt)
        out = {"x": s.positions(), "v": s.velocities(), "rho": fluid.rho.numpy(), "p": fluid.p.numpy()}
        out["nbr_count"] = fluid.nbr_count.numpy()
        out["rebuilds"] = np.array([fluid.rebuilds])
        for k, f in extra.items():
            out[k] = np.asarray(f())
        return out


def _assert_identical(runs):
    ref = runs[0]
    for r in runs[1:]:
        for k in ref:
            assert np.array_equal(ref[k], r[k]), k


def _all_runs(build, steps, substeps=1):
    return [_run(build, t, g, steps, substeps) for g in (True, False) for t in THREADS]


# -- WCSPH in a periodic box: pair forces, cohesion, XSPH --------------------------------


def _periodic():
    d = 0.05
    lo, hi = np.zeros(3), np.full(3, 0.6)
    x = lattice(lo, hi, d)
    x += np.random.default_rng(1).normal(0.0, 0.05 * d, x.shape)
    s, fluid = make_fluid(x, d, periodic=(lo, hi), cohesion=1.0, max_speed=1.0, device="cpu")
    s.state.v.assign(np.random.default_rng(2).normal(0.0, 0.2, x.shape).astype(np.float32))
    s.add_constraint(XSPH(fluid, 0.1))
    return s, fluid, fluid.max_step(), {}


def test_wcsph_periodic_box_with_xsph_and_cohesion_is_bit_identical_at_1_2_4_threads(monkeypatch):
    with parallel.using_threads(2):
        rec = _Split(monkeypatch)
        s, fluid, dt, _ = _periodic()
        s.step(dt)
        assert s.count == 1728
        assert {"density_pressure_list", "pressure_viscosity_list", "xsph_velocity", "verlet_lists"} <= rec.split
        assert rec.handoffs >= 4
    monkeypatch.undo()
    runs = _all_runs(_periodic, steps=3, substeps=4)
    assert runs[0]["rebuilds"][0] >= 2  # the Verlet list was rebuilt on the way (moving particles)
    _assert_identical(runs)


# -- the dam break on Akinci boundary particles: WCSPH, PCISPH, DFSPH -----------------


def _dam(solver):
    def build():
        mod = load_scene_module("dam_break")
        sc = mod.build(mod.Config(frames=1, spacing=0.05, surface=False, solver=solver, device="cpu"))
        fl = sc.fluid
        extra = {}
        if solver != "wcsph":
            extra["iterations"] = lambda: [fl.iterations, fl.density_error]
        if solver == "dfsph":
            extra["divergence"] = lambda: [fl.divergence_iterations, fl.divergence_error]
            extra["k_total"] = lambda: fl.k_total.numpy()
        return sc.system, fl, sc.dt, extra

    return build


@pytest.mark.parametrize(
    "solver,steps,kernels",
    [
        ("wcsph", 12, {"boundary_density", "boundary_pressure", "pressure_viscosity_list"}),
        ("pcisph", 4, {"pcisph_correct", "pcisph_pressure_force", "boundary_density"}),
        ("dfsph", 4, {"dfsph_factor", "dfsph_source", "dfsph_correct", "boundary_density"}),
    ],
)
def test_dam_break_on_boundary_particles_is_bit_identical_at_1_2_4_threads(monkeypatch, solver, steps, kernels):
    with parallel.using_threads(2):
        rec = _Split(monkeypatch)
        s, fluid, dt, _ = _dam(solver)()
        s.step(dt)
        assert s.count == 1350 and fluid.xb.shape[0] > 5000
        assert kernels | {"density_pressure_list", "verlet_lists"} <= rec.split
    monkeypatch.undo()
    runs = _all_runs(_dam(solver), steps=2, substeps=steps // 2)
    if solver == "pcisph":
        assert runs[0]["iterations"][0] >= 3  # the predictive-corrective loop ran its passes
    if solver == "dfsph":
        assert runs[0]["iterations"][0] >= 2 and runs[0]["divergence"][0] >= 1
    _assert_identical(runs)


# -- two-way rigid coupling: a ball flies into a blob (DFSPH) -----------------------------


def _ball():
    d, dt = 0.03, 2e-3
    x = lattice((0, 0, 0), (0.36, 0.36, 0.36), d)
    bb = RigidBodyBuilder()
    bb.add_sphere(0.08, density=500.0, x=(0.18, 0.18, -0.12), v=(0.0, 0.0, 1.5))
    bodies = bb.build(device="cpu")
    rb = RigidBoundary(bodies, d / 2, two_way=True)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0), radius=d / 2, device="cpu")
    fluid = s.set_solver(DFSPHFluid(2 * d, d, dt, max_speed=2.0, boundary=rb.boundary))
    rb.attach(s, fluid)

    class Pair:  # steps the fluid, then the bodies (advance_together), like a System
        def advance(self, h, n):
            advance_together([s, bodies], h, n)

        def step(self, h):
            s.step(h)
            bodies.step(h)

        positions, velocities, count = s.positions, s.velocities, s.count

    extra = {
        "force": lambda: rb.force.numpy(),
        "torque": lambda: rb.torque.numpy(),
        "body_x": lambda: bodies.state.body_x.numpy(),
        "body_v": lambda: bodies.state.body_v.numpy(),
        "body_w": lambda: bodies.state.body_w.numpy(),
    }
    return Pair(), fluid, dt, extra


def test_two_way_rigid_coupling_is_bit_identical_at_1_2_4_threads(monkeypatch):
    with parallel.using_threads(2):
        rec = _Split(monkeypatch)
        pair, fluid, dt, _ = _ball()
        pair.step(dt)
        assert pair.count == 1728
        assert {"body_reaction_blocks", "dfsph_factor", "boundary_density"} <= rec.split
    monkeypatch.undo()
    runs = _all_runs(_ball, steps=3, substeps=8)
    assert np.abs(runs[0]["force"]).max() > 0.0  # the fluid pushes back on the ball by then
    _assert_identical(runs)


def test_rigid_reaction_by_blocks_sums_to_the_per_particle_reaction():
    """The blocked reaction (the CPU path) against a float64 sum of each particle's term."""
    pair, fluid, dt, extra = _ball()
    for _ in range(25):
        pair.step(dt)
    f, t = extra["force"](), extra["torque"]()
    assert np.linalg.norm(f[0]) > 0.1  # N
    # the reaction of the last step, recomputed in float64 on the host over all pairs, at the
    # positions the step started from (symplectic Euler: x_new = x + dt v_new)
    rb = fluid.reactions[0].__self__
    x_prev = pair.positions().astype(np.float64) - dt * pair.velocities().astype(np.float64)
    xb = fluid.xb.numpy().astype(np.float64)[rb.first :]
    psi = fluid.psi.numpy().astype(np.float64)[rb.first :]
    k = fluid.k_total.numpy().astype(np.float64) + fluid.k_div.numpy().astype(np.float64)
    mass = calibrated_mass(0.03, 0.06, 1000.0)
    h = fluid.h
    d = x_prev[:, None, :] - xb[None, :, :]
    r = np.linalg.norm(d, axis=2)
    q = r / h
    lk = 48.0 / (np.pi * h**3)
    g = np.where(q <= 0.5, lk * q * (3 * q - 2), -lk * np.maximum(1 - q, 0) ** 2)
    g = np.where((q < 1.0) & (r > 1e-12), g / (np.maximum(r, 1e-12) * h), 0.0)
    F = (mass * k[:, None] * psi[None, :] * g)[:, :, None] * d
    np.testing.assert_allclose(f[0], F.sum((0, 1)), rtol=2e-3, atol=1e-3)
    st = rb.bodies.state  # the body has stepped since: its centre then (symplectic Euler)
    centre = st.body_x.numpy().astype(np.float64)[0] - dt * st.body_v.numpy().astype(np.float64)[0]
    arm = xb - centre
    np.testing.assert_allclose(t[0], np.cross(arm[None, :, :], F).sum((0, 1)), rtol=5e-3, atol=1e-4)


# -- the blocked reductions themselves ----------------------------------------------------


def test_max_displacement_by_blocks_is_the_exact_max_at_1_2_4_threads():
    rng = np.random.default_rng(3)
    n = 40_000
    assert parallel.plan_chunks(-(-n // S.BLOCK), S.COST_DISP_NS, 2, parallel.MIN_CHUNK_US) > 1
    x = wp.array(rng.random((n, 3)), dtype=wp.vec3, device="cpu")
    x_ref = wp.array(x.numpy() + rng.normal(0, 1e-3, (n, 3)), dtype=wp.vec3, device="cpu")
    alive_h = (rng.random(n) > 0.1).astype(np.int32)
    alive = wp.array(alive_h, dtype=wp.int32, device="cpu")
    valid = wp.ones(1, dtype=wp.int32, device="cpu")
    per = S.SPHFluid(0.1).periodic  # (off)
    blocks = -(-n // S.BLOCK)
    want = np.linalg.norm((x.numpy() - x_ref.numpy()).astype(np.float64), axis=1)[alive_h != 0].max()
    for t in THREADS:
        out = wp.zeros(blocks, dtype=float, device="cpu")
        with parallel.using_threads(t):
            parallel.launch(K.max_displacement_blocks, blocks, [S.BLOCK, x, x_ref, alive, per, valid, out], "cpu")
        assert np.isclose(out.numpy().max(), want, rtol=1e-6)
        if t == 1:
            ref = out.numpy().copy()
        assert np.array_equal(out.numpy(), ref)


def test_colour_field_splits_over_grid_slabs_bit_identically():
    s, fluid, dt, _ = _periodic()
    s.step(dt)
    shape = (44, 40, 40)
    assert parallel.plan_chunks(shape, S.COST_SPLAT_NS, 2, parallel.MIN_CHUNK_US) > 1
    fields = []
    for t in THREADS:
        with parallel.using_threads(t):
            fields.append(fluid.color_field(s.model, s.state, (-0.05, -0.05, -0.05), 0.0175, shape).numpy())
    assert 0.8 < np.median(fields[0][10:30, 10:30, 10:30]) < 1.2  # about 1 inside the fluid
    for f in fields[1:]:
        assert np.array_equal(fields[0], f)


@pytest.mark.parametrize("solver", ["wcsph", "pcisph", "dfsph"])
def test_skipping_particles_far_from_the_boundary_changes_no_bit(solver):
    """The boundary passes skip particles with no boundary particle within h + skin at the
    last list build (kernels.sph.boundary_near); with every particle querying (as for a
    moving boundary) the run must be the same to the bit."""
    runs = []
    for moving in (False, True):
        s, fluid, dt, extra = _dam(solver)()
        fluid.moving_boundary = moving
        for _ in range(6):
            s.step(dt)
        near = fluid.neighbors(s.state).near.numpy()
        if not moving:
            assert 0.2 < near.mean() < 0.9  # many particles skip, many do not
        else:
            assert near.all()
        runs.append({"x": s.positions(), "v": s.velocities(), "rho": fluid.rho.numpy(), "p": fluid.p.numpy()})
    _assert_identical(runs)


@pytest.mark.parametrize("solver", ["pcisph", "dfsph"])
def test_the_cuda_reduction_path_gives_the_same_bits_on_one_cpu_thread(solver):
    """On CUDA the solves' error sums and live count are atomics (true ones there) and the
    largest displacement one atomic_max slot; on one CPU thread those run in index order,
    so they must give exactly the CPU path's serial sums and block maxima."""
    runs = []
    with parallel.using_threads(1):
        for serial in (1, 0):
            s, fluid, dt, extra = _dam(solver)()
            fluid._serial = serial  # 0: the CUDA path (count_live, err_sum atomics, max_displacement)
            for _ in range(4):
                s.step(dt)
            runs.append({"x": s.positions(), "p": fluid.p.numpy(), **{k: np.asarray(f()) for k, f in extra.items()}})
    assert runs[0]["iterations"][0] >= 2
    _assert_identical(runs)


def test_pour_with_an_emitter_and_dead_particles_is_bit_identical_at_1_2_4_threads(monkeypatch):
    """The pour scene (a nozzle emitting into a tank, DFSPH, adaptive CFL substeps): most
    particles are still unborn, so every pass and the serial sums skip dead ones (and the
    passes' launch costs scale with the live share: only the Verlet list splits here)."""
    mod = load_scene_module("pour")
    runs = []
    for t in THREADS:
        with parallel.using_threads(t):
            rec = _Split(monkeypatch) if t == 2 else None
            sc = mod.build(mod.Config(frames=10, spacing=0.05, capacity=2000, surface=False, device="cpu"))
            for f in range(10):
                sc.advance(f)
            if rec is not None:
                assert "verlet_lists" in rec.split and rec.handoffs > 0
                assert "dfsph_source" not in rec.split  # 48 live particles: not worth a hand-off
                monkeypatch.undo()
            alive = sc.system.alive_mask()
            runs.append({"x": sc.system.positions(), "v": sc.system.velocities(), "alive": alive})
            runs[-1]["its"] = np.array([sc.fluid.iterations, sc.fluid.divergence_iterations, sc.steps])
    assert 30 < runs[0]["alive"].sum() < 2000  # the jet is running (48 born of 2000 by frame 10)
    _assert_identical(runs)
