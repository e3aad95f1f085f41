"""Marching cubes and neighbour search split over CPU threads: the outputs are
bit-identical at 1, 2 and 4 threads, on launches big enough that they really split."""

import numpy as np
import pytest
import warp as wp

import warpanim as wa
from warpanim import parallel
from warpanim.sim.geometry import surface as S
from warpanim.sim.geometry.surface import MarchingCubes
from warpanim.sim.sph import neighbors as NB
from warpanim.sim.sph.fluid import lattice, make_fluid
from warpanim.sim.sph.neighbors import SpatialHash, grid_query, neighbor_lists, verlet_lists

THREADS = (1, 2, 4)


def _splits(dim, cost_ns):
    return parallel.plan_chunks(dim, cost_ns, 2, parallel.MIN_CHUNK_US) > 1


def _edges(t):
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), 1)
    return np.unique(e, axis=0, return_counts=True)


@pytest.fixture(scope="module")
def dam_break_field():
    """The colour field of a falling SPH water column on a 64^3 grid (level 0.5)."""
    d = 0.04
    x = lattice((0.02, 0.02, 0.02), (0.3, 0.5, 0.3), d)
    s, fluid = make_fluid(x, d, device="cpu")
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Box((0, 0, 0), (0.8, 0.8, 0.8), friction=0.0))
    dt = fluid.max_step()
    for _ in range(40):
        s.step(dt)
    fluid.update_density(s.model, s.state)
    # the grid reaches farther than h past the box on every side: the surface closes inside it
    margin = 1.25 * fluid.h
    spacing = (0.8 + 2 * margin) / 63
    field = fluid.color_field(s.model, s.state, (-margin,) * 3, spacing, (64, 64, 64))
    return field, spacing, margin, len(x) * d**3


def test_marching_cubes_passes_are_split_at_64_cubed():
    nx = ny = nz = 64
    assert _splits(nx * ny, S.COST_CLASSIFY_NS_PER_NODE * nz)
    assert _splits((nx, ny), S.COST_COUNT_NS)
    assert _splits((nx, ny), S.COST_VERTEX_NS)
    assert _splits((nx - 1, ny - 1), S.COST_TRIANGLE_NS)


def test_dam_break_surface_is_bit_identical_at_1_2_4_threads(dam_break_field):
    field, spacing, margin, fluid_volume = dam_break_field
    mc = MarchingCubes((-margin,) * 3, spacing, field.shape, device="cpu")
    meshes = []
    for t in THREADS:
        with parallel.using_threads(t):
            meshes.append(mc.extract(field, 0.5))
    p, n, tri = meshes[0]
    assert len(tri) > 2000  # a real surface, not an empty grid
    _, counts = _edges(tri)
    assert np.all(counts == 2)  # closed and welded
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    q = p.astype(np.float64)
    volume = abs(np.einsum("ij,ij->i", q[tri[:, 0]], np.cross(q[tri[:, 1]], q[tri[:, 2]])).sum()) / 6
    assert abs(volume / fluid_volume - 1) < 0.2  # it wraps the water (measured 9% over N d^3)
    for other in meshes[1:]:
        for a, b in zip(meshes[0], other):
            assert a.dtype == b.dtype and np.array_equal(a, b)


def test_metaball_and_noise_fields_are_bit_identical_at_1_2_4_threads():
    # metaballs on a 64 x 64 x 130 grid (two 64-bit words per column and a partial third)
    x = np.linspace(-1.0, 1.0, 64)
    z = np.linspace(-2.0, 2.0, 130)
    X, Y, Z = np.meshgrid(x, x, z, indexing="ij")
    centres = [(-0.3, 0.1, -0.8, 0.35), (0.25, -0.2, 0.0, 0.45), (0.0, 0.3, 0.9, 0.3), (0.1, 0.0, 0.5, 0.25)]
    f = sum(r * r / ((X - a) ** 2 + (Y - b) ** 2 + (Z - c) ** 2 + 1e-6) for a, b, c, r in centres)
    noise = np.random.default_rng(4).normal(size=(64, 40, 64)).astype(np.float32)
    for field, level in ((f.astype(np.float32), 1.0), (noise, 0.0)):
        mc = MarchingCubes((-1.0, -1.0, -2.0), 0.03, field.shape, device="cpu")
        meshes = []
        for t in THREADS:
            with parallel.using_threads(t):
                meshes.append(mc.extract(-field if level == 1.0 else field, -level if level == 1.0 else level))
        assert len(meshes[0][2]) > 2000
        for other in meshes[1:]:
            for a, b in zip(meshes[0], other):
                assert np.array_equal(a, b)


