"""Marching cubes on a node-centred scalar field (Lorensen & Cline 1987).

The field is first classified into bits (``mc_classify``: bit k of word
``bits[col W + k / 64]`` set when node (i, j, k) is inside, ``W = ceil(nz / 64)``),
the only pass that reads every value. The other passes work on one (i, j) row of
cells at a time, 64 heights per machine word: the row's four corner columns
give, by XOR and shifts, which of the row's owned edges cross (+x, +y, +z of
each node) and which cells are active (not all corners on one side), and only
the set bits are visited:

1. count: per row, the crossings and the triangles of its active cells (case
   table), laid end to end (vertices, then triangles) for one exclusive scan;
2. vertices: one vertex per crossed edge, interpolated linearly, with the normal
   from the field's gradient (central differences, interpolated along the edge);
   its index is stored in the owner node's edge slot;
3. triangles: each active cell looks its edges up in their owners' slots, so
   neighbouring cells share vertices and the mesh comes out indexed and welded,
   not triangle soup.

Every pass writes only its own column's or row's outputs (and its row's ranges of
the vertex and triangle arrays), so each is split over CPU threads by rows
(``warpanim.parallel.launch``) with bit-identical results for any thread count.
Within a row, vertices come in (k, axis) order and triangles in (k, table) order.

Corner i is inside when its value is below the level (an SDF's convention).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

# edge -> (dx, dy, dz, axis) of the node that owns it
EDGE_OWNER = (
    (0, 0, 0, 0),
    (1, 0, 0, 1),
    (0, 1, 0, 0),
    (0, 0, 0, 1),
    (0, 0, 1, 0),
    (1, 0, 1, 1),
    (0, 1, 1, 0),
    (0, 0, 1, 1),
    (0, 0, 0, 2),
    (1, 0, 0, 2),
    (1, 1, 0, 2),
    (0, 1, 0, 2),
)

ZERO = wp.constant(wp.uint64(0))
ONE = wp.constant(wp.uint64(1))
ALL = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFF))


_LOWEST_BIT = """
#if defined(__CUDA_ARCH__)
    return __ffsll((long long)x) - 1;
#else
    return (int)__builtin_ctzll(x);
#endif
"""


@wp.func_native(_LOWEST_BIT)
def lowest_bit(x: wp.uint64) -> int:
    """Index of the lowest set bit of ``x`` (``x != 0``)."""
    ...


@wp.func
def bit(x: wp.uint64, k: int):
    return int((x >> wp.uint64(k)) & ONE)


@wp.func
def valid_below(lim: int):
    """The word mask of positions ``0 .. lim - 1`` (all for ``lim >= 64``, none for ``lim <= 0``)."""
    m = ALL
    if lim <= 0:
        m = ZERO
    elif lim < 64:
        m = (ONE << wp.uint64(lim)) - ONE
    return m


@wp.func
def up(bits: wp.array(dtype=wp.uint64), col: int, w: int, nw: int):
    """Word w of a column shifted by one height: bit k is node k + 1's."""
    x = bits[col * nw + w] >> ONE
    if w + 1 < nw:
        x = x | (bits[col * nw + w + 1] << wp.uint64(63))
    return x


@wp.kernel
def mc_classify(first: int, f: wp.array(dtype=float), nz: int, level: float, nw: int, bits: wp.array(dtype=wp.uint64)):
    """Per (i, j) column of the flattened field: bit k of its words set when ``f[i, j, k] < level``
    (bits past nz stay 0). Full words take a fixed 64-step loop the compiler unrolls."""
    col = wp.tid() + wp.max(first, 0)
    base = col * nz
    for w in range(nw):
        k0 = base + 64 * w
        n = wp.min(64, nz - 64 * w)
        word = ZERO
        if n == 64:
            for b in range(64):
                word = word | (wp.uint64(wp.where(f[k0 + b] < level, 1, 0)) << wp.uint64(b))
        else:
            for b in range(n):
                word = word | (wp.uint64(wp.where(f[k0 + b] < level, 1, 0)) << wp.uint64(b))
        bits[col * nw + w] = word


@wp.func
def corner_words(bits: wp.array(dtype=wp.uint64), nx: int, ny: int, nw: int, i: int, j: int, w: int):
    """Word w of the row's four corner columns (i, j), (i+1, j), (i+1, j+1), (i, j+1), then the
    same shifted one height up. On the last x (y) row the missing column is the row's own."""
    i1 = wp.min(i + 1, nx - 1)
    j1 = wp.min(j + 1, ny - 1)
    c00 = i * ny + j
    c10 = i1 * ny + j
    c11 = i1 * ny + j1
    c01 = i * ny + j1
    return (
        bits[c00 * nw + w],
        bits[c10 * nw + w],
        bits[c11 * nw + w],
        bits[c01 * nw + w],
        up(bits, c00, w, nw),
        up(bits, c10, w, nw),
        up(bits, c11, w, nw),
        up(bits, c01, w, nw),
    )


