"""Neighbour structures for particles: the course's spatial hash and Verlet lists over
``wp.HashGrid``.

The course's hash: cells hashed with the primes 73856093, 19349663, 83492791
into a table of about the particle count, particles sorted by hash so that
each occupied bucket is one contiguous run (Ihmsen et al. 2011, compact
storage). Verlet lists: one grid query within ``h + skin`` reused across steps.

Kernels taking ``first`` are launched through ``warpanim.parallel.launch`` (split
over CPU threads): each writes only its own element's slots. ``build_neighbor_list``
and ``max_displacement`` reduce with ``wp.atomic_max`` into one slot and stay plain
single-threaded launches (Warp's CPU atomics are not atomic across host threads).
"""

import warp as wp

from .common import Periodic, image_shift, min_image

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


# -- the course's spatial hash: every kernel below writes only its own index's slots, so
#    each is launched through warpanim.parallel.launch (split over CPU threads) --------------


@wp.kernel
def hash_particles(
    first: int,
    x: wp.array(dtype=wp.vec3),
    inv_cell: float,
    table_size: int,
    keys: wp.array(dtype=wp.int32),
    values: wp.array(dtype=wp.int32),
):
    """Bucket of each particle's cell (the key radix-sorted next) and its index (the value)."""
    i = wp.tid() + wp.max(first, 0)
    keys[i] = hash_cell(cell_of(x[i], inv_cell), table_size)
    values[i] = i


@wp.kernel
def clear_buckets(first: int, start: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32)):
    k = wp.tid() + wp.max(first, 0)
    start[k] = -1
    end[k] = -1


@wp.kernel
def compact_buckets(
    first: int,
    keys: wp.array(dtype=wp.int32),
    order: wp.array(dtype=wp.int32),
    x: wp.array(dtype=wp.vec3),
    n: int,
    inv_cell: float,
    start: wp.array(dtype=wp.int32),
    end: wp.array(dtype=wp.int32),
    info: wp.array(dtype=wp.vec4i),
    x_sorted: wp.array(dtype=wp.vec3),
):
    """After sorting by key: the compact storage (Ihmsen et al. 2011).

    Sorted entry e copies its particle's position (``x_sorted[e] = x[order[e]]``, so a
    bucket's positions are contiguous). The first entry of each bucket's run (the only
    writer of bucket k) records ``start[k]``/``end[k]`` and ``info[k] = (cell, mixed)``:
    the cell of its first particle and 1 when a hash collision put particles of another
    cell in the same bucket. Empty buckets keep ``start = end = -1`` (``clear_buckets``).
    """
    e = wp.tid() + wp.max(first, 0)
    j = order[e]
    x_sorted[e] = x[j]
    k = keys[e]
    if e == 0 or keys[e - 1] != k:
        start[k] = e
        c0 = cell_of(x[j], inv_cell)
        mixed = int(0)
        f = e + 1
        while f < n:
            if keys[f] != k:
                break
            c = cell_of(x[order[f]], inv_cell)
            if c[0] != c0[0] or c[1] != c0[1] or c[2] != c0[2]:
                mixed = 1
            f += 1
        end[k] = f
        info[k] = wp.vec4i(c0[0], c0[1], c0[2], mixed)


vec27i = wp.types.vector(length=27, dtype=wp.int32)


@wp.func
def walk(
    x_sorted: wp.array(dtype=wp.vec3),
    order: wp.array(dtype=wp.int32),
    q: int,
    q_end: int,
    xi: wp.vec3,
    h2: float,
    out: wp.array(dtype=wp.int32),
    row: int,
    c: int,
    count_only: int,
):
    """Entries ``q .. q_end`` within h of ``xi``: counted (branch-free), or also listed from ``row + c``."""
    n = int(c)
    if count_only != 0:
        while q < q_end:
            n += wp.where(wp.length_sq(xi - x_sorted[q]) < h2, 1, 0)
            q += 1
    else:
        while q < q_end:
            if wp.length_sq(xi - x_sorted[q]) < h2:
                out[row + n] = order[q]
                n += 1
            q += 1
    return n


@wp.func
def walk_cell(
    x_sorted: wp.array(dtype=wp.vec3),
    order: wp.array(dtype=wp.int32),
    q: int,
    q_end: int,
    xi: wp.vec3,
    h2: float,
    cc: wp.vec3i,
    inv_cell: float,
    out: wp.array(dtype=wp.int32),
    row: int,
    c: int,
    count_only: int,
):
    """:func:`walk` over a mixed bucket: only the entries whose cell is ``cc``."""
    n = int(c)
    while q < q_end:
        xq = x_sorted[q]
        cq = cell_of(xq, inv_cell)
        if cq[0] == cc[0] and cq[1] == cc[1] and cq[2] == cc[2]:
            if wp.length_sq(xi - xq) < h2:
                if count_only == 0:
                    out[row + n] = order[q]
                n += 1
        q += 1
    return n


