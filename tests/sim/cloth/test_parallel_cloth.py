"""Particles and cloth on several CPU threads give bit-identical results.

The flag scene (springs, gusting aerodynamic triangles, ground, moving pins) at a
size whose spring and triangle launches really split, the hair scene (strand
springs, drag, a moving head sphere and neck capsule, moving roots) and the
fountain scene (emitter, gravity, drag, ground) with enough particles that their
passes split, run ``N`` substeps at 1, 2 and 4 threads, directly (``System.step``)
and through ``System.advance`` (a captured graph replayed on several threads).
Every position and velocity must match bit for bit.
"""

import warnings

import numpy as np
import pytest

from warpanim import parallel
from warpanim.kernels.sim.cloth import aero as KA
from warpanim.kernels.sim.particles import colliders as KC
from warpanim.kernels.sim.particles import forces as KF
from warpanim.scene import load_scene_module
from warpanim.sim.cloth.aero import AeroTriangles
from warpanim.sim.cloth.cloth import stability_limit
from warpanim.sim.particles.forces import Drag, SpringDampers, colour_runs
from warpanim.sim.particles.integrators import COST_INTEGRATE_NS

THREADS = (1, 2, 4)


def _flag(nx=128, ny=128):
    mod = load_scene_module("flag")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the step is chosen below, not by the scene
        sc = mod.build(mod.Config(device="cpu", nx=nx, ny=ny, substeps=1))
    h = 0.8 * stability_limit(sc.system, sc.springs)[0]
    sc.pins.set(sc._targets(0.0), sc._targets(sc.frame_dt), sc.frame_dt)
    return sc, h


def _force(system, kind):
    return next(f for f in system.forces if isinstance(f, kind))


def _cloth_run(threads: int, graph: bool, steps: int = 12):
    with parallel.using_threads(threads):
        sc, h = _flag()
        s = sc.system
        if graph:
            s.advance(h * steps, steps)
            s.advance(h * steps, steps)  # a second replay of the same graph
        else:
            for _ in range(2 * steps):
                s.step(h)
        return s.positions(), s.velocities(), s.state.f.numpy()


def test_flag_launches_are_big_enough_to_split():
    sc, _ = _flag()
    for force in (_force(sc.system, SpringDampers), _force(sc.system, AeroTriangles)):
        assert len(force.plan.runs) == 2  # two colours
        for runs, cost in zip(force.plan.runs, force.plan.cost_ns):
            assert parallel.plan_chunks(runs.shape[0], cost, 2, parallel.MIN_CHUNK_US) > 1
            assert parallel.plan_chunks(runs.shape[0], cost, 4, parallel.MIN_CHUNK_US_GRAPH) == 4


@pytest.mark.parametrize("graph", [False, True], ids=["step", "advance_graph"])
def test_flag_with_aero_and_ground_is_bit_identical_at_1_2_4_threads(graph):
    ref = _cloth_run(1, graph)
    assert np.all(np.isfinite(ref[0])) and np.abs(ref[1]).max() > 1e-3  # it moved
    for t in THREADS[1:]:
        out = _cloth_run(t, graph)
        for a, b in zip(ref, out):
            assert np.array_equal(a, b), f"{t} threads, graph={graph}"


def _hair_run(threads: int, graph: bool, steps: int = 8):
    mod = load_scene_module("hair")
    with parallel.using_threads(threads):
        sc = mod.build(mod.Config(device="cpu", strands=3000))
        s, dt = sc.system, sc.frame_dt
        h = dt / sc.substeps
        c0, c1 = sc.head_center(0.0), sc.head_center(dt)
        vel = (c1 - c0) / dt
        r = mod.R
        sc.pins.set(c0 + r * sc.dirs, c1 + r * sc.dirs, dt)  # as Hair.advance, with our step count
        sc.head.move(c0, vel)
        sc.neck.move(c0 - [0, r * 0.6, 0], c0 - [0, r * 2.5, 0], vel)
        if graph:
            s.advance(h * steps, steps)
            s.advance(h * steps, steps)
        else:
            for _ in range(2 * steps):
                s.step(h)
        return s, (s.positions(), s.velocities())