@wp.func
def active_cells(
    a: wp.uint64,
    b: wp.uint64,
    c: wp.uint64,
    d: wp.uint64,
    au: wp.uint64,
    bu: wp.uint64,
    cu: wp.uint64,
    du: wp.uint64,
    kmask: wp.uint64,
):
    """Bit k set when cell k's eight corners are not all on one side."""
    return ((a ^ b) | (a ^ c) | (a ^ d) | (a ^ au) | (a ^ bu) | (a ^ cu) | (a ^ du)) & kmask


@wp.func
def cell_case(
    a: wp.uint64,
    b: wp.uint64,
    c: wp.uint64,
    d: wp.uint64,
    au: wp.uint64,
    bu: wp.uint64,
    cu: wp.uint64,
    du: wp.uint64,
    s: int,
):
    """The 8-bit case of the cell at bit s: corner bits in the table's corner order."""
    return (
        bit(a, s)
        | (bit(b, s) << 1)
        | (bit(c, s) << 2)
        | (bit(d, s) << 3)
        | (bit(au, s) << 4)
        | (bit(bu, s) << 5)
        | (bit(cu, s) << 6)
        | (bit(du, s) << 7)
    )


@wp.kernel
def mc_count(
    first: int,
    bits: wp.array(dtype=wp.uint64),
    nx: int,
    ny: int,
    nz: int,
    nw: int,
    case_ntri: wp.array(dtype=wp.int32),
    counts: wp.array(dtype=wp.int32),
):
    """Per (i, j) row: ``counts[row]`` its vertices, ``counts[nx ny + row]`` its triangles."""
    i, j = wp.tid()
    i += wp.max(first, 0)
    row = i * ny + j
    nv = int(0)
    nt = int(0)
    interior = i + 1 < nx and j + 1 < ny
    for w in range(nw):
        a, b, c, d, au, bu, cu, du = corner_words(bits, nx, ny, nw, i, j, w)
        kmask = valid_below(nz - 1 - 64 * w)  # heights with a node above them
        nv += wp.bit_count(a ^ b) + wp.bit_count(a ^ d) + wp.bit_count((a ^ au) & kmask)
        if interior:
            act = active_cells(a, b, c, d, au, bu, cu, du, kmask)
            while act != ZERO:
                s = lowest_bit(act)
                act = act & (act - ONE)
                nt += case_ntri[cell_case(a, b, c, d, au, bu, cu, du, s)]
    counts[row] = nv
    counts[nx * ny + row] = nt


@wp.func
def gradient(f: wp.array3d(dtype=float), i: int, j: int, k: int, inv2h: wp.vec3):
    nx = f.shape[0]
    ny = f.shape[1]
    nz = f.shape[2]
    i0 = wp.max(i - 1, 0)
    i1 = wp.min(i + 1, nx - 1)
    j0 = wp.max(j - 1, 0)
    j1 = wp.min(j + 1, ny - 1)
    k0 = wp.max(k - 1, 0)
    k1 = wp.min(k + 1, nz - 1)
    return wp.vec3(
        (f[i1, j, k] - f[i0, j, k]) * inv2h[0] * 2.0 / float(i1 - i0),
        (f[i, j1, k] - f[i, j0, k]) * inv2h[1] * 2.0 / float(j1 - j0),
        (f[i, j, k1] - f[i, j, k0]) * inv2h[2] * 2.0 / float(k1 - k0),
    )


@wp.func
def edge_vertex(
    f: wp.array3d(dtype=float),
    i: int,
    j: int,
    k: int,
    di: int,
    dj: int,
    dk: int,
    level: float,
    origin: wp.vec3,
    h: wp.vec3,
    inv2h: wp.vec3,
):
    a = f[i, j, k]
    b = f[i + di, j + dj, k + dk]
    t = wp.clamp((level - a) / (b - a), 0.0, 1.0)
    p0 = origin + wp.cw_mul(wp.vec3(float(i), float(j), float(k)), h)
    p1 = origin + wp.cw_mul(wp.vec3(float(i + di), float(j + dj), float(k + dk)), h)
    g = wp.lerp(gradient(f, i, j, k, inv2h), gradient(f, i + di, j + dj, k + dk, inv2h), t)
    gl = wp.length(g)
    if gl > 0.0:
        g = g / gl
    return wp.lerp(p0, p1, t), g