@wp.func
def face_gap(u: float, d: int):
    """Distance (cell units) from a point at fraction ``u`` of its cell to the neighbour cell at offset d."""
    g = float(0.0)
    if d < 0:
        g = u
    elif d > 0:
        g = 1.0 - u
    return g


@wp.kernel
def hash_lists(
    first: int,
    x_sorted: wp.array(dtype=wp.vec3),
    order: wp.array(dtype=wp.int32),
    keys: wp.array(dtype=wp.int32),
    h: float,
    inv_cell: float,
    table_size: int,
    bstart: wp.array(dtype=wp.int32),
    bend: wp.array(dtype=wp.int32),
    info: wp.array(dtype=wp.vec4i),
    start: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.int32),
    count_only: int,
    by_cell: int,
    counts: wp.array(dtype=wp.int32),
):
    """All j within h of x_i from the course's spatial hash (i included), as CSR rows from ``start``.

    Launched over the sorted entries. With ``by_cell`` (the CPU's choice) a bucket
    holding one cell is answered by its first entry for all its particles at once: the
    27 neighbour cells are hashed once per cell; without it (a GPU's: one thread per
    particle keeps every lane busy) each entry answers for itself, with the same
    result. A neighbour bucket holding one other cell is skipped whole (a hash
    collision); only buckets marked mixed test each particle's cell. A neighbour cell
    whose nearest point is surely farther than h from x_i (with a margin above float32
    rounding) is not walked: it holds no neighbour of i. Row i lists the neighbours in
    the order (dx, dy, dz) then sorted entry, as a plain per-particle walk of the 27
    cells would. Writes only ``counts[i]`` and row i of ``out`` for the particles i it
    answers, so chunks of entries run in parallel.
    """
    e = wp.tid() + wp.max(first, 0)
    k = keys[e]
    p0 = int(e)
    p1 = e + 1
    own = info[k]
    if by_cell != 0 and own[3] == 0:
        if e > 0 and keys[e - 1] == k:
            return  # the bucket's first entry answers for it
        p1 = bend[k]
    ci = cell_of(x_sorted[e], inv_cell)
    # the 27 neighbour buckets: [s, e) ranges, and a bit per slot when each entry's cell must be checked
    rs = vec27i()
    re = vec27i()
    check = int(0)
    slot = int(0)
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                cc = wp.vec3i(ci[0] + dx, ci[1] + dy, ci[2] + dz)
                b = hash_cell(cc, table_size)
                s = bstart[b]
                if s >= 0:
                    bi = info[b]
                    if bi[3] != 0:
                        rs[slot] = s
                        re[slot] = bend[b]
                        check = check | (1 << slot)
                    elif bi[0] == cc[0] and bi[1] == cc[1] and bi[2] == cc[2]:
                        rs[slot] = s
                        re[slot] = bend[b]
                slot += 1
    h2 = h * h
    ru = h * inv_cell  # the radius in cell units
    cull2 = ru * ru * 1.00001
    # float32 error of a cell coordinate (cell units): a few ulps of |x / cell|, plus one of 1
    tol = 1.0e-6 * (float(wp.max(wp.max(wp.abs(ci[0]), wp.abs(ci[1])), wp.abs(ci[2]))) + 1.0)
    p = p0
    while p < p1:
        xi = x_sorted[p]
        i = order[p]
        c = int(0)
        row = int(0)
        if count_only == 0:
            row = start[i]
        ux = xi[0] * inv_cell - float(ci[0])
        uy = xi[1] * inv_cell - float(ci[1])
        uz = xi[2] * inv_cell - float(ci[2])
        sl = int(0)
        for dx in range(-1, 2):
            gx = wp.max(face_gap(ux, dx) - tol, 0.0)
            for dy in range(-1, 2):
                gy = wp.max(face_gap(uy, dy) - tol, 0.0)
                for dz in range(-1, 2):
                    gz = wp.max(face_gap(uz, dz) - tol, 0.0)
                    if gx * gx + gy * gy + gz * gz < cull2:
                        if (check & (1 << sl)) == 0:
                            c = walk(x_sorted, order, rs[sl], re[sl], xi, h2, out, row, c, count_only)
                        else:
                            cc = wp.vec3i(ci[0] + dx, ci[1] + dy, ci[2] + dz)
                            c = walk_cell(
                                x_sorted, order, rs[sl], re[sl], xi, h2, cc, inv_cell, out, row, c, count_only
                            )
                    sl += 1
        counts[i] = c
        p += 1


