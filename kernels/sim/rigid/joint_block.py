"""The ball joints' point rows solved as ONE block, exactly, inside each Gauss-Seidel sweep.

Why: on a skeleton the point rows are strongly coupled (a root with many children,
small boxes on long anchor levers: the coupling ``[r_j]x I^-1 [r_k]x`` through a
shared body dwarfs each body's ``1/m``), so per-joint Gauss-Seidel converges very
slowly on the tree's low modes; a warm-started impulse then survives a step's
sweeps almost unchanged and acts as an integral term on the position error, and
joints, Baumgarte bias and warm start together diverge. Solving every joint's
three point rows together (a direct solve of ``A dl = r``) removes that: the
block's result does not depend on the warm start, only the limit rows and the
contacts around it are iterated.

``A = J M^-1 J^T`` (3J x 3J, float64) with blocks, for joints j, k sharing body b
(``s = +1`` where b is the child, ``-1`` where it is the parent)::

    A_jk = sum_b s_jb s_kb (m_b^-1 1 - [r_jb]x I_b^-1 [r_kb]x)

(the course's inverse mass matrix ``K`` generalised to two points, CSE169 review,
"Inverse mass matrix"; Baraff, "Linear-time dynamics using Lagrange multipliers",
SIGGRAPH 1996, for the constraint matrix). It is factored (dense Cholesky,
``O((3J)^3)`` once per step) and solved (``O((3J)^2)``) per sweep, so the block
is meant for one character's joints (tens), not thousands; the host picks it.
"""

import warp as wp

from .arrays import BodyArrays, JointArrays, JointRows
from .bodies import skew

wp.set_module_options({"enable_backward": False})


@wp.func
def pair_block(
    b1: int,
    s1: float,
    r1: wp.vec3,
    b2: int,
    s2: float,
    r2: wp.vec3,
    inv_mass: wp.array(dtype=float),
    inv_I: wp.array(dtype=wp.mat33),
) -> wp.mat33:
    """Velocity change of point ``r1`` on body ``b1`` per unit impulse at ``r2`` on ``b2``,
    signed; zero unless they are the same body (``b < 0``, the world, never couples)."""
    if b1 < 0 or b1 != b2:
        return wp.mat33(0.0)
    M = wp.identity(3, dtype=float) * inv_mass[b1] - skew(r1) * inv_I[b1] * skew(r2)
    return M * (s1 * s2)


@wp.kernel
def factor_joint_block(n_joints: int, joints: JointArrays, rows: JointRows, bodies: BodyArrays):
    """Build ``A`` and overwrite its lower triangle (``rows.L``) with its Cholesky factor (one thread)."""
    n = 3 * n_joints
    parent = joints.parent
    child = joints.child
    j_rp = rows.rp
    j_rc = rows.rc
    inv_mass = bodies.inv_mass
    inv_I = bodies.inv_I
    L = rows.L
    for j in range(n_joints):
        cj = child[j]
        pj = parent[j]
        for k in range(j + 1):
            ck = child[k]
            pk = parent[k]
            B = pair_block(cj, 1.0, j_rc[j], ck, 1.0, j_rc[k], inv_mass, inv_I)
            B = B + pair_block(cj, 1.0, j_rc[j], pk, -1.0, j_rp[k], inv_mass, inv_I)
            B = B + pair_block(pj, -1.0, j_rp[j], ck, 1.0, j_rc[k], inv_mass, inv_I)
            B = B + pair_block(pj, -1.0, j_rp[j], pk, -1.0, j_rp[k], inv_mass, inv_I)
            for a in range(3):
                for b in range(3):
                    L[3 * j + a, 3 * k + b] = wp.float64(B[a, b])
    # Cholesky, lower triangle in place (A is symmetric positive definite for a forest)
    for i in range(n):
        for k in range(i + 1):
            s = L[i, k]
            for m in range(k):
                s = s - L[i, m] * L[k, m]
            if k == i:
                L[i, i] = wp.sqrt(wp.max(s, wp.float64(1.0e-30)))
            else:
                L[i, k] = s / L[k, k]


@wp.func
def solve_joint_block(n_joints: int, use_bias: int, joints: JointArrays, rows: JointRows, bodies: BodyArrays):
    """Residual ``r = target - J v`` of every point row, ``dl = A^-1 r``, then the impulses
    (``+dl`` at the child's anchor, ``-dl`` at the parent's): afterwards every anchor pair's
    relative velocity equals its target (0, or the Baumgarte bias with ``use_bias``); the
    impulse accumulates into ``rows.lam`` (``rows.lam_b`` with ``use_bias``)."""
    n = 3 * n_joints
    parent = joints.parent
    child = joints.child
    j_rp = rows.rp
    j_rc = rows.rc
    j_bias = rows.bias
    L = rows.L
    x = rows.x
    j_lam = rows.lam
    j_lam_b = rows.lam_b
    body_v = bodies.v
    body_w = bodies.w
    inv_mass = bodies.inv_mass
    inv_I = bodies.inv_I
    for j in range(n_joints):
        c = child[j]
        p = parent[j]
        vr = body_v[c] + wp.cross(body_w[c], j_rc[j])
        if p >= 0:
            vr = vr - body_v[p] - wp.cross(body_w[p], j_rp[j])
        r = -vr
        if use_bias != 0:
            r = r + j_bias[j]
        for a in range(3):
            x[3 * j + a] = wp.float64(r[a])
    for i in range(n):  # L y = r
        s = x[i]
        for m in range(i):
            s = s - L[i, m] * x[m]
        x[i] = s / L[i, i]
    for ii in range(n):  # L^T dl = y
        i = n - 1 - ii
        s = x[i]
        for m in range(i + 1, n):
            s = s - L[m, i] * x[m]
        x[i] = s / L[i, i]
    for j in range(n_joints):
        c = child[j]
        p = parent[j]
        dl = wp.vec3(float(x[3 * j]), float(x[3 * j + 1]), float(x[3 * j + 2]))
        if use_bias != 0:
            j_lam_b[j] = j_lam_b[j] + dl
        else:
            j_lam[j] = j_lam[j] + dl
        body_v[c] = body_v[c] + dl * inv_mass[c]
        body_w[c] = body_w[c] + inv_I[c] * wp.cross(j_rc[j], dl)
        if p >= 0:
            body_v[p] = body_v[p] - dl * inv_mass[p]
            body_w[p] = body_w[p] - inv_I[p] * wp.cross(j_rp[j], dl)
