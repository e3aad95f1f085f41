"""Batched numerical IK: one thread per character runs its whole iteration loop.

The course's basic Jacobian technique (CSE169 review, "IK: Basic Jacobian
Technique"): ``while e is far from g: J(e, phi); de = beta (g - e); dphi = J^-1 de;
phi += dphi``, with ``J^-1`` one of

* ``METHOD_TRANSPOSE``: ``dphi = alpha J^T de``, ``alpha = <de, J J^T de> / |J J^T de|^2``
  (Buss 2004, eq. 7);
* ``METHOD_PINV``: ``dphi = J^T (J J^T)^+ de`` with ``J J^T = U S^2 U^T`` from an in-kernel
  Jacobi eigen-decomposition; singular values ``s_i < threshold * s_max`` count as zero
  (the SVD pseudo-inverse: ``J^+ = V S^+ U^T = J^T U S^+2 U^T``);
* ``METHOD_DLS``: ``dphi = J^T (J J^T + lambda^2 I)^-1 de`` (Buss 2004, eq. 11), by an
  in-kernel Cholesky solve; the adaptive option damps by the residual,
  ``lambda = min(lambda_max, |g - e|)`` (the Levenberg-Marquardt choice of Yamashita &
  Fukushima 2001, quadratic near the goal even where J is singular; heavy damping far away);

or ``METHOD_CCD``: sweep the DOFs from the effector to the root, each turned by the
angle ``atan2(sum w a.(u x v), sum w u.v)`` that minimises its goals' weighted squared
error exactly (u, v: effector and goal about the pivot, projected on the axis' plane).

Step control: ``|de|`` per goal at most ``max_step`` (m) and ``max_angle`` (rad); every
rotation DOF's change at most ``max_angle`` per iteration (the whole step is scaled);
values clamp to the limits, and a DOF at a limit whose descent direction ``(J^T de)_k``
points out of range is dropped from the Jacobian. A Jacobian step that raises the
weighted error is halved (up to 12 times; each try counts as an iteration), so the
error never rises: no oscillation at singularities (a stretched chain). Stopping (the course's three rules):
``REACHED`` when every goal is within tolerance, ``STUCK`` when the weighted squared
error has not dropped by ``stuck_tolerance`` (relative) in ``patience`` iterations,
``MAX_ITERATIONS`` otherwise.
"""

import warp as wp

from ..rig.skeleton import DOF_ROTATE, SkeletonModel
from .ccd import ccd_sweep
from .common import IKChain, IKParams, IKScratch, chain_fk, cholesky_solve, dof_frame, goal_rotation_error, jacobi_eigen

wp.set_module_options({"enable_backward": False})

METHOD_TRANSPOSE = 0
METHOD_PINV = 1
METHOD_DLS = 2
METHOD_CCD = 3

REACHED = 0
STUCK = 1
MAX_ITERATIONS = 2

# rows of the per-thread vector scratch
V_RES = 0
V_STEP = 1
V_TMP = 2
V_SOL = 3


@wp.func
def residual(
    chain: IKChain,
    params: IKParams,
    t_pos: wp.array2d(dtype=wp.vec3),
    t_rot: wp.array2d(dtype=wp.quat),
    s: IKScratch,
    n: int,
):
    """Fill ``vec[n, V_RES]`` with the weighted residual and ``vec[n, V_STEP]`` with the
    clamped step ``de``; return (weighted squared error, max position error (m),
    max orientation error (rad))."""
    obj = float(0.0)
    perr = float(0.0)
    rerr = float(0.0)
    for g in range(chain.goal_joint.shape[0]):
        w = s.world[n, chain.goal_joint[g]]
        p = wp.transform_point(w, chain.goal_offset[g])
        q = wp.transform_get_rotation(w)
        s.eff_pos[n, g] = p
        s.eff_rot[n, g] = q
        sw = wp.sqrt(chain.goal_weight[g])
        dp = t_pos[n, g] - p
        if chain.goal_weight[g] > 0.0:
            perr = wp.max(perr, wp.length(dp))
        else:
            dp = wp.vec3(0.0)
        st = params.beta * dp
        ls = wp.length(st)
        if ls > params.max_step:
            st = st * (params.max_step / ls)
        for k in range(3):
            s.vec[n, V_RES, 3 * g + k] = sw * dp[k]
            s.vec[n, V_STEP, 3 * g + k] = sw * st[k]
        obj += chain.goal_weight[g] * wp.dot(dp, dp)
        r0 = chain.goal_rot_row[g]
        if r0 >= 0:
            dr = goal_rotation_error(chain, g, q, p, t_pos[n, g], t_rot[n, g])
            rerr = wp.max(rerr, wp.length(dr))
            swr = wp.sqrt(chain.goal_rot_weight[g])
            sr = params.beta * dr
            lr = wp.length(sr)
            if lr > params.max_angle:
                sr = sr * (params.max_angle / lr)
            for k in range(3):
                s.vec[n, V_RES, r0 + k] = swr * dr[k]
                s.vec[n, V_STEP, r0 + k] = swr * sr[k]
            obj += chain.goal_rot_weight[g] * wp.dot(dr, dr)
    return obj, perr, rerr


