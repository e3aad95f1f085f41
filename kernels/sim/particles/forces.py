"""Force kernels; each accumulates into ``f`` for live particles.

Equations from the CSE169 review ("Particle systems", "Forces").

Every kernel takes ``first`` (its chunk's first index, ``i = wp.tid() + first``)
so ``warpanim.parallel.launch`` can split it over CPU threads. The per-particle
forces write only their own particle. :func:`spring_dampers` scatters to the
far end of each spring; on the CPU it is launched over two-coloured blocks of
particles (see :func:`warpanim.sim.particles.forces.colour_runs`) so that no two threads
of one launch write the same particle, and the order of the additions does not
depend on the thread count.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def uniform_gravity(
    first: int,
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    g: wp.vec3,
    f: wp.array(dtype=wp.vec3),
):
    """``f += m g`` (N; g in m/s^2)."""
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] != 0:
        f[i] = f[i] + mass[i] * g


@wp.kernel
def aerodynamic_drag(
    first: int,
    v: wp.array(dtype=wp.vec3),
    area: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    wind: wp.array(dtype=wp.vec3),
    half_rho_cd: float,
    f: wp.array(dtype=wp.vec3),
):
    """``f += -1/2 rho |u|^2 c_d a e`` with ``u = v - wind``, ``e = u / |u|``.

    Written as ``-1/2 rho c_d a |u| u`` so a zero relative velocity is exact.
    """
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0:
        return
    u = v[i] - wind[0]
    f[i] = f[i] - (half_rho_cd * area[i] * wp.length(u)) * u


@wp.kernel
def nbody_gravity(
    first: int,
    x: wp.array(dtype=wp.vec3),
    mass: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    G: float,
    eps2: float,
    f: wp.array(dtype=wp.vec3),
):
    """Pairwise Newtonian gravity, ``f_i += sum_j G m_i m_j d / (|d|^2 + eps^2)^(3/2)``.

    ``d = x_j - x_i``; with eps = 0 this is ``G m_i m_j / |d|^2`` along ``e``.
    One thread per body sums over all others (O(N^2)).
    """
    i = wp.tid() + wp.max(first, 0)  # max: the index is >= 0, so no negative-index wrap
    if alive[i] == 0:
        return
    xi = x[i]
    acc = wp.vec3(0.0)
    n = x.shape[0]
    j = int(0)
    while j < n:  # a while loop: Warp's range() iterator costs ~1.7x here on the CPU
        if j != i and alive[j] != 0:
            d = x[j] - xi
            r2 = wp.dot(d, d) + eps2
            acc = acc + (mass[j] / (r2 * wp.sqrt(r2))) * d
        j += 1
    f[i] = f[i] + (G * mass[i]) * acc


@wp.kernel
def spring_dampers(
    first: int,
    runs: wp.array(dtype=wp.vec2i),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    owner: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    other: wp.array(dtype=wp.int32),
    params: wp.array(dtype=wp.vec3),
    f: wp.array(dtype=wp.vec3),
):
    """Spring-dampers between particles 1 and 2 (CSE169 review, "Spring-dampers").

    ``e = (x2 - x1) / l``, ``v_close = (v1 - v2) . e``,
    ``f = -k_s (l0 - l) - k_d v_close``, ``f1 = f e``, ``f2 = -f1``.

    Springs are grouped by one end (CSR): thread o takes particle 1 =
    ``owner[o]`` and its springs ``start[o] .. start[o+1]`` to particles 2 =
    ``other[s]``, with ``params[s] = (l0, k_s, k_d)``. Particle 1's position,
    velocity and force stay in registers, so each spring loads one end and
    scatters to one end (1.3x faster than one thread per spring on the CPU).

    Thread r takes the owners ``runs[r][0] .. runs[r][1]`` in order. On CUDA a run
    is one owner and the scatter is atomic. On the CPU (where Warp's atomics are
    plain read-modify-writes, not atomic across host threads) a run is a block of
    particles, and one launch holds blocks of one colour only, which never write
    the same particle: the launch splits over threads with bit-identical results.
    """
    # every index read from an array is wrapped in wp.max(., 0): the compiler then knows
    # it is >= 0 and drops Warp's negative-index wrap on each access (1.4x here, CPU)
    run = runs[wp.tid() + wp.max(first, 0)]
    o = wp.max(run[0], 0)
    while o < run[1]:
        a = wp.max(owner[o], 0)
        xa = x[a]
        va = v[a]
        acc = wp.vec3(0.0)
        s = wp.max(start[o], 0)
        e = start[o + 1]
        while s < e:  # while, not range(): Warp's range iterator is slower on the CPU
            b = wp.max(other[s], 0)
            d = x[b] - xa
            l = wp.length(d)
            if l > 1.0e-12:
                p = params[s]
                inv = 1.0 / l  # one division: e = d / l, v_close = (v1 - v2) . e
                v_close = wp.dot(va - v[b], d) * inv
                f1 = ((p[1] * (l - p[0]) - p[2] * v_close) * inv) * d
                acc += f1
                wp.atomic_sub(f, b, f1)
            s += 1
        wp.atomic_add(f, a, acc)
        o += 1
