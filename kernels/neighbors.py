"""Neighbour structures for particles: the course's spatial hash and Verlet lists over
``wp.HashGrid``.

The course's hash: cells hashed with the primes 73856093, 19349663, 83492791
into a table of about the particle count, particles sorted by hash so that
each occupied bucket is one contiguous run (Ihmsen et al. 2011, compact
storage). Verlet lists: one grid query within ``h + skin`` reused across steps.
"""

import warp as wp

from .sph_common import Periodic, image_shift, min_image

wp.set_module_options({"enable_backward": False})


@wp.func
def cell_of(x: wp.vec3, inv_cell: float):
    return wp.vec3i(int(wp.floor(x[0] * inv_cell)), int(wp.floor(x[1] * inv_cell)), int(wp.floor(x[2] * inv_cell)))


@wp.func
def hash_cell(c: wp.vec3i, table_size: int):
    hv = (c[0] * 73856093) ^ (c[1] * 19349663) ^ (c[2] * 83492791)
    m = hv % table_size
    if m < 0:
        m += table_size
    return m


@wp.kernel
def hash_particles(
    x: wp.array(dtype=wp.vec3),
    inv_cell: float,
    table_size: int,
    keys: wp.array(dtype=wp.int32),
    values: wp.array(dtype=wp.int32),
):
    i = wp.tid()
    keys[i] = hash_cell(cell_of(x[i], inv_cell), table_size)
    values[i] = i


@wp.kernel
def bucket_ranges(
    keys: wp.array(dtype=wp.int32), n: int, start: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32)
):
    """After sorting by key: ``start[k]``/``end[k]`` bracket bucket k's run (empty buckets stay -1)."""
    i = wp.tid()
    k = keys[i]
    if i == 0 or keys[i - 1] != k:
        start[k] = i
    if i == n - 1 or keys[i + 1] != k:
        end[k] = i + 1


@wp.kernel
def clear_buckets(start: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32)):
    k = wp.tid()
    start[k] = -1
    end[k] = -1


@wp.kernel
def build_neighbor_list(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    radius: float,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x_ref: wp.array(dtype=wp.vec3),
    overflow: wp.array(dtype=wp.int32),
    per: Periodic,
):
    """Neighbours of i within ``radius`` (h plus a skin), self excluded, at most ``nbr.shape[1]``.

    In a periodic box the grid is also queried at the images ``x_i +- L`` of particles
    within ``radius`` of a face (up to 8 queries at a corner); ``L > 2 radius`` keeps
    each neighbour's image unique, and the pair kernels use :func:`min_image`.
    """
    tid = wp.tid()
    i = wp.hash_grid_point_id(grid, tid)
    if i < 0:
        return
    xi = x[i]
    x_ref[i] = xi
    c = int(0)
    cap = nbr.shape[1]
    r2max = radius * radius
    na = int(1)
    if per.on != 0:
        na = 3
    a0 = int(0)
    while a0 < na:
        s0 = image_shift(xi, per, radius, a0, 0)
        a1 = int(0)
        while a1 < na:
            s1 = image_shift(xi, per, radius, a1, 1)
            a2 = int(0)
            while a2 < na:
                s2 = image_shift(xi, per, radius, a2, 2)
                if s0 > -1.0e29 and s1 > -1.0e29 and s2 > -1.0e29:
                    xq = xi + wp.vec3(s0, s1, s2)
                    q = wp.hash_grid_query(grid, xq, radius)
                    j = int(0)
                    while wp.hash_grid_query_next(q, j):
                        if j != i and alive[j] != 0:
                            if wp.length_sq(xq - x[j]) < r2max:
                                if c < cap:
                                    nbr[i, c] = j
                                c += 1
                a2 += 1
            a1 += 1
        a0 += 1
    if c > cap:
        wp.atomic_max(overflow, 0, c)
        c = cap
    count[i] = c


@wp.kernel
def max_displacement(
    x: wp.array(dtype=wp.vec3),
    x_ref: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    per: Periodic,
    valid: wp.array(dtype=wp.int32),
    out: wp.array(dtype=float),
):
    """The largest distance a live particle moved since the list was built (1e30 when no
    list was built yet: ``valid[0] == 0``)."""
    i = wp.tid()
    if valid[0] == 0:
        if i == 0:
            out[0] = 1.0e30
        return
    if alive[i] != 0:
        wp.atomic_max(out, 0, wp.length(min_image(x[i] - x_ref[i], per)))


@wp.kernel
def grid_lists(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    h: float,
    start: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.int32),
    count_only: int,
    counts: wp.array(dtype=wp.int32),
):
    """All j within h of x_i from a ``wp.HashGrid`` (i included), as CSR rows from ``start``."""
    i = wp.tid()
    q = wp.hash_grid_query(grid, x[i], h)
    j = int(0)
    c = int(0)
    while wp.hash_grid_query_next(q, j):
        if wp.length_sq(x[i] - x[j]) < h * h:
            if count_only == 0:
                out[start[i] + c] = j
            c += 1
    counts[i] = c


@wp.kernel
def hash_lists(
    x: wp.array(dtype=wp.vec3),
    h: float,
    inv_cell: float,
    table_size: int,
    order: wp.array(dtype=wp.int32),
    bstart: wp.array(dtype=wp.int32),
    bend: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.int32),
    count_only: int,
    counts: wp.array(dtype=wp.int32),
):
    """All j within h of x_i from the course's spatial hash (i included), as CSR rows."""
    i = wp.tid()
    ci = cell_of(x[i], inv_cell)
    c = int(0)
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                b = hash_cell(wp.vec3i(ci[0] + dx, ci[1] + dy, ci[2] + dz), table_size)
                s = bstart[b]
                if s >= 0:
                    e = int(s)
                    e_end = bend[b]
                    while e < e_end:
                        j = order[e]
                        # a bucket can hold other cells too (hash collisions): keep only this cell's
                        cj = cell_of(x[j], inv_cell)
                        if cj[0] == ci[0] + dx and cj[1] == ci[1] + dy and cj[2] == ci[2] + dz:
                            if wp.length_sq(x[i] - x[j]) < h * h:
                                if count_only == 0:
                                    out[start[i] + c] = j
                                c += 1
                        e += 1
    counts[i] = c
