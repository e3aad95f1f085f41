"""Aerodynamic triangles (CSE169 review, "Cloth")."""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def aero_triangles(
    first: int,
    runs: wp.array(dtype=wp.vec2i),
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    owner: wp.array(dtype=wp.int32),
    start: wp.array(dtype=wp.int32),
    others: wp.array(dtype=wp.vec2i),
    wind: wp.array(dtype=wp.vec3),
    per_triangle_wind: int,
    half_rho_cd: float,
    f: wp.array(dtype=wp.vec3),
):
    """Aerodynamic force on each triangle ``(i, j, k)``, split equally to its vertices.

    ``v = v_surface - v_air`` (``v_surface`` the mean of the vertex velocities),
    ``n`` the unit normal, ``a = a0 (v . n) / |v|`` the exposed cross-section and
    ``f = -1/2 rho |v|^2 c_d a n = -1/2 rho c_d a0 |v| (v . n) n`` (CSE169
    review, "Aerodynamic force"). With ``c = (x_j - x_i) x (x_k - x_i)``
    (``|c| = 2 a0``) that is ``-1/4 rho c_d (v . c) c sqrt(|v|^2 / |c|^2)``:
    one square root and one division.

    Triangles are grouped by vertex i (CSR): thread o takes ``i = owner[o]``
    and triangles ``start[o] .. start[o+1]`` with ``others[t] = (j, k)``;
    ``wind[t]`` is triangle t's air velocity when ``per_triangle_wind``.

    Thread r takes the owners ``runs[r][0] .. runs[r][1]`` in order: one owner on
    CUDA (atomic scatter), a block of one colour on the CPU, so a launch's threads
    never write the same vertex (see ``kernels/forces.py``'s :func:`spring_dampers`).
    """
    # indices read from arrays are wrapped in wp.max(., 0) so the compiler knows they are
    # >= 0 and drops Warp's negative-index wrap on each access (1.35x here, CPU)
    run = runs[wp.tid() + wp.max(first, 0)]
    w0 = wind[0]
    o = wp.max(run[0], 0)
    while o < run[1]:
        i = wp.max(owner[o], 0)
        xi = x[i]
        vi = v[i]
        acc = wp.vec3(0.0)
        t = wp.max(start[o], 0)
        e = start[o + 1]
        w = w0
        while t < e:  # while, not range(): Warp's range iterator is slower on the CPU
            jk = others[t]
            j = wp.max(jk[0], 0)
            k = wp.max(jk[1], 0)
            c = wp.cross(x[j] - xi, x[k] - xi)
            cc = wp.dot(c, c)
            if per_triangle_wind != 0:
                w = wind[t]
            rel = (vi + v[j] + v[k]) * (1.0 / 3.0) - w
            r2 = wp.dot(rel, rel)
            if cc > 0.0 and r2 > 0.0:
                fa = (-half_rho_cd * 0.5 / 3.0 * wp.dot(rel, c) * wp.sqrt(r2 / cc)) * c
                acc += fa
                wp.atomic_add(f, j, fa)
                wp.atomic_add(f, k, fa)
            t += 1
        wp.atomic_add(f, i, acc)
        o += 1
