"""The mutation catalogue of ``scripts/mutate``: plausible one-line bugs, one per entry.

Each entry is ``Mutation(name, file, old, new, description, tests)``: ``old`` must occur
exactly once in ``file`` (repository-relative); ``tests`` are the focused pytest paths (or
node ids) that should catch it. An entry whose ``old`` is no longer in its file is *stale*:
``scripts/mutate`` reports it and leaves it out of the score (update the snippet when the
code moves). Kinds: sign, constant, clamp, off-by-one, operand order, dropped term,
winding, blend curve, comparison.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mutation:
    name: str
    file: str
    old: str
    new: str
    description: str
    tests: tuple[str, ...]


T_CHANNEL = ("tests/anim/test_channel.py", "tests/anim/test_channel_spans.py")
T_BLEND = ("tests/anim/test_player_and_blend.py",)
T_SM = ("tests/anim/test_statemachine.py",)
T_SKEL = ("tests/rig/test_skeleton.py",)
T_SKIN = ("tests/rig/test_skin_dq.py", "tests/rig/test_skin.py")
T_DOFMAP = ("tests/rig/test_dofmap_and_rig.py",)
T_IK = ("tests/ik/test_dls_damping.py", "tests/ik/test_solve.py")
T_TWO_BONE = ("tests/gait/test_two_bone_skewed.py", "tests/gait/test_two_bone.py")
T_GAIT = ("tests/gait/test_footholds.py", "tests/gait/test_walker.py")
T_PLANE = ("tests/sim/particles/test_plane_contact.py", "tests/sim/rigid/test_contacts.py")
T_PARTICLES = ("tests/sim/particles/test_integrators.py",)
T_EMITTER = ("tests/sim/particles/test_emitter.py",)
T_CLOTH = ("tests/sim/cloth/test_aero_reference.py", "tests/sim/cloth/test_cloth.py")
T_CONTACT = ("tests/sim/rigid/test_friction_mixing.py", "tests/sim/rigid/test_contact_solver.py")
T_JOINTS = ("tests/sim/rigid/test_joint_limit_axes.py", "tests/sim/rigid/test_joints.py")
T_BODIES = ("tests/sim/rigid/test_rigid_integration.py", "tests/sim/rigid/test_rigid_kinematics.py")
T_RIGID_FORCES = ("tests/sim/rigid/test_rigid_forces.py",)
T_COLLIDE = ("tests/sim/rigid/test_collide.py",)
T_SPH = ("tests/sim/sph/test_tait.py", "tests/sim/sph/test_sph.py")
T_PCISPH = ("tests/sim/sph/test_sph_boundary.py", "tests/sim/sph/test_sph_options.py")
T_GRID = ("tests/sim/grid/test_grid.py",)
T_VCYCLE = ("tests/sim/grid/test_vcycle.py", "tests/sim/grid/test_grid.py")
T_PRIM = ("tests/sim/geometry/test_primitives.py",)
T_MC = ("tests/sim/geometry/test_marching_cubes.py",)
T_SPH_RIGID = ("tests/sim/coupling/test_sph_rigid_velocity.py", "tests/sim/coupling/test_sph_rigid.py")
T_BODY_COLL = ("tests/sim/coupling/test_body_colliders.py",)
T_CONFIG = ("tests/test_scene_config.py",)
T_IMPLICIT = ("tests/sim/particles/test_implicit_step.py", "tests/sim/particles/test_implicit.py")
T_DFSPH = ("tests/sim/sph/test_sph_boundary.py", "tests/sim/coupling/test_sph_rigid.py")
T_GRID_WIND = ("tests/sim/coupling/test_grid_wind.py",)
T_GRID_FORCES = ("tests/sim/grid/test_buoyancy.py", "tests/sim/grid/test_grid.py")
T_BODY_SPRINGS = ("tests/sim/coupling/test_body_springs.py", "tests/sim/coupling/test_body_colliders.py")

M = Mutation
MUTATIONS: list[Mutation] = [
    # --- animation: channels, blends, state machine
    M("channel-span-cache", "kernels/anim/channel.py",
      "if guess < last and times[start + guess + 1] <= t and", "if guess < last and",
      "comparison dropped: the cached span's successor taken without times[g+1] <= t (reverse playback)",
      T_CHANNEL),
    M("channel-bisect-off-by-one", "kernels/anim/channel.py", "    lo = int(0)\n    hi = last\n",
      "    lo = int(0)\n    hi = last - 1\n", "off-by-one: the binary search never reaches the last span", T_CHANNEL),
    M("lerp-operand-order", "kernels/anim/blend.py",
      "    out[n, d] = a[n, d] + t[n] * diff", "    out[n, d] = b[n, d] + t[n] * diff",
      "operand order: the blend starts from b", T_BLEND),
    M("mask-blend-swapped", "kernels/anim/blend.py",
      "    out[n, d] = m * a[n, d] + (1.0 - m) * b[n, d]", "    out[n, d] = m * b[n, d] + (1.0 - m) * a[n, d]",
      "operand order: a mask of 1 takes b", T_BLEND),
    M("statemachine-blend-curve", "kernels/anim/statemachine.py",
      "        w = u * u * (3.0 - 2.0 * u)", "        w = u",
      "blend curve: a linear cross-fade instead of smoothstep", T_SM),
    # --- rig: FK, skinning, dual quaternions, DOF mapping
    M("fk-rotation-order", "kernels/rig/skeleton.py", "            q = wp.quat_from_axis_angle(skel.dof_axis[d], val) * q\n        else:\n            t = t + val",
      "            q = q * wp.quat_from_axis_angle(skel.dof_axis[d], val)\n        else:\n            t = t + val",
      "operand order: a joint's DOF rotations applied in reverse (Rx Ry Rz instead of Rz Ry Rx)", T_SKEL),
    M("skin-bind-order", "kernels/rig/skin.py", "    m = world[n, j] * bind_inverse[j]",
      "    m = bind_inverse[j] * world[n, j]", "operand order: B^-1 W instead of W B^-1", T_SKIN),
    M("dq-antipodal", "kernels/rig/skin_dq.py", "                    if wp.dot(rk, rp) < 0.0:\n                        w = -w\n",
      "                    if wp.dot(rk, rp) < 0.0:\n                        w = w\n",
      "sign: dual quaternions blended without the antipodal flip", T_SKIN),
    M("dofmap-curve-interp", "kernels/rig/dofmap.py",
      "            y = keys_y[k] + u * (keys_y[k + 1] - keys_y[k])", "            y = keys_y[k] + u * (keys_y[k + 1] + keys_y[k])",
      "sign: the DOF curve's linear interpolation", T_DOFMAP),
    # --- IK
    M("dls-adaptive-max", "kernels/ik/solve.py", "            lam2 = wp.min(lam2, r2)", "            lam2 = wp.max(lam2, r2)",
      "clamp: adaptive damping max(lambda_max, |r|) instead of min", T_IK),
    M("ccd-wrap", "kernels/ik/ccd.py", "    d = d - 2.0 * PI * wp.floor((d + PI) / (2.0 * PI))",
      "    d = d - 2.0 * PI * wp.floor(d / (2.0 * PI))", "constant: angle wrap to [0, 2pi) instead of [-pi, pi)", T_IK),
    M("two-bone-cross-term", "kernels/ik/two_bone.py", "    A = wp.dot(u, v) - p", "    A = wp.dot(u, v) + p",
      "sign: the knee angle's cosine coefficient", T_TWO_BONE),
    # --- gait
    M("foothold-half-stance", "kernels/gait/walker.py",
      "    tau = (1.0 - ph) * period + 0.5 * duty * period", "    tau = (1.0 - ph) * period",
      "dropped term: the swing foothold not advanced by half a stance", T_GAIT),
    M("stance-foothold", "kernels/gait/walker.py", "        tau = 0.5 * duty * period - ph * period",
      "        tau = -ph * period", "dropped term: the stance foot's own foothold", T_GAIT),
    # --- particles
    M("plane-friction-restitution", "kernels/sim/particles/constraints.py",
      "    jn = -(1.0 + e) * vn", "    jn = -vn", "dropped term: friction impulse from -v_n, not -(1+e) v_n", T_PLANE),
    M("plane-static-friction", "kernels/sim/particles/constraints.py",
      "    if vt_len > mu_static * jn:\n        vt_new = vt * wp.max(0.0, 1.0 - mu_dynamic * jn / vt_len)\n    return xo",
      "    if vt_len > mu_dynamic * jn:\n        vt_new = vt * wp.max(0.0, 1.0 - mu_dynamic * jn / vt_len)\n    return xo",
      "constant: the static threshold with the dynamic coefficient", T_PLANE),
    M("spring-damper-sign", "kernels/sim/particles/forces.py",
      "                f1 = ((p[1] * (l - p[0]) - p[2] * v_close) * inv) * d",
      "                f1 = ((p[1] * (l - p[0]) + p[2] * v_close) * inv) * d",
      "sign: a spring damper that pumps energy", T_PARTICLES),
    M("drag-quadratic", "kernels/sim/particles/forces.py",
      "    f[i] = f[i] - (half_rho_cd * area[i] * wp.length(u)) * u", "    f[i] = f[i] - (half_rho_cd * area[i]) * u",
      "dropped term: linear instead of quadratic drag", T_PARTICLES),
    M("nbody-inverse-square", "kernels/sim/particles/forces.py",
      "            acc = acc + (mass[j] / (r2 * wp.sqrt(r2))) * d", "            acc = acc + (mass[j] / r2) * d",
      "constant: gravity falling off as 1/r", T_PARTICLES),
    M("symplectic-to-forward", "kernels/sim/particles/integrators.py",
      "    vn = v[i] + fi * (w * dt)\n    xn = x[i] + vn * dt\n", "    vn = v[i] + fi * (w * dt)\n    xn = x[i] + v[i] * dt\n",
      "operand order: symplectic Euler moves with the old velocity", T_PARTICLES),
    M("emitter-disk-uniform", "kernels/sim/particles/emitter.py", "    rr = disk_radius * wp.sqrt(wp.randf(rng))",
      "    rr = disk_radius * wp.randf(rng)", "dropped term: disk samples bunched at the centre", T_EMITTER),
    # --- cloth
    M("aero-mean-velocity", "kernels/sim/cloth/aero.py", "            rel = (vi + v[j] + v[k]) * (1.0 / 3.0) - w",
      "            rel = vi - w", "dropped term: one vertex's velocity instead of the triangle's mean", T_CLOTH),
    M("aero-half-rho", "kernels/sim/cloth/aero.py",
      "                fa = (-half_rho_cd * 0.5 / 3.0 * wp.dot(rel, c) * wp.sqrt(r2 / cc)) * c",
      "                fa = (-half_rho_cd / 3.0 * wp.dot(rel, c) * wp.sqrt(r2 / cc)) * c",
      "constant: |c| = 2 a0 forgotten (twice the force)", T_CLOTH),
    # --- rigid bodies
    M("friction-mix-max", "kernels/sim/rigid/contact.py", "    m = wp.sqrt(wp.max(m * bodies.friction[a], 0.0))",
      "    m = wp.max(m, bodies.friction[a])", "operand: friction mixed by max instead of sqrt(mu_a mu_b)", T_CONTACT),
    M("restitution-mix-min", "kernels/sim/rigid/contact.py", "    e = wp.max(e, bodies.restitution[a])",
      "    e = wp.min(e, bodies.restitution[a])", "clamp: restitution mixed by min", T_CONTACT),
    M("friction-w-cross-r", "kernels/sim/rigid/contact.py",
      "    vu = wp.dot(dv, u) + wp.dot(wa, RA[1]) - wp.dot(wb, RB[1])", "    vu = wp.dot(dv, u)",
      "dropped term: friction row without w x r", T_CONTACT),
    M("normal-impulse-clamp", "kernels/sim/rigid/contact.py",
      "    j_new = wp.max(j_old + rows.mass_n[c] * (rows.target[c] - vn), 0.0)",
      "    j_new = j_old + rows.mass_n[c] * (rows.target[c] - vn)",
      "clamp: the accumulated normal impulse may pull", T_CONTACT),
    M("joint-limit-axes", "kernels/sim/rigid/contact.py",
      "    Rf = wp.quat_to_matrix(Fp) * wp.transpose(log_jacobian_inv(th))", "    Rf = wp.quat_to_matrix(Fp)",
      "dropped term: limit rows on the plain frame axes", T_JOINTS),
    M("body-momentum-step", "kernels/sim/rigid/bodies.py", "    Ln = L[i] + t[i] * dt", "    Ln = L[i] - t[i] * dt",
      "sign: torque integrated backwards", T_BODIES + T_RIGID_FORCES),
    M("point-velocity", "kernels/sim/rigid/bodies.py", "    return v + wp.cross(w, r)", "    return v + wp.cross(r, w)",
      "operand order: r x w", T_RIGID_FORCES + T_CONTACT),
    M("body-angular-drag", "kernels/sim/rigid/forces.py", "    t[i] = t[i] - angular * w[i]",
      "    t[i] = t[i] + angular * w[i]", "sign: angular drag that spins up", T_RIGID_FORCES),
    M("plane-contact-depth", "kernels/sim/rigid/collide.py", "    d = wp.dot(p, n) - pl[3] - r",
      "    d = wp.dot(p, n) - pl[3] + r", "sign: the sphere radius added to the plane distance", T_COLLIDE),
    # --- SPH
    M("tait-exponent", "kernels/sim/sph/fluid.py",
      "    pi = wp.max(stiffness * (r2 * r2 * r2 * r - 1.0), 0.0)\n    p[i] = pi\n    p_over_rho2[i] = pi / (s * s)\n\n\n@wp.kernel\ndef pressure_viscosity_list",
      "    pi = wp.max(stiffness * (r2 * r2 * r2 - 1.0), 0.0)\n    p[i] = pi\n    p_over_rho2[i] = pi / (s * s)\n\n\n@wp.kernel\ndef pressure_viscosity_list",
      "constant: the Tait exponent 6 instead of 7", T_SPH),
    M("poly6-constant", "kernels/sim/sph/common.py", "    return 315.0 / (64.0 * PI * h2 * h2 * h2 * h2 * h) * d * d * d",
      "    return 315.0 / (64.0 * PI * h2 * h2 * h2 * h2) * d * d * d", "constant: poly6 normalised as h^8", T_SPH),
    M("spiky-gradient-sign", "kernels/sim/sph/common.py",
      "    return (-45.0 / (PI * h * h * h * h * h * h) * q * q / r) * d",
      "    return (45.0 / (PI * h * h * h * h * h * h) * q * q / r) * d", "sign: the spiky gradient", T_SPH),
    M("pcisph-clamp", "kernels/sim/sph/pcisph.py", "    e = wp.max(s - rho0, 0.0)", "    e = s - rho0",
      "clamp: PCISPH pressure from rarefaction too", T_PCISPH),
    # --- grid fluid
    M("maccormack-half", "kernels/sim/grid/advect.py", "    val = fwd[i, j, k] + 0.5 * (src[i, j, k] - back[i, j, k])",
      "    val = fwd[i, j, k] + (src[i, j, k] - back[i, j, k])", "constant: MacCormack's correction doubled", T_GRID),
    M("divergence-sign", "kernels/sim/grid/project.py",
      "    d = u[i + 1, j, k] - u[i, j, k] + v[i, j + 1, k] - v[i, j, k]",
      "    d = u[i + 1, j, k] - u[i, j, k] - v[i, j + 1, k] + v[i, j, k]", "sign: the y term of the divergence", T_GRID),
    M("vcycle-post-smoothing", "warpanim/sim/grid/pcg.py",
      "        wp.launch(M.prolong_add, dim=cells, device=dev, inputs=[xc, nc, fl, n, cur])\n        for _ in range(self.sweeps):",
      "        wp.launch(M.prolong_add, dim=cells, device=dev, inputs=[xc, nc, fl, n, cur])\n        for _ in range(self.sweeps - 1):",
      "off-by-one: the V-cycle's last post-smoothing sweep skipped (M no longer symmetric)", T_VCYCLE),
    # --- geometry and coupling
    M("triangle-edge-tolerance", "kernels/sim/geometry/primitives.py",
      "    return e0 >= -tol and e1 >= -tol and e2 >= -tol", "    return e0 >= -tol and e1 >= -tol",
      "dropped term: the third edge test of point-in-triangle", T_PRIM),
    M("sph-rigid-point-velocity", "kernels/sim/coupling/sph_rigid.py",
      "    vb[offset + k] = body_v[b] + wp.cross(body_w[b], r)", "    vb[offset + k] = body_v[b]",
      "dropped term: boundary particles move without w x r", T_SPH_RIGID),
    M("body-collider-sphere", "kernels/sim/coupling/body_colliders.py", "        d = l - size[0]\n        if l > 1.0e-9:\n            n = p / l\n    elif kind == BOX:",
      "        d = l + size[0]\n        if l > 1.0e-9:\n            n = p / l\n    elif kind == BOX:",
      "sign: sphere collider distance", T_BODY_COLL),
    M("mc-winding", "kernels/sim/geometry/surface.py", "                triangles[out] = wp.vec3i(v0, v2, v1)",
      "                triangles[out] = wp.vec3i(v0, v1, v2)", "winding: marching-cubes triangles facing inwards", T_MC),
    # --- more families: implicit springs, DFSPH, grid forces, coupling forces
    M("implicit-transverse-stiffness", "kernels/sim/particles/implicit.py",
      "            t = wp.max(0.0, 1.0 - p[0] / l)", "            t = wp.max(0.0, 1.0 - l / p[0])",
      "operand order: the transverse stiffness factor 1 - l/l0 instead of 1 - l0/l", T_IMPLICIT),
    M("implicit-damping-block", "kernels/sim/particles/implicit.py",
      "            kb = h * p[2] * ee + h * h * kx", "            kb = h * p[2] * ee + h * kx",
      "constant: h instead of h^2 on the stiffness block", T_IMPLICIT),
    M("dfsph-boundary-gradient", "kernels/sim/sph/dfsph.py", "    g += gbi\n    gb[i] = gbi\n",
      "    gb[i] = gbi\n", "dropped term: the boundary's share of the DFSPH factor", T_DFSPH),
    M("buoyancy-sign", "kernels/sim/grid/forces.py",
      "    fv[i, j, k] = fv[i, j, k] - alpha * rho + beta * (t - t_amb)",
      "    fv[i, j, k] = fv[i, j, k] + alpha * rho + beta * (t - t_amb)", "sign: smoke density lifts", T_GRID_FORCES),
    M("grid-wind-relative", "kernels/sim/coupling/grid_wind.py", "    r = vel[i] - air", "    r = vel[i] + air",
      "sign: drag on the particle velocity plus the air's", T_GRID_WIND),
    M("body-spring-damper", "kernels/sim/coupling/body_springs.py",
      "    rel = vp - point_velocity(vb, wb, r)", "    rel = vp - vb",
      "dropped term: body spring damping without w x r", T_BODY_SPRINGS),
    # --- host validation
    M("config-max-exclusive", "warpanim/scene.py", '    if "max" in meta and value > meta["max"]:',
      '    if "max" in meta and value >= meta["max"]:', "comparison: the max bound exclusive", T_CONFIG),
]  # fmt: skip


def by_name() -> dict[str, Mutation]:
    return {m.name: m for m in MUTATIONS}
