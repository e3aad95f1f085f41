"""Particle emission into a fixed ring of slots.

Emission is stateless given the step counter: by step ``s`` (0-based) the
emitter has spawned ``floor(s * rate * dt)`` particles, so step ``s`` spawns
``floor((s+1) r dt) - floor(s r dt)`` of them into slots that follow in ring
order. The oldest slot is reused first, which recycles dead particles and
keeps the capacity fixed.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def emit(
    status: wp.array(dtype=wp.int32),
    first_step: int,
    serial_offset: int,
    per_step: wp.float64,
    slot_start: int,
    slot_count: int,
    center: wp.vec3,
    normal: wp.vec3,
    tangent: wp.vec3,
    bitangent: wp.vec3,
    disk_radius: float,
    speed: float,
    speed_jitter: float,
    cos_spread: float,
    lifetime: float,
    lifetime_jitter: float,
    seed: int,
    x: wp.array(dtype=wp.vec3),
    v: wp.array(dtype=wp.vec3),
    age: wp.array(dtype=float),
    life: wp.array(dtype=float),
    alive: wp.array(dtype=wp.int32),
):
    """Spawn this step's particles at a point (disk_radius = 0) or on a disk.

    Directions are uniform in the cone of half-angle ``acos(cos_spread)``
    about ``normal``; speed and lifetime get uniform relative jitter.
    """
    k = wp.tid()
    s = status[0] - 1 - first_step
    if s < 0:
        return
    n0 = int(wp.floor(wp.float64(s) * per_step))
    n1 = int(wp.floor(wp.float64(s + 1) * per_step))
    if k >= n1 - n0:
        return
    serial = serial_offset + n0 + k
    slot = slot_start + serial % slot_count
    rng = wp.rand_init(seed, serial)
    # uniform point on the disk
    rr = disk_radius * wp.sqrt(wp.randf(rng))
    ang = 6.283185307179586 * wp.randf(rng)
    p = center + rr * (wp.cos(ang) * tangent + wp.sin(ang) * bitangent)
    # uniform direction in the cone
    ct = 1.0 - wp.randf(rng) * (1.0 - cos_spread)
    st = wp.sqrt(wp.max(0.0, 1.0 - ct * ct))
    phi = 6.283185307179586 * wp.randf(rng)
    d = ct * normal + st * (wp.cos(phi) * tangent + wp.sin(phi) * bitangent)
    sp = speed * (1.0 + speed_jitter * (2.0 * wp.randf(rng) - 1.0))
    x[slot] = p
    v[slot] = sp * d
    age[slot] = 0.0
    life[slot] = lifetime * (1.0 + lifetime_jitter * (2.0 * wp.randf(rng) - 1.0))
    alive[slot] = 1
