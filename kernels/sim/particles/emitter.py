"""Particle emission into a fixed ring of slots.

Emission is a function of the state: an emitter's cursor (in the system's
state) holds ``(first_step, serial_offset)`` and the step size it was set
for. By step ``s`` after ``first_step`` the emitter has spawned
``floor(s * rate * dt)`` particles, so step ``s`` spawns
``floor((s+1) r dt) - floor(s r dt)`` of them into slots that follow in ring
order. The oldest slot is reused first, which recycles dead particles and
keeps the capacity fixed. Each spawned particle gets the id
``id_base + serial``: an id for life, never reused.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def rebase_cursor(
    status: wp.array(dtype=wp.int32),
    rate: wp.float64,
    dt: wp.float64,
    cursor: wp.array(dtype=wp.int64),
    cursor_dt: wp.array(dtype=wp.float64),
):
    """When the step size changes, fold the particles emitted so far into the serial offset
    and restart the count at the current step (one thread)."""
    old = cursor_dt[0]
    if old != dt:
        now = wp.int64(status[0])
        if old > wp.float64(0.0):
            cursor[1] = cursor[1] + wp.int64(wp.floor(wp.float64(now - cursor[0]) * rate * old))
        cursor[0] = now
        cursor_dt[0] = dt


@wp.kernel
def emit(
    status: wp.array(dtype=wp.int32),
    cursor: wp.array(dtype=wp.int64),
    id_base: wp.int64,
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
    ids: wp.array(dtype=wp.int64),
):
    """Spawn this step's particles at a point (disk_radius = 0) or on a disk.

    Directions are uniform in the cone of half-angle ``acos(cos_spread)``
    about ``normal``; speed and lifetime get uniform relative jitter.
    """
    k = wp.tid()
    s = wp.int64(status[0] - 1) - cursor[0]
    if s < wp.int64(0):
        return
    n0 = wp.int64(wp.floor(wp.float64(s) * per_step))
    n1 = wp.int64(wp.floor(wp.float64(s + wp.int64(1)) * per_step))
    if wp.int64(k) >= n1 - n0:
        return
    serial = cursor[1] + n0 + wp.int64(k)
    slot = slot_start + int(serial % wp.int64(slot_count))
    rng = wp.rand_init(seed, int(serial % wp.int64(2147483647)))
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
    ids[slot] = id_base + serial