@wp.func
def build_jacobian(skel: SkeletonModel, chain: IKChain, dofs: wp.array2d(dtype=float), s: IKScratch, n: int):
    """``jac[n, r, a]``: the weighted Jacobian of every goal row r by active DOF a,
    from the effector positions in ``eff_pos`` and the world transforms in ``world``."""
    for a in range(chain.dofs.shape[0]):
        d = chain.dofs[a]
        axis, pivot = dof_frame(skel, dofs, n, d, chain.dof_joint[a], s.world)
        rot = skel.dof_kind[d] == DOF_ROTATE
        for r in range(chain.rows):
            s.jac[n, r, a] = 0.0
        for g in range(chain.goal_joint.shape[0]):
            if chain.affects[g, a] != 0:
                col = axis
                if rot:
                    col = wp.cross(axis, s.eff_pos[n, g] - pivot)
                sw = wp.sqrt(chain.goal_weight[g])
                for k in range(3):
                    s.jac[n, 3 * g + k, a] = sw * col[k]
                r0 = chain.goal_rot_row[g]
                if r0 >= 0 and rot:
                    swr = wp.sqrt(chain.goal_rot_weight[g])
                    for k in range(3):
                        s.jac[n, r0 + k, a] = swr * axis[k]


@wp.func
def drop_clamped(skel: SkeletonModel, chain: IKChain, dofs: wp.array2d(dtype=float), s: IKScratch, n: int):
    """Zero the Jacobian columns of DOFs at a limit whose descent direction points out;
    leave ``J^T de`` in ``dphi[n]``."""
    m = chain.rows
    for a in range(chain.dofs.shape[0]):
        d = chain.dofs[a]
        gr = float(0.0)
        for r in range(m):
            gr += s.jac[n, r, a] * s.vec[n, V_STEP, r]
        v = dofs[n, d]
        if (v <= skel.dof_min[d] and gr < 0.0) or (v >= skel.dof_max[d] and gr > 0.0):
            for r in range(m):
                s.jac[n, r, a] = 0.0
            gr = 0.0
        s.dphi[n, a] = gr


@wp.func
def dls_or_pinv(chain: IKChain, params: IKParams, s: IKScratch, n: int):
    """``dphi[n] = J^T y`` with ``y`` from ``(J J^T + lambda^2 I) y = de`` or ``(J J^T)^+ de``."""
    A = chain.dofs.shape[0]
    m = chain.rows
    # M = J J^T
    for r in range(m):
        for c in range(r, m):
            acc = float(0.0)
            for a in range(A):
                acc += s.jac[n, r, a] * s.jac[n, c, a]
            s.mat[n, r, c] = acc
            s.mat[n, c, r] = acc
    if params.method == METHOD_DLS:
        lam2 = params.damping * params.damping
        if params.adaptive != 0:
            # lambda = min(lambda_max, |r|): heavy damping far from the goal, none at it
            r2 = float(0.0)
            for r in range(m):
                r2 += s.vec[n, V_RES, r] * s.vec[n, V_RES, r]
            lam2 = wp.min(lam2, r2)
        for r in range(m):
            s.mat[n, r, r] = s.mat[n, r, r] + lam2
        cholesky_solve(s.mat, s.vec, n, m, V_STEP, V_TMP, V_SOL)
    else:
        jacobi_eigen(s.mat, s.evec, n, m)
        smax = float(0.0)
        for i in range(m):
            smax = wp.max(smax, wp.sqrt(wp.max(s.mat[n, i, i], 0.0)))
        cut = params.threshold * smax
        for r in range(m):
            s.vec[n, V_SOL, r] = 0.0
        for i in range(m):
            ev = wp.max(s.mat[n, i, i], 0.0)
            if wp.sqrt(ev) > cut and ev > 1.0e-30:
                proj = float(0.0)
                for r in range(m):
                    proj += s.evec[n, r, i] * s.vec[n, V_STEP, r]
                proj = proj / ev
                for r in range(m):
                    s.vec[n, V_SOL, r] = s.vec[n, V_SOL, r] + proj * s.evec[n, r, i]
    for a in range(A):
        acc = float(0.0)
        for r in range(m):
            acc += s.jac[n, r, a] * s.vec[n, V_SOL, r]
        s.dphi[n, a] = acc


@wp.func
def jacobian_step(
    skel: SkeletonModel, chain: IKChain, params: IKParams, dofs: wp.array2d(dtype=float), s: IKScratch, n: int
):
    """``dphi[n]`` for one Jacobian-method iteration (transpose, pseudo-inverse or DLS)."""
    A = chain.dofs.shape[0]
    m = chain.rows
    build_jacobian(skel, chain, dofs, s, n)
    drop_clamped(skel, chain, dofs, s, n)
    if params.method == METHOD_TRANSPOSE:
        # v = J J^T de = J g; alpha = <de, v> / <v, v>
        num = float(0.0)
        den = float(0.0)
        for r in range(m):
            vr = float(0.0)
            for a in range(A):
                vr += s.jac[n, r, a] * s.dphi[n, a]
            num += s.vec[n, V_STEP, r] * vr
            den += vr * vr
        alpha = float(0.0)
        if den > 1.0e-30:
            alpha = num / den
        for a in range(A):
            s.dphi[n, a] = alpha * s.dphi[n, a]
    else:
        dls_or_pinv(chain, params, s, n)