@pytest.mark.parametrize("graph", [False, True], ids=["step", "advance_graph"])
def test_hair_with_moving_head_is_bit_identical_at_1_2_4_threads(graph):
    s, ref = _hair_run(1, graph)
    springs = _force(s, SpringDampers)
    for runs, cost in zip(springs.plan.runs, springs.plan.cost_ns):
        assert parallel.plan_chunks(runs.shape[0], cost, 2, parallel.MIN_CHUNK_US) > 1
    assert np.abs(ref[1]).max() > 1e-2  # the strands swing
    for t in THREADS[1:]:
        _, out = _hair_run(t, graph)
        for a, b in zip(ref, out):
            assert np.array_equal(a, b), f"{t} threads, graph={graph}"


def _fountain(rate=60000.0):
    mod = load_scene_module("fountain")
    return mod.build(mod.Config(device="cpu", rate=rate, substeps=4))


def _fountain_run(threads: int, graph: bool, frames: int = 6):
    with parallel.using_threads(threads):
        sc = _fountain()
        s = sc.system
        for f in range(1, frames + 1):
            if graph:
                sc.advance(f)
            else:  # the scene's frame, step by step without a graph
                sc.drag.set_wind((sc.wind_at(f * sc.frame_dt), 0.0, 0.0))
                for _ in range(sc.cfg.substeps):
                    s.step(sc.frame_dt / sc.cfg.substeps)
        return s.positions(), s.velocities(), s.alive_mask(), s.ids()


def test_fountain_particle_passes_are_big_enough_to_split():
    sc = _fountain()
    n = sc.system.count
    assert parallel.plan_chunks(n, COST_INTEGRATE_NS, 2, parallel.MIN_CHUNK_US) > 1
    drag = _force(sc.system, Drag)
    assert drag.kernel is KF.aerodynamic_drag


@pytest.mark.parametrize("graph", [False, True], ids=["step", "advance_graph"])
def test_fountain_is_bit_identical_at_1_2_4_threads(graph):
    ref = _fountain_run(1, graph)
    alive = ref[2]
    assert alive.sum() > 10000 and ref[0][alive, 1].max() > 0.5  # droplets in flight
    for t in THREADS[1:]:
        out = _fountain_run(t, graph)
        for a, b in zip(ref, out):
            assert np.array_equal(a, b), f"{t} threads, graph={graph}"


def test_colour_blocks_never_share_a_written_particle():
    """Within one launch (one colour), the particles each block writes are disjoint."""
    sc, _ = _flag(40, 30)
    springs = _force(sc.system, SpringDampers)
    c = springs.csr
    owner, start, other = c.owner.numpy(), c.start.numpy(), c.other.numpy()
    for runs in springs.plan.runs:
        seen = np.zeros(sc.system.count, dtype=np.int32)
        for o0, o1 in runs.numpy():
            hit = np.unique(np.concatenate([owner[o0:o1], other[start[o0] : start[o1]]]))
            seen[hit] += 1
        assert seen.max() == 1
    covered = np.concatenate([np.arange(a, b) for r in springs.plan.runs for a, b in r.numpy()])
    assert np.array_equal(np.sort(covered), np.arange(len(owner)))  # every owner exactly once


def test_colour_runs_of_a_scrambled_mesh_fall_back_to_one_block():
    """A vertex order that spans the whole mesh leaves one block: still correct, one thread."""
    owner = np.array([0, 1, 2, 3])
    start = np.array([0, 1, 2, 3, 4])
    far = np.array([99, 50, 60, 70])
    plan = colour_runs(owner, start, far, 6.5, "cpu")
    assert [r.numpy().tolist() for r in plan.runs] == [[[0, 4]]]


def test_kernels_take_the_chunk_offset_first():
    for k in (KF.spring_dampers, KF.uniform_gravity, KF.aerodynamic_drag, KA.aero_triangles, KC.sphere_contact):
        assert k.adj.args[0].label == "first"


