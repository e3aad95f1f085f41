"""Marching cubes on a node-centred scalar field (Lorensen & Cline 1987).

Three passes, each thread walking one (i, j) row of the grid along k:

1. count: per node, the crossings on the three edges it owns (+x, +y, +z)
   and, per cell, its triangle count from the case table;
2. vertices (after exclusive scans of the counts): one vertex per crossed
   edge, interpolated linearly, with the normal from the field's gradient
   (central differences, interpolated along the edge); its index is stored
   per owned edge;
3. triangles: each cell looks its 12 edges up in their owners' slots, so
   neighbouring cells share vertices and the mesh comes out indexed and
   welded, not triangle soup.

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


@wp.func
def inside(f: wp.array3d(dtype=float), i: int, j: int, k: int, level: float):
    r = int(0)
    if f[i, j, k] < level:
        r = 1
    return r


@wp.kernel
def mc_count(
    f: wp.array3d(dtype=float),
    level: float,
    tri_range: wp.array(dtype=wp.int32),
    cases: wp.array(dtype=wp.uint8),
    edge_mask: wp.array(dtype=wp.uint8),
    row_vcount: wp.array(dtype=wp.int32),
    row_tcount: wp.array(dtype=wp.int32),
):
    """Per (i, j) row: which owned edges cross (a 3-bit mask per node), and each cell's case.

    The face of cells at height k slides up the row (its top is the next
    cell's bottom), so each node is tested against the level once; the
    cases and masks are kept for the later passes.
    """
    i, j = wp.tid()
    nx = f.shape[0]
    ny = f.shape[1]
    nz = f.shape[2]
    row = i * ny + j
    has_x = i + 1 < nx
    has_y = j + 1 < ny
    nv = int(0)
    nt = int(0)
    # inside bits of this node (b0), +x (b1), +x+y (b2), +y (b3) at height k
    b0 = inside(f, i, j, 0, level)
    b1 = int(0)
    b2 = int(0)
    b3 = int(0)
    if has_x:
        b1 = inside(f, i + 1, j, 0, level)
    if has_y:
        b3 = inside(f, i, j + 1, 0, level)
    if has_x and has_y:
        b2 = inside(f, i + 1, j + 1, 0, level)
    k = int(0)
    k_end = nz
    while k < k_end:
        u0 = int(0)
        u1 = int(0)
        u2 = int(0)
        u3 = int(0)
        if k + 1 < nz:
            u0 = inside(f, i, j, k + 1, level)
            if has_x:
                u1 = inside(f, i + 1, j, k + 1, level)
            if has_y:
                u3 = inside(f, i, j + 1, k + 1, level)
            if has_x and has_y:
                u2 = inside(f, i + 1, j + 1, k + 1, level)
        m = int(0)
        if has_x and b0 != b1:
            m = m | 1
        if has_y and b0 != b3:
            m = m | 2
        if k + 1 < nz and b0 != u0:
            m = m | 4
        edge_mask[row * nz + k] = wp.uint8(m)
        nv += (m & 1) + ((m >> 1) & 1) + ((m >> 2) & 1)
        if has_x and has_y and k + 1 < nz:
            c = b0 | (b1 << 1) | (b2 << 2) | (b3 << 3) | (u0 << 4) | (u1 << 5) | (u2 << 6) | (u3 << 7)
            cases[row * nz + k] = wp.uint8(c)
            nt += (tri_range[c + 1] - tri_range[c]) / 3
        b0 = u0
        b1 = u1
        b2 = u2
        b3 = u3
        k += 1
    row_vcount[row] = nv
    row_tcount[row] = nt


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
    f: wp.array3d(dtype=float),
    level: float,
    origin: wp.vec3,
    h: wp.vec3,
    edge_mask: wp.array(dtype=wp.uint8),
    row_voffset: wp.array(dtype=wp.int32),
    points: wp.array(dtype=wp.vec3),
    normals: wp.array(dtype=wp.vec3),
    edge_vertex_id: wp.array(dtype=wp.int32),
):
    """One vertex per crossed edge; ``edge_vertex_id[3 node + axis]`` records it."""
    i, j = wp.tid()
    ny = f.shape[1]
    nz = f.shape[2]
    inv2h = wp.vec3(0.5 / h[0], 0.5 / h[1], 0.5 / h[2])
    row = i * ny + j
    v = row_voffset[row]
    k = int(0)
    k_end = nz
    while k < k_end:
        node = row * nz + k
        m = int(edge_mask[node])
        if m != 0:
            if (m & 1) != 0:
                p, n = edge_vertex(f, i, j, k, 1, 0, 0, level, origin, h, inv2h)
                points[v] = p
                normals[v] = n
                edge_vertex_id[3 * node + 0] = v
                v += 1
            if (m & 2) != 0:
                p, n = edge_vertex(f, i, j, k, 0, 1, 0, level, origin, h, inv2h)
                points[v] = p
                normals[v] = n
                edge_vertex_id[3 * node + 1] = v
                v += 1
            if (m & 4) != 0:
                p, n = edge_vertex(f, i, j, k, 0, 0, 1, level, origin, h, inv2h)
                points[v] = p
                normals[v] = n
                edge_vertex_id[3 * node + 2] = v
                v += 1
        k += 1


@wp.kernel
def mc_triangles(
    cases: wp.array(dtype=wp.uint8),
    ny: int,
    nz: int,
    tri_range: wp.array(dtype=wp.int32),
    tri_edges: wp.array(dtype=wp.int32),
    edge_owner: wp.array(dtype=wp.vec4i),
    row_toffset: wp.array(dtype=wp.int32),
    edge_vertex_id: wp.array(dtype=wp.int32),
    triangles: wp.array(dtype=wp.vec3i),
):
    """Each cell's triangles, from the case table, through its edges' owner slots."""
    i, j = wp.tid()
    out = row_toffset[i * ny + j]
    k = int(0)
    k_end = nz - 1
    while k < k_end:
        c = int(cases[(i * ny + j) * nz + k])
        t0 = tri_range[c]
        t1 = tri_range[c + 1]
        t = int(t0)
        t_end = t1
        while t < t_end:
            ids = wp.vec3i()
            for s in range(3):
                o = edge_owner[tri_edges[t + s]]
                owner = ((i + o[0]) * ny + (j + o[1])) * nz + (k + o[2])
                ids[s] = edge_vertex_id[3 * owner + o[3]]
            triangles[out] = wp.vec3i(ids[0], ids[2], ids[1])  # counter-clockwise seen from outside
            out += 1
            t += 3
        k += 1
