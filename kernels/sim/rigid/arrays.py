"""The array bundles (``wp.struct``) that the rigid collision, contact and joint kernels share.

One bundle per kind of data, built once on the host (when the
:class:`~warpanim.sim.rigid.contact.ContactSolver` binds, rebuilt only when an
array behind it is replaced: the state's layout changed, a list grew), so a
launch passes a handful of bundles instead of 20 to 43 separate arrays. A
bundle holds array references, not copies: a kernel that writes ``bodies.v[i]``
writes the state's ``body_v``. Which arrays live in the state (and so rewind
with it) is said per bundle.
"""

import warp as wp


@wp.struct
class BodyArrays:
    """Per body: the pose (``x`` m, ``q`` xyzw), the velocities (``v`` m/s, ``w`` rad/s,
    world frame) of the state; from the model the inverse mass (1/kg), the body-frame
    inverse inertia ``inv_I0``, Coulomb ``friction`` and ``restitution``; and ``inv_I``,
    this step's world-frame inverse inertia ``R I0^-1 R^T`` (solver scratch); ``awake``
    (the state's ``body_awake``: 0 while the body sleeps, :mod:`.sleep`).

    The joints' split-impulse pass uses a second bundle whose ``v, w`` are pseudo
    velocities (scratch) and whose other fields are these."""

    x: wp.array(dtype=wp.vec3)
    q: wp.array(dtype=wp.quat)
    v: wp.array(dtype=wp.vec3)
    w: wp.array(dtype=wp.vec3)
    inv_mass: wp.array(dtype=float)
    inv_I0: wp.array(dtype=wp.mat33)
    inv_I: wp.array(dtype=wp.mat33)
    friction: wp.array(dtype=float)
    restitution: wp.array(dtype=float)
    awake: wp.array(dtype=wp.int32)


@wp.struct
class PairList:
    """The broad phase's candidate pairs ``(a[p], b[p])`` (``b < 0``: plane ``-1 - b``)."""

    a: wp.array(dtype=wp.int32)
    b: wp.array(dtype=wp.int32)


@wp.struct
class ContactList:
    """The collider's contacts (index c): bodies ``body_a``, ``body_b`` (``b < 0``: plane
    ``-1 - b``), world ``point`` (m), unit ``normal`` from b to a, separation ``sep`` (m,
    negative = penetration) and ``feature`` (the warm-start key within the pair)."""

    body_a: wp.array(dtype=wp.int32)
    body_b: wp.array(dtype=wp.int32)
    point: wp.array(dtype=wp.vec3)
    normal: wp.array(dtype=wp.vec3)
    sep: wp.array(dtype=float)
    feature: wp.array(dtype=wp.int32)


@wp.struct
class ContactRows:
    """The solver's rows per contact (scratch, rebuilt every step): offsets ``r_a, r_b``
    (m, from the centres of mass), first tangent ``t1``; rows of ``rxa`` are ``r_a x d``
    and rows of ``ia`` are ``I_a^-1 (r_a x d)`` for ``d = n, t1, n x t1`` (``rxb, ib``
    alike for b); effective masses ``mass_n``, ``mass_t``; the normal ``target`` speed
    (m/s), Coulomb ``mu``; the accumulated normal, friction and rolling impulses ``jn``
    (N s), ``jt`` (N s, world) and ``jr`` (N m s, on t1 and n x t1)."""

    r_a: wp.array(dtype=wp.vec3)
    r_b: wp.array(dtype=wp.vec3)
    t1: wp.array(dtype=wp.vec3)
    rxa: wp.array(dtype=wp.mat33)
    rxb: wp.array(dtype=wp.mat33)
    ia: wp.array(dtype=wp.mat33)
    ib: wp.array(dtype=wp.mat33)
    mass_n: wp.array(dtype=float)
    mass_t: wp.array(dtype=wp.vec2)
    target: wp.array(dtype=float)
    mu: wp.array(dtype=float)
    jn: wp.array(dtype=float)
    jt: wp.array(dtype=wp.vec3)
    jr: wp.array(dtype=wp.vec2)


