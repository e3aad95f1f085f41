"""Broad phase for rigid bodies: bounding spheres, then candidate pairs from a
``wp.HashGrid`` over the centres (CSE169 review, "Pair reduction": bounding
spheres first, then hashing so the cost is not O(N^2)).

Pairs come out in a deterministic order on every device: one query pass writes
each body's pairs into its own slots (in the order its query visits the grid),
then an exclusive scan of the counts and a compaction (no atomics decide an
order). Body ``i``'s pairs are its ground planes
(``b = -1 - plane``) and then its neighbours ``j > i``.

The pairs go out as a :class:`~warpanim.kernels.sim.rigid.arrays.PairList` (what the
narrow phase reads); the per-body inputs ``x, radius, inv_mass`` stay three plain
arrays: Warp's CPU launch gives a contiguous top-level array argument a constant
stride, which an array inside a ``wp.struct`` does not get, and these are read in the
innermost loop (bundled, the O(N^2) reference ran 4% slower and the grid query 1.3%).
"""

import warp as wp

from .arrays import PairList

wp.set_module_options({"enable_backward": False})


@wp.func
def pair_wanted(
    i: int,
    j: int,
    x: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    margin: float,
) -> bool:
    if j <= i:
        return False
    if inv_mass[i] == 0.0 and inv_mass[j] == 0.0:
        return False
    r = radius[i] + radius[j] + margin
    return wp.length_sq(x[i] - x[j]) < r * r


@wp.func
def plane_wanted(p: wp.vec3, r: float, plane: wp.vec4, margin: float) -> bool:
    return p[0] * plane[0] + p[1] * plane[1] + p[2] * plane[2] - plane[3] < r + margin


@wp.kernel
def slot_pairs_grid(
    first: int,
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    max_radius: float,
    margin: float,
    slots: int,
    slot_b: wp.array(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
):
    """One query pass: body i's pairs into its own ``slots`` entries ``slot_b[i * slots + k]``
    (planes first, then neighbours j > i in query order); ``count[i]`` is how many it found
    (more than ``slots`` means the caller grows the slots and runs it again)."""
    i = wp.tid() + wp.max(first, 0)
    c = int(0)
    base = i * slots
    if inv_mass[i] > 0.0:
        for k in range(planes.shape[0]):
            if plane_wanted(x[i], radius[i], planes[k], margin):
                if c < slots:
                    slot_b[base + c] = -1 - k
                c += 1
    q = wp.hash_grid_query(grid, x[i], radius[i] + max_radius + margin)
    j = int(0)
    while wp.hash_grid_query_next(q, j):
        if pair_wanted(i, j, x, radius, inv_mass, margin):
            if c < slots:
                slot_b[base + c] = j
            c += 1
    count[i] = c


@wp.kernel
def slot_stats(count: wp.array(dtype=wp.int32), stats: wp.array(dtype=wp.int32)):
    """One thread: ``stats = (total, largest count)``."""
    t = int(0)
    m = int(0)
    for i in range(count.shape[0]):
        t += count[i]
        m = wp.max(m, count[i])
    stats[0] = t
    stats[1] = m


@wp.kernel
def compact_slots(
    first: int,
    slot_b: wp.array(dtype=wp.int32),
    count: wp.array(dtype=wp.int32),
    offset: wp.array(dtype=wp.int32),
    slots: int,
    pairs: PairList,
):
    i = wp.tid() + wp.max(first, 0)
    o = offset[i]
    for k in range(count[i]):
        pairs.a[o + k] = i
        pairs.b[o + k] = slot_b[i * slots + k]


@wp.kernel
def count_pairs_brute(
    x: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    margin: float,
    count: wp.array(dtype=wp.int32),
):
    """The O(N^2) reference: body i tests every j > i (for tests and the benchmark)."""
    i = wp.tid()
    c = int(0)
    if inv_mass[i] > 0.0:
        for k in range(planes.shape[0]):
            if plane_wanted(x[i], radius[i], planes[k], margin):
                c += 1
    for j in range(i + 1, x.shape[0]):
        if pair_wanted(i, j, x, radius, inv_mass, margin):
            c += 1
    count[i] = c


@wp.kernel
def write_pairs_brute(
    x: wp.array(dtype=wp.vec3),
    radius: wp.array(dtype=float),
    inv_mass: wp.array(dtype=float),
    planes: wp.array(dtype=wp.vec4),
    margin: float,
    offset: wp.array(dtype=wp.int32),
    capacity: int,
    pairs: PairList,
):
    i = wp.tid()
    o = offset[i]
    if inv_mass[i] > 0.0:
        for k in range(planes.shape[0]):
            if plane_wanted(x[i], radius[i], planes[k], margin):
                if o < capacity:
                    pairs.a[o] = i
                    pairs.b[o] = -1 - k
                o += 1
    for j in range(i + 1, x.shape[0]):
        if pair_wanted(i, j, x, radius, inv_mass, margin):
            if o < capacity:
                pairs.a[o] = i
                pairs.b[o] = j
            o += 1


@wp.kernel
def pair_total(count: wp.array(dtype=wp.int32), offset: wp.array(dtype=wp.int32), total: wp.array(dtype=wp.int32)):
    """``total[0] = offset[n-1] + count[n-1]`` (exclusive scan plus the last count)."""
    n = count.shape[0]
    total[0] = offset[n - 1] + count[n - 1]
