"""Foot placement for procedural walkers: stance feet planted, swing feet on an arc to the next foothold.

One thread per (walker n, leg l). Leg l is at phase ``phi = frac(Phi_n - offset_nl)``
(touch-down at 0, stance while ``phi < duty``). A swing starts where the foot
lifted, ``p0``, and ends at the foothold ``g``: the leg's rest position
(``home``, body frame) under the body as it will be half way through the next
stance, predicted from the body's forward speed ``v`` and turn rate ``w`` along
a circular arc (``yaw(t) = yaw + w t``). Horizontally
``x(s) = p0 + (g - p0) q(s)`` with the minimum-jerk blend
``q(s) = 10 s^3 - 15 s^4 + 6 s^5``; vertically the same blend of the heights
plus the lift ``h 64 s^3 (1 - s)^3`` (apex ``h`` at ``s = 1/2``, zero velocity at
both ends), kept above the terrain. Swing progress ``s`` advances at the rate of
the swing window and never jumps, so a gait blend that moves the duty factor or
the offsets cannot pop a foot.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

STANCE = wp.constant(0)
SWING = wp.constant(1)

# per-walker parameter columns (see warpanim.gait.walker)
P_POS = 0  # 3: body origin (world, m)
P_QUAT = 3  # 4: world-from-body rotation (x, y, z, w)
P_YAW = 7
P_SPEED = 8  # forward speed (m/s)
P_TURN = 9  # turn rate (rad/s)
P_PHASE = 10  # cycle phase Phi (cycles)
P_DPHASE = 11  # Phi advance over this step (cycles)
P_DUTY = 12
P_PERIOD = 13  # effective cycle period (s)
P_LIFT = 14  # swing apex height (m)
P_COUNT = 15


@wp.func
def terrain_height(heights: wp.array2d(dtype=float), origin: wp.vec2, cell: float, x: float, z: float):
    """Bilinear height (m) of a heightfield ``heights[iz, ix]`` with corner ``origin = (x0, z0)``
    and spacing ``cell``; clamped to the edge outside it."""
    nz = heights.shape[0]
    nx = heights.shape[1]
    fx = wp.clamp((x - origin[0]) / cell, 0.0, float(nx - 1) - 1.0e-4)
    fz = wp.clamp((z - origin[1]) / cell, 0.0, float(nz - 1) - 1.0e-4)
    ix = int(fx)
    iz = int(fz)
    tx = fx - float(ix)
    tz = fz - float(iz)
    h0 = heights[iz, ix] * (1.0 - tx) + heights[iz, ix + 1] * tx
    h1 = heights[iz + 1, ix] * (1.0 - tx) + heights[iz + 1, ix + 1] * tx
    return h0 * (1.0 - tz) + h1 * tz


@wp.func
def arc_offset(v: float, w: float, yaw: float, t: float):
    """Displacement (m) after ``t`` s at forward speed ``v`` and turn rate ``w`` from heading ``yaw``
    (forward is ``(sin yaw, 0, cos yaw)``)."""
    if wp.abs(w) < 1.0e-6:
        return wp.vec3(wp.sin(yaw), 0.0, wp.cos(yaw)) * (v * t)
    y1 = yaw + w * t
    return wp.vec3(wp.cos(yaw) - wp.cos(y1), 0.0, wp.sin(y1) - wp.sin(yaw)) * (v / w)


@wp.func
def min_jerk(s: float):
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@wp.kernel
def place_feet(
    params: wp.array2d(dtype=float),
    offsets: wp.array2d(dtype=float),
    home: wp.array(dtype=wp.vec3),
    hip: wp.array(dtype=wp.vec3),
    pole_dir: wp.array(dtype=wp.vec3),
    foot_radius: float,
    heights: wp.array2d(dtype=float),
    origin: wp.vec2,
    cell: float,
    mode: wp.array2d(dtype=wp.int32),
    progress: wp.array2d(dtype=float),
    liftoff: wp.array2d(dtype=wp.vec3),
    foot: wp.array2d(dtype=wp.vec3),
    foothold: wp.array2d(dtype=wp.vec3),
    ik_target: wp.array2d(dtype=wp.vec3),
    ik_pole: wp.array2d(dtype=wp.vec3),
):
    """Advance leg l of walker n by one step; writes the foot contact point, the next foothold and
    the IK goal (the foot end, ``foot_radius`` above the contact) and pole."""
    n, l = wp.tid()
    pos = wp.vec3(params[n, P_POS], params[n, P_POS + 1], params[n, P_POS + 2])
    q = wp.quat(params[n, P_QUAT], params[n, P_QUAT + 1], params[n, P_QUAT + 2], params[n, P_QUAT + 3])
    yaw = params[n, P_YAW]
    v = params[n, P_SPEED]
    w = params[n, P_TURN]
    duty = params[n, P_DUTY]
    period = params[n, P_PERIOD]
    dphase = params[n, P_DPHASE]
    lift = params[n, P_LIFT]
    ph = params[n, P_PHASE] - offsets[n, l]
    ph = ph - wp.floor(ph)
    in_swing = ph >= duty

    # the next foothold: home under the body half way through the next stance
    tau = (1.0 - ph) * period + 0.5 * duty * period
    if not in_swing:
        tau = 0.5 * duty * period - ph * period  # a stance foot's own (past) foothold
    yaw1 = yaw + w * tau
    c = wp.cos(yaw1)
    s = wp.sin(yaw1)
    hm = home[l]
    g = pos + arc_offset(v, w, yaw, tau) + wp.vec3(c * hm[0] + s * hm[2], 0.0, -s * hm[0] + c * hm[2])
    g = wp.vec3(g[0], terrain_height(heights, origin, cell, g[0], g[2]), g[2])
    foothold[n, l] = g

    m = mode[n, l]
    f = foot[n, l]
    if m == STANCE and in_swing:
        if wp.length(g - f) > 0.005:
            m = SWING
            liftoff[n, l] = f
            progress[n, l] = wp.max((ph - duty) / (1.0 - duty) - dphase / (1.0 - duty), 0.0)
    if m == SWING:
        # at the rate that spans the swing window, pulled a third of the way per step toward the
        # phase's own progress (which a gait blend moves): a drift is caught up without a jump
        sp = progress[n, l] + dphase / (1.0 - duty)
        target_s = float(1.0)
        if in_swing:
            target_s = (ph - duty) / (1.0 - duty)
        sp = wp.max(sp + 0.3 * (target_s - sp), progress[n, l])
        if sp > 1.0 - 1.0e-4:
            sp = 1.0
        progress[n, l] = sp
        p0 = liftoff[n, l]
        b = min_jerk(sp)
        x = p0 + (g - p0) * b
        y = p0[1] + (g[1] - p0[1]) * b
        y = wp.max(y, terrain_height(heights, origin, cell, x[0], x[2]))
        f = wp.vec3(x[0], y + lift * 64.0 * sp * sp * sp * (1.0 - sp) * (1.0 - sp) * (1.0 - sp), x[2])
        if sp >= 1.0:
            m = STANCE
            f = g
    mode[n, l] = m
    foot[n, l] = f
    ik_target[n, l] = f + wp.vec3(0.0, foot_radius, 0.0)
    hp = pos + wp.quat_rotate(q, hip[l])
    ik_pole[n, l] = hp + wp.quat_rotate(q, pole_dir[l])


@wp.kernel
def write_root(root: wp.array2d(dtype=float), dof0: int, dofs: wp.array2d(dtype=float)):
    """Copy the root's 6 DOF values ``[N, 6]`` (tx ty tz rx ry rz) into ``dofs[:, dof0:dof0+6]``."""
    n, k = wp.tid()
    dofs[n, dof0 + k] = root[n, k]