def _cloud(n=20000, seed=0):
    """A dam-break-like block (jittered lattice, 3/4 of the points) beside a sparse spray of droplets."""
    rng = np.random.default_rng(seed)
    block = lattice((0, 0, 0), (0.6, 0.4, 0.5), 0.016)[: n * 3 // 4]
    block = block + rng.normal(0, 0.003, block.shape)
    spray = rng.uniform((0.6, 0.0, 0.0), (1.6, 0.6, 0.5), (n - len(block), 3))
    return np.concatenate([block, spray]).astype(np.float32)


def test_neighbour_queries_are_split_and_identical_at_1_2_4_threads():
    x = _cloud(40000)
    h = 0.035
    n = len(x)
    for cost in (NB.COST_HASH_NS, NB.COST_COMPACT_NS, NB.COST_HASH_QUERY_NS, NB.COST_GRID_QUERY_NS):
        assert _splits(n, cost)
    out = {}
    for method in ("spatialhash", "hashgrid"):
        runs = []
        for t in THREADS:
            with parallel.using_threads(t):
                runs.append(neighbor_lists(x, h, method, device="cpu"))
        for st, nb in runs[1:]:
            assert np.array_equal(st, runs[0][0]) and np.array_equal(nb, runs[0][1])
        out[method] = runs[0]
    st, nb = out["spatialhash"]
    counts = np.diff(st)
    assert counts.min() >= 1 and counts.mean() > 20  # each point is its own neighbour
    # the two structures find the same sets (the same float32 distance test)
    st2, nb2 = out["hashgrid"]
    assert np.array_equal(counts, np.diff(st2))
    i = np.repeat(np.arange(n), counts)
    pairs = np.sort(i.astype(np.int64) * n + nb)
    assert np.array_equal(pairs, np.sort(np.repeat(np.arange(n), np.diff(st2)).astype(np.int64) * n + nb2))
    assert np.array_equal(pairs, np.sort(nb.astype(np.int64) * n + i))  # symmetric: j near i iff i near j


def test_hash_collisions_give_the_same_counts_as_the_grid_at_any_thread_count():
    x = _cloud(12000, seed=3)
    h = 0.05
    xw = wp.array(x, dtype=wp.vec3, device="cpu")
    n = len(x)
    grid = wp.HashGrid(32, 32, 32, device="cpu")
    grid.build(xw, h)
    ref = wp.zeros(n, dtype=wp.int32, device="cpu")
    grid_query(grid, xw, h, ref, device="cpu")
    for table in (101, 1021, None):  # 101 buckets: almost every bucket holds several cells
        sh = SpatialHash(n, h, table_size=table, device="cpu")
        for t in THREADS:
            with parallel.using_threads(t):
                sh.build(xw)
                for by_cell in (True, False):  # buckets answered per cell (CPU) or per particle (GPU)
                    counts = wp.zeros(n, dtype=wp.int32, device="cpu")
                    sh.query(h, counts, by_cell=by_cell)
                    assert np.array_equal(counts.numpy(), ref.numpy()), (table, t, by_cell)
        if table == 101:
            assert sh.info.numpy()[:, 3].sum() > 50  # the collision path really ran


def test_spatial_hash_build_and_query_replay_from_a_parallel_graph():
    x = _cloud(16000, seed=5)
    h = 0.045
    n = len(x)
    xw = wp.array(x, dtype=wp.vec3, device="cpu")
    sh = SpatialHash(n, h, device="cpu")
    ref = wp.zeros(n, dtype=wp.int32, device="cpu")
    with parallel.using_threads(1):
        sh.build(xw)
        sh.query(h, ref)
    counts = wp.zeros(n, dtype=wp.int32, device="cpu")
    with parallel.using_threads(2):
        with parallel.ScopedCapture("cpu") as cap:
            sh.build(xw)
            sh.query(h, counts)
        assert isinstance(cap.graph, parallel.ParallelGraph)  # the captured query really split
        xw.assign(x[::-1].copy())  # the graph reads the arrays at replay: new positions, new answer
        parallel.capture_launch(cap.graph)
    assert np.array_equal(counts.numpy()[::-1], ref.numpy())


def test_query_radius_above_the_cell_is_refused():
    sh = SpatialHash(10, 0.1, device="cpu")
    sh.build(wp.zeros(10, dtype=wp.vec3, device="cpu"))
    with pytest.raises(wa.WarpanimError, match="radius"):
        sh.query(0.2, wp.zeros(10, dtype=wp.int32, device="cpu"))


def _periodic(lo=None, hi=None):
    from warpanim.kernels.sim.sph.common import Periodic

    per = Periodic()
    per.on = 0
    per.size = per.inv = per.lo = wp.vec3(0.0)
    if lo is not None:
        size = np.asarray(hi, float) - np.asarray(lo, float)
        per.on, per.size, per.inv, per.lo = 1, wp.vec3(*size), wp.vec3(*(1.0 / size)), wp.vec3(*lo)
    return per


@pytest.mark.parametrize("periodic", [False, True], ids=["open", "periodic"])
def test_sph_verlet_lists_split_over_threads_equal_the_single_threaded_kernel(periodic):
    from warpanim.kernels.sim.sph import neighbors as KN

    x = _cloud(30000, seed=7)
    x[:, 1] = np.mod(x[:, 1], 0.6)
    n, radius = len(x), 0.04
    per = _periodic((0.0, 0.0, 0.0), (1.6, 0.6, 0.5)) if periodic else _periodic()
    assert _splits(n, NB.COST_VERLET_NS)
    xw = wp.array(x, dtype=wp.vec3, device="cpu")
    alive = wp.array((np.arange(n) % 17 != 0).astype(np.int32), device="cpu")  # some dead particles
    grid = wp.HashGrid(32, 32, 32, device="cpu")
    grid.build(xw, radius)
    for cap in (96, 24):  # 24: the dense block overflows its rows
        ref = [wp.zeros((n, cap), dtype=wp.int32, device="cpu"), wp.zeros(n, dtype=wp.int32, device="cpu")]
        ref_x = wp.zeros(n, dtype=wp.vec3, device="cpu")
        over = wp.zeros(1, dtype=wp.int32, device="cpu")
        wp.launch(KN.build_neighbor_list, n, inputs=[grid.id, xw, alive, radius], device="cpu",
                  outputs=[ref[0], ref[1], ref_x, over, per])  # fmt: skip
        for t in THREADS:
            nbr = wp.full((n, cap), -7, dtype=wp.int32, device="cpu")
            count, need = wp.zeros(n, dtype=wp.int32, device="cpu"), wp.zeros(n, dtype=wp.int32, device="cpu")
            x_ref = wp.zeros(n, dtype=wp.vec3, device="cpu")
            with parallel.using_threads(t):
                most = verlet_lists(grid, xw, alive, radius, nbr, count, x_ref, per, need, device="cpu")
            assert most == int(over.numpy()[0]) and (most > cap) == (cap == 24)
            assert np.array_equal(count.numpy(), ref[1].numpy()) and np.array_equal(x_ref.numpy(), ref_x.numpy())
            c, a, b = count.numpy(), nbr.numpy(), ref[0].numpy()
            filled = np.arange(cap)[None, :] < c[:, None]
            assert np.array_equal(np.where(filled, a, -1), np.where(filled, b, -1))
        if cap == 96:
            assert c.mean() > 20 and np.all(a[filled] != np.repeat(np.arange(n), c))  # self excluded