@wp.func
def apply_step(
    skel: SkeletonModel, chain: IKChain, params: IKParams, dofs: wp.array2d(dtype=float), s: IKScratch, n: int
):
    """``phi += dphi``, scaled so no rotation moves more than ``max_angle`` and no
    translation more than ``max_step``, then clamped to the limits."""
    scale = float(1.0)
    for a in range(chain.dofs.shape[0]):
        d = chain.dofs[a]
        lim = params.max_step
        if skel.dof_kind[d] == DOF_ROTATE:
            lim = params.max_angle
        x = wp.abs(s.dphi[n, a]) * scale
        if x > lim:
            scale = scale * lim / x
    for a in range(chain.dofs.shape[0]):
        d = chain.dofs[a]
        v = dofs[n, d]
        s.prev[n, a] = v
        dofs[n, d] = wp.clamp(v + scale * s.dphi[n, a], skel.dof_min[d], skel.dof_max[d])
        s.dphi[n, a] = dofs[n, d] - v


@wp.func
def halve_step(chain: IKChain, dofs: wp.array2d(dtype=float), s: IKScratch, n: int):
    """Take back half of the last step (it raised the error): ``phi = phi_prev + dphi / 2``."""
    for a in range(chain.dofs.shape[0]):
        h = 0.5 * s.dphi[n, a]
        s.dphi[n, a] = h
        dofs[n, chain.dofs[a]] = s.prev[n, a] + h


@wp.kernel
def ik_solve(
    skel: SkeletonModel,
    chain: IKChain,
    params: IKParams,
    t_pos: wp.array2d(dtype=wp.vec3),
    t_rot: wp.array2d(dtype=wp.quat),
    dofs: wp.array2d(dtype=float),
    s: IKScratch,
    iterations: wp.array(dtype=wp.int32),
    error: wp.array(dtype=float),
    rot_error: wp.array(dtype=float),
    reason: wp.array(dtype=wp.int32),
):
    """Solve instance n in place: ``dofs[n]`` in, the solved DOFs out."""
    n = wp.tid()
    for a in range(chain.dofs.shape[0]):
        d = chain.dofs[a]
        dofs[n, d] = wp.clamp(dofs[n, d], skel.dof_min[d], skel.dof_max[d])
    it = int(0)
    why = int(-1)
    best = float(1.0e30)
    since = int(0)
    last = float(1.0e30)
    halvings = int(0)
    pending = int(-1)
    perr = float(0.0)
    rerr = float(0.0)
    while why < 0:
        chain_fk(skel, chain, dofs, n, s.world)
        obj, pe, re = residual(chain, params, t_pos, t_rot, s, n)
        perr = pe
        rerr = re
        if params.method != METHOD_CCD and obj > last and pending < 0:
            # the linearised step overshot (near a singularity): backtrack, so the error
            # never rises and nothing oscillates; out of tries or time, take the step back
            if halvings < 12 and it < params.max_iterations:
                halve_step(chain, dofs, s, n)
                halvings += 1
                it += 1
            else:
                for a in range(chain.dofs.shape[0]):
                    dofs[n, chain.dofs[a]] = s.prev[n, a]
                pending = STUCK
                if it >= params.max_iterations:
                    pending = MAX_ITERATIONS
        elif pending >= 0:
            why = pending
        else:
            halvings = 0
            last = obj
            if obj < best * (1.0 - params.stuck_tolerance):
                best = obj
                since = 0
            else:
                since += 1
            if perr <= params.tolerance and rerr <= params.angle_tolerance:
                why = REACHED
            elif since >= params.patience:
                why = STUCK
            elif it >= params.max_iterations:
                why = MAX_ITERATIONS
            else:
                if params.method == METHOD_CCD:
                    ccd_sweep(skel, chain, params, dofs, t_pos, t_rot, s, n)
                else:
                    jacobian_step(skel, chain, params, dofs, s, n)
                    apply_step(skel, chain, params, dofs, s, n)
                it += 1
    iterations[n] = it
    error[n] = perr
    rot_error[n] = rerr
    reason[n] = why


@wp.kernel
def ik_jacobian(
    skel: SkeletonModel,
    chain: IKChain,
    dofs: wp.array2d(dtype=float),
    s: IKScratch,
):
    """The weighted goal Jacobian at ``dofs[n]`` into ``s.jac[n]`` (for tests and tools)."""
    n = wp.tid()
    chain_fk(skel, chain, dofs, n, s.world)
    for g in range(chain.goal_joint.shape[0]):
        w = s.world[n, chain.goal_joint[g]]
        s.eff_pos[n, g] = wp.transform_point(w, chain.goal_offset[g])
    build_jacobian(skel, chain, dofs, s, n)
