"""Moving solid obstacles rasterised into the grid's solid mask each step."""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def rasterise_sphere(
    solid: wp.array3d(dtype=wp.int32),
    solid_vel: wp.array3d(dtype=wp.vec3),
    centre: wp.array(dtype=wp.vec3),
    radius: float,
    velocity: wp.vec3,
    dx: float,
    dt: float,
):
    """Mark the cells of the sphere at ``centre + velocity dt`` solid (tag 2, so static
    obstacles, tag 1, stay) with ``velocity``; cells it left become fluid again.
    :func:`advance_centre` then moves the stored centre."""
    i, j, k = wp.tid()
    c = centre[0] + velocity * dt
    p = (wp.vec3(float(i), float(j), float(k)) + wp.vec3(0.5)) * dx
    d = p - c
    if solid.shape[2] == 1:
        d = wp.vec3(d[0], d[1], 0.0)
    inside = wp.length(d) <= radius
    if inside:
        if solid[i, j, k] != 1:
            solid[i, j, k] = 2
            solid_vel[i, j, k] = velocity
    elif solid[i, j, k] == 2:
        solid[i, j, k] = 0
        solid_vel[i, j, k] = wp.vec3(0.0)


@wp.kernel
def advance_centre(centre: wp.array(dtype=wp.vec3), velocity: wp.vec3, dt: float):
    centre[0] = centre[0] + velocity * dt