# -- wp.HashGrid -----------------------------------------------------------------


@wp.kernel
def grid_lists(
    first: int,
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    h: float,
    start: wp.array(dtype=wp.int32),
    out: wp.array(dtype=wp.int32),
    count_only: int,
    counts: wp.array(dtype=wp.int32),
):
    """All j within h of x_i from a ``wp.HashGrid`` (i included), as CSR rows from ``start``.

    Thread t answers the grid's t-th point in cell order (``hash_grid_point_id``, as Warp's
    own examples do), so neighbouring threads read neighbouring cells. It writes only
    ``counts[i]`` and row i of ``out``: chunks run in parallel.
    """
    i = wp.hash_grid_point_id(grid, wp.tid() + wp.max(first, 0))
    if i < 0:
        return
    xi = x[i]
    q = wp.hash_grid_query(grid, xi, h)
    j = int(0)
    c = int(0)
    row = int(0)
    if count_only == 0:
        row = start[i]
    while wp.hash_grid_query_next(q, j):
        if wp.length_sq(xi - x[j]) < h * h:
            if count_only == 0:
                out[row + c] = j
            c += 1
    counts[i] = c


# -- SPH Verlet lists (launched by warpanim.sim.sph.fluid; single-threaded: see each kernel) ----


@wp.func
def verlet_row(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    radius: float,
    nbr: wp.array2d(dtype=wp.int32),
    x_ref: wp.array(dtype=wp.vec3),
    per: Periodic,
    i: int,
):
    """Row i of the Verlet list: neighbours within ``radius`` (self excluded) into ``nbr[i]``
    (the first ``nbr.shape[1]``), ``x_ref[i] = x[i]``; returns the full count (may exceed the row).

    In a periodic box the grid is also queried at the images ``x_i +- L`` of particles
    within ``radius`` of a face (up to 8 queries at a corner); ``L > 2 radius`` keeps
    each neighbour's image unique, and the pair kernels use :func:`min_image`.
    """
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
    return c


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
    """Neighbours of i within ``radius`` (h plus a skin), self excluded, at most ``nbr.shape[1]``
    (:func:`verlet_row`); ``overflow[0]`` the largest full count above that.

    Single-threaded (a plain ``wp.launch``): the overflow count is a ``wp.atomic_max`` on
    one shared slot, which Warp's CPU atomics do not make safe across host threads. The
    SPH solver now builds its lists with ``warpanim.sim.sph.neighbors.verlet_lists`` (the same
    rows, split over threads, a per-particle overflow); this kernel is the reference
    the tests compare it with.
    """
    i = wp.hash_grid_point_id(grid, wp.tid())
    if i < 0:
        return
    c = verlet_row(grid, x, alive, radius, nbr, x_ref, per, i)
    cap = nbr.shape[1]
    if c > cap:
        wp.atomic_max(overflow, 0, c)
        c = cap
    count[i] = c


@wp.kernel
def verlet_lists(
    first: int,
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    alive: wp.array(dtype=wp.int32),
    radius: float,
    nbr: wp.array2d(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    x_ref: wp.array(dtype=wp.vec3),
    need: wp.array(dtype=wp.int32),
    per: Periodic,
):
    """:func:`build_neighbor_list`'s rows, each overflow kept per particle (``need[i]``: the full
    count when it exceeds the row, else 0) instead of in one shared slot, so that every
    write is particle i's own and chunks of the grid's points run in parallel."""
    i = wp.hash_grid_point_id(grid, wp.tid() + wp.max(first, 0))
    if i < 0:
        return
    c = verlet_row(grid, x, alive, radius, nbr, x_ref, per, i)
    cap = nbr.shape[1]
    over = int(0)
    if c > cap:
        over = c
        c = cap
    need[i] = over
    count[i] = c


@wp.kernel
def max_need(need: wp.array(dtype=wp.int32), out: wp.array(dtype=wp.int32)):
    """``out[0] = max(need)`` (a plain launch: on the CPU the host reads the array instead)."""
    wp.atomic_max(out, 0, need[wp.tid()])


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
    list was built yet: ``valid[0] == 0``).

    Single-threaded: a ``wp.atomic_max`` reduction into one slot (see ``build_neighbor_list``)."""
    i = wp.tid()
    if valid[0] == 0:
        if i == 0:
            out[0] = 1.0e30
        return
    if alive[i] != 0:
        wp.atomic_max(out, 0, wp.length(min_image(x[i] - x_ref[i], per)))
