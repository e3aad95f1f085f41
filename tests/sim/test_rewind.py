"""The simulation core's promises: a copied state assigned back replays bit-identically,
two runs are bit-identical, the core's slots take any component, and particle ids are
given for life and never reused."""

import numpy as np
import pytest

import warpanim as wa
from warpanim import parallel
from warpanim.errors import ValidationError
from warpanim.sim.core import Constraint, Force, Solver, State, System
from warpanim.sim.sph.fluid import lattice, make_fluid


@pytest.fixture(autouse=True, params=[1, 2], ids=["1thread", "2threads"])
def cpu_threads(request):
    """Every rewind/rerun determinism test runs with CPU launches on one thread and on two."""
    with parallel.using_threads(request.param):
        yield request.param


def _fountain(capacity=400):
    s = wa.ParticleSystem.empty(capacity, mass=0.002, radius=0.02, device="cpu")
    s.add_emitter(
        wa.Emitter(
            center=(0, 0.1, 0),
            rate=600,
            speed=4,
            spread=0.3,
            disk_radius=0.05,
            lifetime=0.5,
            lifetime_jitter=0.2,
            seed=3,
        )
    )
    s.add_force(wa.Gravity())
    drag = s.add_force(wa.Drag(density=1.225, cd=0.47))
    s.add_constraint(wa.Ground(restitution=0.4, friction=0.3))
    ball = s.add_constraint(wa.Sphere((0.3, 0.5, 0), 0.25, friction=0.2))
    ball.move((0.3, 0.5, 0), velocity=(-0.8, 0.0, 0.0))  # moves on through every later step
    return s, drag


def _frames(s, drag, first, n, substeps=6):
    out = []
    for f in range(first, first + n):
        drag.set_wind((np.sin(0.7 * f), 0.0, 0.3))  # a gusting wind, a function of the frame
        s.advance(1 / 24, substeps)
        out.append((s.positions().copy(), s.velocities().copy(), s.ids().copy()))
    return out


def _same(a, b):
    return all(np.array_equal(x, y) for fa, fb in zip(a, b) for x, y in zip(fa, fb))


def test_particles_with_emitter_moving_collider_and_wind_replay_bit_identically_after_assign():
    s, drag = _fountain()
    _frames(s, drag, 0, 6)  # emitters, ring slots and the collider's clock are mid-run
    snap = s.state.copy()
    first = _frames(s, drag, 6, 10)
    s.state.assign(snap)
    again = _frames(s, drag, 6, 10)
    assert _same(first, again)
    assert s.alive_mask().sum() > 100  # the emitter ran through the replay


def test_two_runs_of_the_same_system_are_bit_identical():
    a, da = _fountain()
    b, db = _fountain()
    assert _same(_frames(a, da, 0, 12), _frames(b, db, 0, 12))


def test_changing_the_step_size_keeps_the_emission_rate_and_rewinds():
    s, drag = _fountain(capacity=2000)
    _frames(s, drag, 0, 4, substeps=6)
    snap = s.state.copy()
    first = _frames(s, drag, 4, 4, substeps=10)  # the emitter rebases its cursor on the device
    s.state.assign(snap)
    assert _same(first, _frames(s, drag, 4, 4, substeps=10))
    emitted = int((s.ids() >= wa.sim.particles.emitter.ID_STRIDE).sum())
    assert emitted == pytest.approx(600 * 8 / 24, abs=2)  # 600 particles/s over 8 frames, none lost


def test_cloth_with_gusting_aero_and_a_moving_sphere_replays_bit_identically():
    mesh = wa.ClothMesh.grid_mesh(14, 10, size=(1.0, 0.7), axes="xy", center=(0, 1.0, 0))
    cloth, springs = wa.make_cloth(
        mesh, density=0.15, ks=(400, 100, 5), kd=(0.02, 0.01, 0.002), pinned=[0, 13], device="cpu"
    )
    cloth.add_force(wa.Gravity())
    cloth.add_force(wa.AeroTriangles(mesh.triangles, cd=1.2, wind=wa.GustWind(base=(0, 0, 5), seed=2)))
    ball = cloth.add_constraint(wa.Sphere((0, 0.8, -0.4), 0.2, friction=0.3))
    ball.move((0, 0.8, -0.4), velocity=(0, 0, 1.0))
    sub = wa.sim.cloth.cloth.stable_substeps(cloth, springs, 1 / 30)

    def run(n):
        out = []
        for _ in range(n):
            cloth.advance(1 / 30, sub)
            out.append((cloth.positions().copy(), cloth.velocities().copy()))
        return out

    run(5)
    snap = cloth.state.copy()
    first = run(10)
    cloth.state.assign(snap)
    assert _same(first, run(10))
    assert np.abs(first[-1][0] - first[0][0]).max() > 0.01  # it moved


