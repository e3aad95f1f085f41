"""Emission-absorption ray marching of a density grid (Max 1995, "Optical models for
direct volume rendering"): per pixel ``C = sum T_k (1 - exp(-sigma rho_k ds)) c_k``,
``T_{k+1} = T_k exp(-sigma rho_k ds)``, over a white-to-amber colour by temperature,
composited over a background."""

import warp as wp

from ..sim.grid.mac import sample

wp.set_module_options({"enable_backward": False})


@wp.kernel
def raymarch(
    density: wp.array3d(dtype=float),
    temperature: wp.array3d(dtype=float),
    origin: wp.vec3,
    dx: float,
    eye: wp.vec3,
    forward: wp.vec3,
    right: wp.vec3,
    up: wp.vec3,
    tan_half: float,
    sigma: float,
    t_scale: float,
    background: wp.vec3,
    image: wp.array2d(dtype=wp.vec3),
):
    """One thread per pixel ``(row, col)``; ``sigma`` extinction per unit density per m,
    ``t_scale`` the temperature of full amber."""
    r, c = wp.tid()
    h = image.shape[0]
    w = image.shape[1]
    aspect = float(w) / float(h)
    px = (2.0 * (float(c) + 0.5) / float(w) - 1.0) * tan_half * aspect
    py = (1.0 - 2.0 * (float(r) + 0.5) / float(h)) * tan_half
    d = wp.normalize(forward + px * right + py * up)
    n = wp.vec3(float(density.shape[0]), float(density.shape[1]), float(density.shape[2]))
    lo = origin
    hi = origin + n * dx
    t0 = float(0.0)
    t1 = float(1.0e30)
    for a in range(3):
        inv = 1.0 / wp.where(wp.abs(d[a]) > 1.0e-12, d[a], 1.0e-12)
        ta = (lo[a] - eye[a]) * inv
        tb = (hi[a] - eye[a]) * inv
        t0 = wp.max(t0, wp.min(ta, tb))
        t1 = wp.min(t1, wp.max(ta, tb))
    col = wp.vec3(0.0)
    trans = float(1.0)
    if t1 > t0:
        ds = 0.5 * dx
        t = t0 + 0.5 * ds
        while t < t1 and trans > 0.003:
            p = (eye + t * d - origin) / dx - wp.vec3(0.5)
            rho = wp.max(sample(density, p), 0.0)
            if rho > 0.0:
                alpha = 1.0 - wp.exp(-sigma * rho * ds)
                heat = wp.clamp(sample(temperature, p) / t_scale, 0.0, 1.0)
                tint = wp.lerp(wp.vec3(0.92, 0.93, 0.95), wp.vec3(1.0, 0.55, 0.15), heat)
                col += trans * alpha * tint
                trans *= 1.0 - alpha
            t += ds
    image[r, c] = col + trans * background
