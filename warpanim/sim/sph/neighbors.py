"""Neighbour search for SPH: ``wp.HashGrid`` or the course's spatial hash table.

Both answer "which particles lie within h of x" through a kernel-side
iteration; :func:`neighbor_lists` returns them as CSR arrays (for tests and
benchmarks), :meth:`SpatialHash.query` and :func:`grid_query` count (or list)
them on device. :class:`SpatialHash` is the course's table (primes 73856093,
19349663, 83492791; table size about the particle count) with compact,
cell-sorted storage (Ihmsen et al. 2011): particles are radix-sorted by
bucket, so a bucket's particles (and their positions) are one contiguous run.

Every kernel here writes only its own element's slots (a particle's count and
list row, a bucket's record written by its first entry), so each launch is split
over CPU threads (:func:`warpanim.parallel.launch`) with bit-identical results;
only Warp's radix sort and scan (native, one thread) are not. The SPH solver
builds its Verlet lists with :func:`verlet_lists` on every device (split, a
per-particle overflow); ``build_neighbor_list`` (one shared ``wp.atomic_max``)
remains as the single-threaded reference the tests compare against.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.sph import neighbors as K

# Measured single-core cost per launched element (ns) on the 2-core build machine
# (100k uniform points, ~30 neighbours each); they only decide whether a launch is split.
COST_HASH_NS = 4.0  # hash_particles
COST_CLEAR_NS = 0.7  # clear_buckets
COST_COMPACT_NS = 11.0  # compact_buckets (the radix sort between them: about 7 ns, one thread)
COST_HASH_QUERY_NS = 650.0  # hash_lists (count or fill)
COST_GRID_QUERY_NS = 1150.0  # grid_lists (count or fill)
COST_VERLET_NS = 1500.0  # verlet_lists (an SPH fluid, ~35 neighbours within h + skin)


class SpatialHash:
    """The course's hash table over particles, rebuilt with :meth:`build`.

    Args:
        capacity: most particles a build may hold.
        cell: cell size (m); a query radius must not exceed it.
        table_size: buckets (default: the capacity, the course's "about the particle count").

    After :meth:`build`, ``order[e]`` is the particle of sorted entry ``e``, ``x_sorted[e]``
    its position, and bucket ``k`` holds entries ``start[k] .. end[k]`` (-1 when empty);
    ``info[k] = (cell, mixed)``. Every pass but Warp's radix sort (native, one thread) is
    split over CPU threads by :func:`warpanim.parallel.launch`.
    """

    def __init__(self, capacity: int, cell: float, table_size: int | None = None, device=None):
        if not cell > 0:
            raise ValidationError(f"cell: must be > 0, got {cell}")
        self.capacity = int(capacity)
        self.cell = float(cell)
        self.table_size = int(table_size or max(1, self.capacity))
        self.device = wp.get_device(device) if device is not None else wp.get_device()
        dev = self.device
        self.keys = wp.zeros(2 * self.capacity, dtype=wp.int32, device=dev)  # radix sort needs 2n
        self.order = wp.zeros(2 * self.capacity, dtype=wp.int32, device=dev)
        self.x_sorted = wp.zeros(self.capacity, dtype=wp.vec3, device=dev)
        self.start = wp.full(self.table_size, -1, dtype=wp.int32, device=dev)
        self.end = wp.full(self.table_size, -1, dtype=wp.int32, device=dev)
        self.info = wp.zeros(self.table_size, dtype=wp.vec4i, device=dev)
        self.count = 0

    def build(self, x: wp.array) -> None:
        """Hash, radix-sort and compact the particles ``x`` (``wp.array`` of vec3)."""
        n = x.shape[0]
        if n > self.capacity:
            raise ValidationError(f"SpatialHash: {n} particles but capacity {self.capacity}")
        dev, inv = self.device, 1.0 / self.cell
        parallel.launch(K.clear_buckets, self.table_size, [self.start, self.end], dev, cost_ns=COST_CLEAR_NS)
        parallel.launch(K.hash_particles, n, [x, inv, self.table_size, self.keys, self.order], dev, COST_HASH_NS)
        wp.utils.radix_sort_pairs(self.keys, self.order, n)
        parallel.launch(
            K.compact_buckets,
            n,
            [self.keys, self.order, x, n, inv, self.start, self.end, self.info, self.x_sorted],
            dev,
            cost_ns=COST_COMPACT_NS,
        )
        self.count = n

    def query(
        self,
        h: float,
        counts: wp.array,
        start: wp.array | None = None,
        out: wp.array | None = None,
        by_cell: bool | None = None,
    ) -> None:
        """Neighbours within ``h`` of every built particle (itself included).

        With ``out`` None: only ``counts[i]``. Else also CSR row i of ``out`` from ``start[i]``
        (``start`` the exclusive scan of the counts). ``by_cell`` (default: on the CPU) answers
        each single-cell bucket's particles together; the result is the same either way.
        """
        if not 0 < h <= self.cell * (1 + 1e-6):
            raise ValidationError(f"SpatialHash.query: radius must be in (0, cell = {self.cell}], got {h}")
        n, dev = self.count, self.device
        fill = out is not None
        dummy = counts[:1]
        parallel.launch(
            K.hash_lists,
            n,
            [
                self.x_sorted,
                self.order,
                self.keys,
                float(h),
                1.0 / self.cell,
                self.table_size,
                self.start,
                self.end,
                self.info,
                start if fill else dummy,
                out if fill else dummy,
                0 if fill else 1,
                int(dev.is_cpu if by_cell is None else bool(by_cell)),
                counts,
            ],
            dev,
            cost_ns=COST_HASH_QUERY_NS,
        )


def grid_query(grid: wp.HashGrid, x: wp.array, h: float, counts, start=None, out=None, device=None) -> None:
    """The same query over a built ``wp.HashGrid`` (cell order, split over CPU threads)."""
    fill = out is not None
    dummy = counts[:1]
    parallel.launch(
        K.grid_lists,
        x.shape[0],
        [grid.id, x, float(h), start if fill else dummy, out if fill else dummy, 0 if fill else 1, counts],
        device,
        cost_ns=COST_GRID_QUERY_NS,
    )


def verlet_lists(grid: wp.HashGrid, x, alive, radius: float, nbr, count, x_ref, per, need, device=None) -> int:
    """The SPH solver's Verlet lists over a built ``wp.HashGrid``, split over CPU threads.

    The same rows as ``kernels.neighbors.build_neighbor_list`` (``nbr``, ``count``,
    ``x_ref``; ``per`` a ``kernels.sph_common.Periodic``), bit-identical for any thread
    count. ``need`` (int32, one per particle) receives each row's full count where it
    exceeds ``nbr.shape[1]``. Returns the largest (0 when every row fitted; the caller
    grows ``nbr`` and rebuilds, as the solver does).
    """
    dev = wp.get_device(device) if device is not None else x.device
    n = x.shape[0]
    if n == 0:
        return 0
    parallel.launch(
        K.verlet_lists, n, [grid.id, x, alive, float(radius), nbr, count, x_ref, need, per], dev, COST_VERLET_NS
    )
    if dev.is_cpu:
        return int(need.numpy()[:n].max())  # a view of host memory
    out = wp.zeros(1, dtype=wp.int32, device=dev)
    wp.launch(K.max_need, n, inputs=[need, out], device=dev)
    return int(out.numpy()[0])


def neighbor_lists(x, h: float, method: str = "hashgrid", device=None):
    """CSR ``(start [N+1], neighbours [E])`` of all j with ``|x_i - x_j| < h`` (i itself included)."""
    dev = wp.get_device(device) if device is not None else wp.get_device()
    if method == "brute":
        xs = (x.numpy() if isinstance(x, wp.array) else np.asarray(x, dtype=np.float32)).astype(np.float64)
        d2 = ((xs[:, None, :] - xs[None, :, :]) ** 2).sum(-1)
        nb = [np.flatnonzero(row < h * h) for row in d2]
        st = np.concatenate([[0], np.cumsum([len(r) for r in nb])])
        return st, np.concatenate(nb) if nb else np.zeros(0, int)
    if method not in ("hashgrid", "spatialhash"):
        raise ValidationError(f"neighbour method: hashgrid, spatialhash or brute, got {method!r}")
    xw = x if isinstance(x, wp.array) else wp.array(np.asarray(x, dtype=np.float32), dtype=wp.vec3, device=dev)
    n = xw.shape[0]
    if n == 0:
        return np.zeros(1, np.int64), np.zeros(0, np.int32)
    counts = wp.zeros(n, dtype=wp.int32, device=dev)
    start = wp.zeros(n, dtype=wp.int32, device=dev)
    if method == "hashgrid":
        dim = max(8, int(round(n ** (1 / 3))))
        grid = wp.HashGrid(dim, dim, dim, device=dev)
        grid.build(xw, h)
        run = lambda out: grid_query(grid, xw, h, counts, start, out, device=dev)  # noqa: E731
    else:
        sh = SpatialHash(n, h, device=dev)
        sh.build(xw)
        run = lambda out: sh.query(h, counts, start, out)  # noqa: E731
    run(None)
    wp.utils.array_scan(counts, start, inclusive=False)
    total = int(start.numpy()[-1] + counts.numpy()[-1])
    out = wp.zeros(max(total, 1), dtype=wp.int32, device=dev)
    run(out)
    return np.concatenate([start.numpy(), [total]]), out.numpy()[:total]