def test_sph_with_xsph_replays_bit_identically_including_its_neighbour_lists():
    d = 0.04
    x = lattice((0, 0, 0), (0.4, 0.2, 0.4), d)
    s, fluid = make_fluid(x, d, max_speed=2.0, periodic=((0, 0, 0), (0.4, 0.4, 0.4)), device="cpu")
    s.add_force(wa.Gravity((0.3, -9.81, 0.0)))
    s.add_constraint(wa.XSPH(fluid, 0.1))
    dt = fluid.max_step()

    def run(n):
        out = []
        for _ in range(n):
            s.advance(8 * dt, 8)
            out.append((s.positions().copy(), s.velocities().copy()))
        return out

    run(3)
    snap = s.state.copy()
    rebuilds = fluid.rebuilds
    first = run(6)
    assert fluid.rebuilds > rebuilds  # the replay crosses neighbour-list rebuilds
    s.state.assign(snap)
    assert _same(first, run(6))


def test_dfsph_warm_start_is_part_of_the_state():
    from warpanim.sim.sph.dfsph import DFSPHFluid
    from warpanim.sim.sph.fluid import box_boundary, calibrated_mass

    d, W = 0.04, 0.24
    x = lattice((0, 0, 0), (W, 0.24, W), d)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0), radius=0.5 * d, device="cpu")
    s.add_force(wa.Gravity())
    fluid = s.set_solver(
        DFSPHFluid(2 * d, d, 2e-3, boundary=box_boundary((0, 0, 0), (W, 1.0, W), d / 2), boundary_spacing=d / 2)
    )
    s.add_constraint(wa.Box((0, 0, 0), (W, 2.0, W), friction=0.0))

    def run(n):
        out = []
        for _ in range(n):
            s.step(2e-3)
            out.append((s.positions().copy(), fluid.p.numpy().copy()))
        return out

    run(5)
    snap = s.state.copy()
    first = run(5)
    assert np.abs(snap.__dict__[fluid.k_total_field].numpy()).max() > 0  # a warm start to carry
    s.state.assign(snap)
    assert _same(first, run(5))
    assert fluid.iterations >= fluid.min_iterations and fluid.density_error < fluid.tolerance


def test_emitted_particles_keep_one_id_for_life_and_ids_are_never_reused():
    s, drag = _fountain(capacity=120)  # a small ring: slots are recycled many times
    seen: dict[int, int] = {}  # id -> slot
    ended: set[int] = set()
    prev_alive = {}
    for _frame in range(48):
        drag.set_wind((0.0, 0.0, 0.0))
        s.advance(1 / 24, 6)
        ids, alive = s.ids(), s.alive_mask()
        now = {}
        for slot in np.flatnonzero(alive):
            i = int(ids[slot])
            assert i not in ended, f"id {i} came back after its particle died"
            assert seen.setdefault(i, slot) == slot  # an id never moves to another slot
            now[i] = slot
        ended |= set(prev_alive) - set(now)
        prev_alive = now
    emitted = [i for i in seen if i >= wa.sim.particles.emitter.ID_STRIDE]
    assert len(emitted) == len(set(emitted)) > 3 * 120  # every slot reused about 3 times, all ids new
    assert min(emitted) == wa.sim.particles.emitter.ID_STRIDE  # the first emitter's serials start at its base


def test_particle_ids_reach_usd_for_life(tmp_path):
    from pxr import Usd, UsdGeom

    out = tmp_path / "fountain.usdc"
    _run_fountain(out)
    stage = Usd.Stage.Open(str(out))
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Fountain"))
    spans: dict[int, list[int]] = {}
    for f in range(30):
        for i in np.asarray(pts.GetIdsAttr().Get(f)):
            spans.setdefault(int(i), []).append(f)
    assert len(spans) > 300
    for i, frames in spans.items():  # each id lives over one unbroken run of frames
        assert frames == list(range(frames[0], frames[0] + len(frames))), f"id {i} reappeared"


