"""Sampling a grid fluid's MAC velocity at arbitrary points (particles, cloth, hair),
and the quadratic drag of particles in that moving air."""

import warp as wp

from ..grid.mac import velocity_at

wp.set_module_options({"enable_backward": False})


@wp.kernel
def sample_points(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    points: wp.array(dtype=wp.vec3),
    origin: wp.vec3,
    inv_dx: float,
    dim: int,
    out: wp.array(dtype=wp.vec3),
):
    """``out[i]`` = the grid velocity (m/s) at world point ``points[i]`` (m); clamped outside the grid."""
    i = wp.tid()
    out[i] = velocity_at(u, v, w, (points[i] - origin) * inv_dx, dim)


@wp.kernel
def grid_drag(
    u: wp.array3d(dtype=float),
    v: wp.array3d(dtype=float),
    w: wp.array3d(dtype=float),
    origin: wp.vec3,
    inv_dx: float,
    dim: int,
    x: wp.array(dtype=wp.vec3),
    vel: wp.array(dtype=wp.vec3),
    area: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
    half_rho_cd: float,
    f: wp.array(dtype=wp.vec3),
):
    """``f += -1/2 rho c_d a |r| r`` with ``r = v - v_air(x)``, the air sampled from the grid."""
    i = wp.tid()
    if alive[i] == 0:
        return
    air = velocity_at(u, v, w, (x[i] - origin) * inv_dx, dim)
    r = vel[i] - air
    f[i] = f[i] - half_rho_cd * area[i] * wp.length(r) * r