def _sphere_cloth_run(threads: int, graph: bool, steps: int = 10):
    """A cloth balloon from trimesh's subdivided icosphere (10,242 vertices whose index order
    spans the whole sphere) falling in wind, its foot on the ground."""
    import trimesh

    from warpanim import AeroTriangles as Aero
    from warpanim import ClothMesh, ConstantWind, Gravity, Ground, make_cloth

    ball = trimesh.creation.icosphere(5, radius=0.5)
    mesh = ClothMesh.from_mesh(np.asarray(ball.vertices) + [0.0, 0.52, 0.0], ball.faces)
    with parallel.using_threads(threads):
        s, springs = make_cloth(mesh, density=0.2, ks=(400.0, 100.0, 5.0), kd=(0.02, 0.01, 0.002), device="cpu")
        s.add_force(Gravity())
        s.add_force(Aero(mesh.triangles, wind=ConstantWind((4.0, 0.0, 1.0))))
        s.add_constraint(Ground(friction=0.5))
        h = 0.8 * stability_limit(s, springs)[0]
        if graph:
            s.advance(h * steps, steps)
            s.advance(h * steps, steps)
        else:
            for _ in range(2 * steps):
                s.step(h)
        return s, (s.positions(), s.velocities())


@pytest.mark.parametrize("graph", [False, True], ids=["step", "advance_graph"])
def test_scattered_vertex_order_mesh_still_splits_and_is_bit_identical(graph):
    s, ref = _sphere_cloth_run(1, graph)
    for force in (_force(s, SpringDampers), _force(s, AeroTriangles)):
        for runs, cost in zip(force.plan.runs, force.plan.cost_ns):
            assert runs.shape[0] >= 8  # the sorted order gives many blocks (the index order: one)
            assert parallel.plan_chunks(runs.shape[0], cost, 2, parallel.MIN_CHUNK_US_GRAPH) > 1
    speed = np.linalg.norm(ref[1], axis=1)
    assert speed.mean() > 0.05 and ref[0][:, 1].min() >= 0.0  # falling, the ground holds its foot
    for t in THREADS[1:]:
        _, out = _sphere_cloth_run(t, graph)
        for a, b in zip(ref, out):
            assert np.array_equal(a, b), f"{t} threads, graph={graph}"


def test_banded_rank_keeps_a_grid_and_sorts_a_scattered_mesh():
    from warpanim.sim.particles.forces import banded_rank

    sc, _ = _flag(64, 48)
    pairs = sc.springs.pairs.numpy()
    assert np.array_equal(banded_rank(sc.system.positions(), pairs), np.arange(sc.system.count))
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (5000, 3)) * [10.0, 1.0, 1.0]
    near = np.argsort(x[:, 0])
    pairs = np.stack([near[:-3], near[3:]], 1)  # neighbours along x, scattered indices
    rank = banded_rank(x, pairs)
    r = rank[pairs]
    assert np.abs(r[:, 0] - r[:, 1]).max() <= 3 and sorted(rank) == list(range(5000))


@pytest.mark.parametrize("graph", [False, True], ids=["step", "advance_graph"])
def test_a_blow_up_names_the_same_step_and_lowest_particle_at_any_thread_count(graph):
    """Fault flags go through a true atomic min: with non-finite particles in every
    thread's chunk, the error names the lowest one, at 1, 2 and 4 threads."""
    from warpanim import Gravity, ParticleSystem
    from warpanim.errors import SimulationError

    n = 200_000
    x = np.zeros((n, 3))
    x[:, 0] = np.arange(n) * 1e-3
    bad = [199_990, 150_001, 100_003, 50_007, 7]  # one in each chunk at 4 threads, and more
    found = []
    for t in THREADS:
        with parallel.using_threads(t):
            s = ParticleSystem(x, mass=1.0, device="cpu")
            s.add_force(Gravity())
            assert parallel.plan_chunks(n, COST_INTEGRATE_NS, t, parallel.MIN_CHUNK_US) == t
            s.advance(0.01, 3) if graph else s.step(0.01)
            v = s.velocities()
            v[bad] = np.inf
            s.state.v.assign(v)
            with pytest.raises(SimulationError) as err:
                s.advance(0.01, 3) if graph else s.step(0.01)
            found.append((err.value.step, err.value.index))
    assert found == [found[0]] * len(THREADS) and found[0][1] == 7
