"""Differentiable aerodynamic triangles, the two-state form :meth:`System.rollout` launches.

One thread per triangle, atomic adds into a zeroed force array, so Warp's automatic
adjoint is exact; the force is that of :func:`warpanim.kernels.sim.cloth.aero.aero_triangles`
(CSE169 review, "Aerodynamic force"). This module alone of the cloth's is built with
``enable_backward``.
"""

import warp as wp

wp.set_module_options({"enable_backward": True})


@wp.kernel
def aero_triangles(
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    tris: wp.array(dtype=wp.vec3i),
    wind: wp.array(dtype=wp.vec3),
    half_rho: float,
    cd: wp.array(dtype=float),
    f: wp.array(dtype=wp.vec3),
):
    """``f = -1/4 rho c_d (v . c) c sqrt(|v|^2 / |c|^2)`` on each vertex of triangle ``(i, j, k)``,
    ``c = (x_j - x_i) x (x_k - x_i)``, ``v`` the mean vertex velocity less ``wind[0]``."""
    t = wp.tid()
    ijk = tris[t]
    i = ijk[0]
    j = ijk[1]
    k = ijk[2]
    xi = x[i]
    c = wp.cross(x[j] - xi, x[k] - xi)
    cc = wp.dot(c, c)
    rel = (v[i] + v[j] + v[k]) * (1.0 / 3.0) - wind[0]
    r2 = wp.dot(rel, rel)
    if cc > 0.0 and r2 > 0.0:
        fa = (-half_rho * cd[0] * 0.5 / 3.0 * wp.dot(rel, c) * wp.sqrt(r2 / cc)) * c
        wp.atomic_add(f, i, fa)
        wp.atomic_add(f, j, fa)
        wp.atomic_add(f, k, fa)