def _run_fountain(out):
    from warpanim.scene import apply_overrides, load_scene_module, run_scene

    mod = load_scene_module("fountain")
    cfg = apply_overrides(mod.Config(), ["rate=400", "lifetime=0.4", "frames=30", "device=cpu"])
    run_scene(mod.build(cfg), out)


class _Spin(Force):
    """A test force on a custom model: f = -k x on a 'scalar body' state."""

    def __init__(self, k):
        self.k = k

    def apply(self, model, state):
        import warp as wp

        wp.launch(_spring_kernel, model.count, inputs=[state.x, self.k, state.f], device=model.device)


def test_a_new_kind_of_model_plugs_into_the_system_with_its_own_solver():
    """A harmonic oscillator built only from the core's slots (what rigid bodies and grid
    fluids do): period 2 pi sqrt(m/k) from symplectic Euler, rewinding like the rest."""
    import warp as wp

    from warpanim.sim.core import Model

    class Osc(Model):
        def __init__(self, n):
            self.count, self.device = n, wp.get_device("cpu")

        def describe(self, state, index):
            return f"oscillator {index}"

    class OscState(State):
        def __init__(self, x0):
            super().__init__(wp.get_device("cpu"))
            self.add("x", wp.array(x0, dtype=float, device=self.device))
            self.add("v", wp.zeros(len(x0), dtype=float, device=self.device))
            self.add("f", wp.zeros(len(x0), dtype=float, device=self.device))

    class OscSolver(Solver):
        def begin_step(self, model, state):
            wp.launch(_clear_kernel, model.count, inputs=[state.f, state.status], device=model.device)

        def step(self, model, state, dt):
            wp.launch(_osc_step, model.count, inputs=[state.x, state.v, state.f, dt, state.status], device=model.device)

    sysm = System(Osc(2), OscState(np.array([1.0, 0.5])), OscSolver())
    sysm.add_force(_Spin(4.0))  # k = 4, m = 1: period pi
    with pytest.raises(ValidationError):
        sysm.add_force(object())
    xs = []
    for _ in range(400):
        sysm.advance(np.pi / 200, 10)
        xs.append(sysm.state.x.numpy()[0])
    xs = np.array(xs)
    crossings = np.flatnonzero((xs[:-1] > 0) & (xs[1:] <= 0))
    assert np.diff(crossings).mean() * np.pi / 200 == pytest.approx(np.pi, rel=2e-3)  # one period
    snap = sysm.state.copy()
    sysm.advance(0.3, 5)
    a = sysm.state.x.numpy().copy()
    sysm.state.assign(snap)
    sysm.advance(0.3, 5)
    assert np.array_equal(a, sysm.state.x.numpy())
    assert sysm.step_count == 400 * 10 + 5


def test_constraint_and_force_slots_refuse_the_wrong_kind():
    s = wa.ParticleSystem(np.zeros((2, 3)), device="cpu")
    with pytest.raises(ValidationError):
        s.add_constraint(wa.Gravity())
    with pytest.raises(ValidationError):
        s.add_force(wa.Ground())
    assert isinstance(wa.Ground(), Constraint) and isinstance(wa.Gravity(), Force)


import warp as wp  # noqa: E402


@wp.kernel
def _spring_kernel(x: wp.array(dtype=float), k: float, f: wp.array(dtype=float)):
    i = wp.tid()
    f[i] = f[i] - k * x[i]


@wp.kernel
def _clear_kernel(f: wp.array(dtype=float), status: wp.array(dtype=wp.int32)):
    i = wp.tid()
    f[i] = 0.0
    if i == 0:
        status[0] = status[0] + 1


@wp.kernel
def _osc_step(
    x: wp.array(dtype=float),
    v: wp.array(dtype=float),
    f: wp.array(dtype=float),
    dt: float,
    status: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    v[i] = v[i] + f[i] * dt
    x[i] = x[i] + v[i] * dt
