"""Neighbour search for SPH: ``wp.HashGrid`` or the course's spatial hash table.

Both answer "which particles lie within h of x" through a kernel-side
iteration; :func:`neighbor_lists` returns them as CSR arrays (for tests and
benchmarks). :class:`SpatialHash` is the course's table (primes 73856093,
19349663, 83492791; table size about the particle count) with compact,
cell-sorted storage (Ihmsen et al. 2011): particles are radix-sorted by
bucket, so a bucket's particles are one contiguous run.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels import neighbors as K


class SpatialHash:
    """The course's hash table over particles, rebuilt with :meth:`build`."""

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
        self.start = wp.full(self.table_size, -1, dtype=wp.int32, device=dev)
        self.end = wp.full(self.table_size, -1, dtype=wp.int32, device=dev)

    def build(self, x: wp.array) -> None:
        n = x.shape[0]
        if n > self.capacity:
            raise ValidationError(f"SpatialHash: {n} particles but capacity {self.capacity}")
        dev = self.device
        wp.launch(K.clear_buckets, self.table_size, inputs=[self.start, self.end], device=dev)
        wp.launch(
            K.hash_particles,
            n,
            inputs=[x, 1.0 / self.cell, self.table_size],
            outputs=[self.keys, self.order],
            device=dev,
        )
        wp.utils.radix_sort_pairs(self.keys, self.order, n)
        wp.launch(K.bucket_ranges, n, inputs=[self.keys, n], outputs=[self.start, self.end], device=dev)


def neighbor_lists(x, h: float, method: str = "hashgrid", device=None):
    """CSR ``(start [N+1], neighbours [E])`` of all j with ``|x_i - x_j| < h`` (i itself included)."""
    dev = wp.get_device(device) if device is not None else wp.get_device()
    xw = x if isinstance(x, wp.array) else wp.array(np.asarray(x, dtype=np.float32), dtype=wp.vec3, device=dev)
    n = xw.shape[0]
    counts = wp.zeros(n, dtype=wp.int32, device=dev)
    start = wp.zeros(n, dtype=wp.int32, device=dev)
    if method == "hashgrid":
        dim = max(8, int(round(n ** (1 / 3))))
        grid = wp.HashGrid(dim, dim, dim, device=dev)
        grid.build(xw, h)
        run = lambda out, co: wp.launch(
            K.grid_lists, n, inputs=[grid.id, xw, h, start, out, co], outputs=[counts], device=dev
        )  # noqa: E731
    elif method == "spatialhash":
        sh = SpatialHash(n, h, device=dev)
        sh.build(xw)
        run = lambda out, co: wp.launch(
            K.hash_lists,
            n,
            inputs=[xw, h, 1.0 / h, sh.table_size, sh.order, sh.start, sh.end, start, out, co],
            outputs=[counts],
            device=dev,
        )  # noqa: E731
    elif method == "brute":
        xs = xw.numpy().astype(np.float64)
        d2 = ((xs[:, None, :] - xs[None, :, :]) ** 2).sum(-1)
        nb = [np.flatnonzero(row < h * h) for row in d2]
        st = np.concatenate([[0], np.cumsum([len(r) for r in nb])])
        return st, np.concatenate(nb) if nb else np.zeros(0, int)
    else:
        raise ValidationError(f"neighbour method: hashgrid, spatialhash or brute, got {method!r}")
    dummy = wp.zeros(1, dtype=wp.int32, device=dev)
    run(dummy, 1)
    wp.utils.array_scan(counts, start, inclusive=False)
    total = int(start.numpy()[-1] + counts.numpy()[-1]) if n else 0
    out = wp.zeros(max(total, 1), dtype=wp.int32, device=dev)
    run(out, 0)
    return np.concatenate([start.numpy(), [total]]), out.numpy()[:total]