@wp.struct
class WarmStart:
    """Last step's contacts (in the state, so they rewind with it): body b, feature and
    impulses ``jn``, ``jt`` per stored contact, and per body a its run ``[start, end)``."""

    body_b: wp.array(dtype=wp.int32)
    feature: wp.array(dtype=wp.int32)
    jn: wp.array(dtype=float)
    jt: wp.array(dtype=wp.vec3)
    start: wp.array(dtype=wp.int32)
    end: wp.array(dtype=wp.int32)


@wp.struct
class JointArrays:
    """The ball joints' static description (:class:`~warpanim.sim.rigid.joints.BallJoints`):
    ``parent`` (-1: the world), ``child``, anchors in each body's frame (m), joint frames,
    per-axis rotation limits ``lower``, ``upper`` (rad) and Coulomb ``friction`` (N m)."""

    parent: wp.array(dtype=wp.int32)
    child: wp.array(dtype=wp.int32)
    anchor_p: wp.array(dtype=wp.vec3)
    anchor_c: wp.array(dtype=wp.vec3)
    frame_p: wp.array(dtype=wp.quat)
    frame_c: wp.array(dtype=wp.quat)
    lower: wp.array(dtype=wp.vec3)
    upper: wp.array(dtype=wp.vec3)
    friction: wp.array(dtype=float)


@wp.struct
class JointRows:
    """The joints' rows per step: world anchor offsets ``rp, rc`` (m), the point block's
    ``kinv = K^-1`` and Baumgarte ``bias`` (m/s); the limit rows' axes (columns of
    ``axes``), ``lim_target`` (rad/s), ``lim_mass``, ``lim_side`` (0 off, +-1 one-sided,
    2 locked); the friction rows' ``akinv`` and bound ``fmax`` (N m s). Accumulated
    impulses: ``lam`` (point) and ``lam_f`` (friction) live in the state and are warm
    started; ``lam_lim``, ``lam_b`` (biased point rows) are scratch. ``L`` and ``x`` are
    the exact block's Cholesky factor and right-hand side (float64,
    :mod:`~warpanim.kernels.sim.rigid.joint_block`)."""

    rp: wp.array(dtype=wp.vec3)
    rc: wp.array(dtype=wp.vec3)
    kinv: wp.array(dtype=wp.mat33)
    bias: wp.array(dtype=wp.vec3)
    axes: wp.array(dtype=wp.mat33)
    lim_target: wp.array(dtype=wp.vec3)
    lim_mass: wp.array(dtype=wp.vec3)
    lim_side: wp.array(dtype=wp.vec3)
    lam: wp.array(dtype=wp.vec3)
    lam_lim: wp.array(dtype=wp.vec3)
    lam_b: wp.array(dtype=wp.vec3)
    akinv: wp.array(dtype=wp.mat33)
    fmax: wp.array(dtype=float)
    lam_f: wp.array(dtype=wp.vec3)
    L: wp.array2d(dtype=wp.float64)
    x: wp.array(dtype=wp.float64)


@wp.struct
class SolverParams:
    """The ContactSolver's settings for one step: ``dt`` (s); Baumgarte ``beta``, ``slop``
    (m), ``max_bias`` (m/s); ``rest_speed`` (m/s); ``warm`` (warm-start scale); the planes'
    ``plane_friction`` and ``plane_restitution``; ``rolling`` (m); Gauss-Seidel
    ``iterations``, of which the last ``bias_iterations`` drive the joints to their bias
    (0 with split joints); ``position_sweeps`` of the split-impulse pass; ``direct`` (1:
    the joints' point rows as one exact block); ``n_joints``."""

    dt: float
    beta: float
    slop: float
    max_bias: float
    rest_speed: float
    warm: float
    plane_friction: float
    plane_restitution: float
    rolling: float
    iterations: int
    bias_iterations: int
    position_sweeps: int
    direct: int
    n_joints: int