@wp.kernel
def mc_vertices(
    first: int,
    f: wp.array3d(dtype=float),
    level: float,
    origin: wp.vec3,
    h: wp.vec3,
    bits: wp.array(dtype=wp.uint64),
    nw: int,
    offsets: wp.array(dtype=wp.int32),
    points: wp.array(dtype=wp.vec3),
    normals: wp.array(dtype=wp.vec3),
    edge_vertex_id: wp.array(dtype=wp.int32),
):
    """One vertex per crossed edge, its normal the normalised field gradient;
    ``edge_vertex_id[3 node + axis]`` records it. Row ``row``'s vertices start at
    ``offsets[row]`` (the exclusive scan of ``mc_count``'s counts)."""
    i, j = wp.tid()
    i += wp.max(first, 0)
    nx = f.shape[0]
    ny = f.shape[1]
    nz = f.shape[2]
    inv2h = wp.vec3(0.5 / h[0], 0.5 / h[1], 0.5 / h[2])
    row = i * ny + j
    v = offsets[row]
    if offsets[row + 1] == v:
        return  # no crossing in this row
    for w in range(nw):
        a, b, c, d, au, bu, cu, du = corner_words(bits, nx, ny, nw, i, j, w)
        ex = a ^ b  # zero on the last x row (b is a)
        ey = a ^ d
        ez = (a ^ au) & valid_below(nz - 1 - 64 * w)
        m = ex | ey | ez
        while m != ZERO:
            s = lowest_bit(m)
            m = m & (m - ONE)
            k = 64 * w + s
            node = row * nz + k
            if bit(ex, s) != 0:
                p, n = edge_vertex(f, i, j, k, 1, 0, 0, level, origin, h, inv2h)
                points[v] = p
                normals[v] = n
                edge_vertex_id[3 * node + 0] = v
                v += 1
            if bit(ey, s) != 0:
                p, n = edge_vertex(f, i, j, k, 0, 1, 0, level, origin, h, inv2h)
                points[v] = p
                normals[v] = n
                edge_vertex_id[3 * node + 1] = v
                v += 1
            if bit(ez, s) != 0:
                p, n = edge_vertex(f, i, j, k, 0, 0, 1, level, origin, h, inv2h)
                points[v] = p
                normals[v] = n
                edge_vertex_id[3 * node + 2] = v
                v += 1


@wp.kernel
def mc_triangles(
    first: int,
    bits: wp.array(dtype=wp.uint64),
    nx: int,
    ny: int,
    nz: int,
    nw: int,
    tri_range: wp.array(dtype=wp.int32),
    tri_slot: wp.array(dtype=wp.int32),
    offsets: wp.array(dtype=wp.int32),
    edge_vertex_id: wp.array(dtype=wp.int32),
    triangles: wp.array(dtype=wp.vec3i),
):
    """Each active cell's triangles, from the case table, through its edges' owner slots.

    ``tri_slot[t]`` is table edge ``TRI_EDGES[t]``'s slot in ``edge_vertex_id`` relative to
    the cell's own node (``3 ((dx ny + dy) nz + dz) + axis`` of its owner, made on the host
    for this grid). Row ``row``'s triangles start at ``offsets[nx ny + row] - offsets[nx ny]``.
    Launched over the ``(nx - 1, ny - 1)`` rows that have cells.
    """
    i, j = wp.tid()
    i += wp.max(first, 0)
    rows = nx * ny
    row = i * ny + j
    out = offsets[rows + row] - offsets[rows]
    if offsets[rows + row + 1] - offsets[rows] == out:
        return  # no triangle in this row
    for w in range(nw):
        a, b, c, d, au, bu, cu, du = corner_words(bits, nx, ny, nw, i, j, w)
        act = active_cells(a, b, c, d, au, bu, cu, du, valid_below(nz - 1 - 64 * w))
        while act != ZERO:
            s = lowest_bit(act)
            act = act & (act - ONE)
            cs = cell_case(a, b, c, d, au, bu, cu, du, s)
            t = tri_range[cs]
            t_end = tri_range[cs + 1]
            node3 = 3 * (row * nz + 64 * w + s)
            while t < t_end:
                v0 = edge_vertex_id[node3 + tri_slot[t]]
                v1 = edge_vertex_id[node3 + tri_slot[t + 1]]
                v2 = edge_vertex_id[node3 + tri_slot[t + 2]]
                triangles[out] = wp.vec3i(v0, v2, v1)  # counter-clockwise seen from outside
                out += 1
                t += 3
