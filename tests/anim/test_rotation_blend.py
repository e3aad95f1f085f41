"""Quaternion pose blending: slerp, ozz-style weighted and additive layers, state-machine blends.

The reference is float64 numpy written here: each joint's rotation as the
product of its DOFs' axis-angle quaternions (the skeleton's DOF layout, the
last DOF outermost), slerp / normalised weighted sums, and ozz-animation's
``BlendingJob`` rules (``ozz/animation/runtime/blending_job.cc``).
"""

import itertools
import math

import numpy as np
import pytest

import warpanim as wa
from warpanim.anim import BakedClip, BlendLayer, CrossDissolve, blend_poses, lerp, slerp
from warpanim.anim.statemachine import BlendState, StateMachine
from warpanim.errors import ValidationError
from warpanim.rig.skeleton import DOF, Joint, Skeleton

ORDERS = ["".join(p) for p in itertools.permutations("xyz")]


def _skeleton(limits=False):
    joints = [Joint("root", -1, (0, 0, 0), [DOF(n) for n in ("tx", "ty", "tz", "rx", "ry", "rz")])]
    for k, order in enumerate(ORDERS):
        joints.append(Joint(f"j_{order}", k, (0.1, 0.2 + 0.01 * k, -0.05), [DOF("r" + c) for c in order]))
    joints.append(Joint("hinge", len(joints) - 1, (0, 0.3, 0), [DOF("bend", axis=(0, 0.6, 0.8), kind="rotate")]))
    joints.append(Joint("two", len(joints) - 1, (0.2, 0, 0), [DOF("rz"), DOF("rx")]))
    lim = (-1.0, 1.5) if limits else (-math.inf, math.inf)
    joints.append(Joint("limited", len(joints) - 1, (0, 0.1, 0), [DOF(n, 0.0, *lim) for n in ("rx", "ry", "rz")]))
    joints.append(Joint("slide", len(joints) - 1, (0, 0.1, 0), [DOF("tx"), DOF("ry")]))
    return Skeleton(joints, device="cpu")


def _qaxis(axis, angle):
    a = np.asarray(axis, dtype=np.float64)
    h = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.sin(h) * a, np.cos(h)], -1)


def _qmul(a, b):
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - (av * bv).sum(-1, keepdims=True)], -1)


def _joint_quats(sk, pose):
    """``[N, J, 4]`` local rotations of ``pose`` ``[N, D]``, float64, from the DOF layout alone."""
    pose = np.clip(np.atleast_2d(np.asarray(pose, dtype=np.float64)), sk.dof_min, sk.dof_max)
    q = np.zeros((len(pose), sk.num_joints, 4))
    q[..., 3] = 1.0
    for d, dof in enumerate(sk.dofs):
        if dof.kind == "rotate":
            j = sk.dof_joint[d]
            q[:, j] = _qmul(_qaxis(dof.axis, pose[:, d]), q[:, j])
    return q


def _same_rotation(qa, qb):
    """Angle (rad) between rotations ``[..., 4]``."""
    c = np.clip(np.abs((qa * qb).sum(-1)), 0.0, 1.0)
    return 2.0 * np.arccos(c)


def _slerp_ref(qa, qb, t):
    c = (qa * qb).sum(-1, keepdims=True)
    qb = np.where(c < 0, -qb, qb)
    th = np.arccos(np.clip(np.abs(c), 0.0, 1.0))
    s = np.sin(th)
    t = np.asarray(t, dtype=np.float64).reshape(-1, *([1] * (qa.ndim - 1)))
    small = s < 1e-9
    wa_ = np.where(small, 1 - t, np.sin((1 - t) * th) / np.where(small, 1, s))
    wb_ = np.where(small, t, np.sin(t * th) / np.where(small, 1, s))
    q = wa_ * qa + wb_ * qb
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _far_poses(sk, n=300, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(-3.0, 3.0, (n, sk.num_dofs))
    b = rng.uniform(-3.0, 3.0, (n, sk.num_dofs))
    return sk.clamp(a), sk.clamp(b), rng.uniform(0.0, 1.0, n)


def _rot_joints(sk):
    return [j for j in range(sk.num_joints) if sk.joint_names[j] != "two"]


def test_slerp_follows_the_shortest_arc_of_every_euler_order_on_poses_far_apart():
    sk = _skeleton()
    a, b, t = _far_poses(sk)
    out = slerp(sk, a, b, t)
    assert out.shape == a.shape
    want = _slerp_ref(_joint_quats(sk, a), _joint_quats(sk, b), t)
    got = _joint_quats(sk, out)
    err = _same_rotation(got, want)[:, _rot_joints(sk)]
    assert err.max() < 2e-3  # float32 Euler angles near gimbal lock; typically 1e-6
    assert np.median(err) < 1e-5
    # FK of the result agrees with the reference rotations composed down the chain
    local = sk.fk_local(out)
    from warpanim.rotations import quat_to_matrix

    r = quat_to_matrix(want)
    assert np.abs(local[:, 1:8, :3, :3] - r[:, 1:8]).max() < 2e-3


def test_slerp_translations_are_linear_and_ends_are_the_inputs():
    sk = _skeleton()
    a, b, t = _far_poses(sk, 50, seed=1)
    out = slerp(sk, a, b, t)
    tr = [d for d, dof in enumerate(sk.dofs) if dof.kind == "translate"]
    np.testing.assert_allclose(out[:, tr], a[:, tr] + t[:, None] * (b[:, tr] - a[:, tr]), atol=1e-5)
    for end, pose in ((0.0, a), (1.0, b)):
        q = _joint_quats(sk, slerp(sk, a, b, end))
        assert _same_rotation(q, _joint_quats(sk, pose))[:, _rot_joints(sk)].max() < 2e-3


def test_two_euler_triples_of_one_orientation_blend_to_it_not_to_their_average():
    """(0, 0, 0) and (pi, pi, pi) are both the identity for R = Rz Ry Rx; the DOF blend's
    midpoint (pi/2, pi/2, pi/2) is a 90 degree turn away from it (about y); slerp stays put."""
    sk = Skeleton([Joint("ball", -1, (0, 0, 0), [DOF("rx"), DOF("ry"), DOF("rz")])], device="cpu")
    a = np.zeros((1, 3))
    b = np.full((1, 3), math.pi)
    assert _same_rotation(_joint_quats(sk, b), _joint_quats(sk, a)).max() < 1e-12
    import warp as wp

    dof_mid = lerp(wp.array(a, dtype=float), wp.array(b, dtype=float), 0.5).numpy()
    q_mid = slerp(sk, a, b, 0.5)
    identity = _joint_quats(sk, a)
    assert _same_rotation(_joint_quats(sk, dof_mid), identity).max() > 1.5  # the DOF blend is wrong
    assert _same_rotation(_joint_quats(sk, q_mid), identity).max() < 1e-5
    np.testing.assert_allclose(sk.fk(q_mid), sk.fk(a), atol=1e-5)


def test_slerp_results_stay_inside_the_limits_and_near_the_dof_blend():
    sk = _skeleton(limits=True)
    a, b, t = _far_poses(sk, 200, seed=2)
    out = slerp(sk, a, b, t)
    assert np.all(out >= sk.dof_min - 1e-6) and np.all(out <= sk.dof_max + 1e-6)
    # close poses away from gimbal lock (where Euler angles are ill-conditioned): the DOF
    # values follow the DOF blend (no branch or 2 pi jumps)
    a = sk.clamp(np.random.default_rng(3).uniform(-1.2, 1.2, a.shape))
    b2 = sk.clamp(a + 0.05)
    near = slerp(sk, a, b2, t)
    rot = [d for d, dof in enumerate(sk.dofs) if dof.kind == "rotate"]
    dof_blend = a + t[:, None] * (b2 - a)
    assert np.abs(near[:, rot] - dof_blend[:, rot]).max() < 0.02


def test_slerp_accepts_warp_arrays_and_checks_shapes():
    import warp as wp

    sk = _skeleton()
    a, b, t = _far_poses(sk, 4, seed=3)
    res = slerp(sk, wp.array(a, dtype=float), wp.array(b, dtype=float), wp.array(t, dtype=float))
    assert isinstance(res, wp.array)
    np.testing.assert_allclose(res.numpy(), slerp(sk, a, b, t), atol=1e-6)
    with pytest.raises(ValidationError, match="t"):
        slerp(sk, a, b, np.ones(3))
    with pytest.raises(ValidationError, match="b"):
        slerp(sk, a, b[:, :-1], t)
    assert wa.anim.slerp is slerp


# -- ozz BlendingJob --------------------------------------------------------------------


def _ozz_reference(sk, layers, additive=(), rest=None, threshold=0.1):
    """float64 ``BlendingJob``: rotations ``[N, J, 4]`` and translation DOF values ``[N, D]``."""
    rest = sk.pose_dofs() if rest is None else rest
    n = len(layers[0][0]) if layers else len(additive[0][0])
    J = sk.num_joints
    acc = np.zeros((n, J, 4))
    vals = np.zeros((n, sk.num_dofs))
    total = np.zeros((n, J))
    dj = sk.dof_joint
    for pose, w, jw in layers:
        wj = np.maximum(np.broadcast_to(w, (n,))[:, None], 0) * np.maximum(jw, 0)[None]
        q = _joint_quats(sk, pose)
        flip = ((acc * q).sum(-1) < 0) & (total > 0)
        acc += wj[..., None] * np.where(flip[..., None], -q, q)
        vals += wj[:, dj] * pose
        total += wj
    rw = np.maximum(threshold - total, 0)
    qr = np.broadcast_to(_joint_quats(sk, rest[None]), acc.shape)
    flip = ((acc * qr).sum(-1) < 0) & (total > 0)
    acc += rw[..., None] * np.where(flip[..., None], -qr, qr)
    vals += rw[:, dj] * rest
    total += rw
    q = acc / np.linalg.norm(acc, axis=-1, keepdims=True)
    vals /= total[:, dj]
    for pose, ref, w, jw in additive:
        wj = np.broadcast_to(w, (n,))[:, None] * np.maximum(jw, 0)[None]
        qref = _joint_quats(sk, np.broadcast_to(ref, pose.shape))
        delta = _qmul(qref * np.array([-1, -1, -1, 1.0]), _joint_quats(sk, pose))
        neg = wj < 0
        delta = np.where(neg[..., None], delta * np.array([-1, -1, -1, 1.0]), delta)
        wj = np.abs(wj)
        delta = np.where(delta[..., 3:] < 0, -delta, delta)
        part = np.concatenate([delta[..., :3] * wj[..., None], (delta[..., 3:] - 1) * wj[..., None] + 1], -1)
        q = _qmul(q, part / np.linalg.norm(part, axis=-1, keepdims=True))
        vals += np.where(neg, -wj, wj)[:, dj] * (pose - ref)
    return q, vals


def _check_blend(sk, got, want_q, want_vals, tol=2e-3):
    err = _same_rotation(_joint_quats(sk, got), want_q)[:, _rot_joints(sk)]
    assert err.max() < tol
    tr = [d for d, dof in enumerate(sk.dofs) if dof.kind == "translate"]
    np.testing.assert_allclose(got[:, tr], want_vals[:, tr], atol=1e-5)


def test_layer_weights_are_normalised_and_rotations_average_as_quaternions():
    sk = _skeleton()
    a, b, _ = _far_poses(sk, 100, seed=4)
    c = _far_poses(sk, 100, seed=5)[0]
    w = np.linspace(0.0, 2.0, 100)
    got = blend_poses(sk, [BlendLayer(a, 1.0), BlendLayer(b, 3.0), BlendLayer(c, w)])
    ones = np.ones(sk.num_joints)
    _check_blend(sk, got, *_ozz_reference(sk, [(a, 1.0, ones), (b, 3.0, ones), (c, w, ones)]))
    # two layers at 1 : 3 are the normalised sum 0.25 qa + 0.75 qb (an nlerp), scale-free
    two = blend_poses(sk, [BlendLayer(a, 0.5), BlendLayer(b, 1.5)])
    _check_blend(sk, two, *_ozz_reference(sk, [(a, 0.25, ones), (b, 0.75, ones)]))


def test_joint_masks_keep_each_joint_from_its_own_layers():
    sk = _skeleton()
    a, b, _ = _far_poses(sk, 20, seed=6)
    upper = np.zeros(sk.num_joints)
    upper[4:] = 1.0  # b drives joints 4.., a alone the others
    got = blend_poses(sk, [BlendLayer(a, 1.0), BlendLayer(b, 1.0, joint_weights=upper)])
    qa, qb, qg = _joint_quats(sk, a), _joint_quats(sk, b), _joint_quats(sk, got)
    assert _same_rotation(qg[:, :4], qa[:, :4]).max() < 2e-3
    mid = _slerp_ref(qa[:, 4:], qb[:, 4:], np.full(20, 0.5))  # equal weights: the midpoint
    rot = [j - 4 for j in _rot_joints(sk) if j >= 4]
    assert _same_rotation(qg[:, 4:], mid)[:, rot].max() < 2e-3
    ones = np.ones(sk.num_joints)
    _check_blend(sk, got, *_ozz_reference(sk, [(a, 1.0, ones), (b, 1.0, upper)]))


def test_the_rest_pose_fills_in_where_the_weights_sum_below_the_threshold():
    sk = _skeleton()
    a, _, _ = _far_poses(sk, 10, seed=7)
    rest = _far_poses(sk, 1, seed=8)[0][0]
    zero = blend_poses(sk, [BlendLayer(a, 0.0)], rest=rest)
    assert _same_rotation(_joint_quats(sk, zero), _joint_quats(sk, rest[None]))[:, _rot_joints(sk)].max() < 2e-3
    ones = np.ones(sk.num_joints)
    for w in (0.03, 0.1, 0.5):
        got = blend_poses(sk, [BlendLayer(a, w)], rest=rest, threshold=0.1)
        _check_blend(sk, got, *_ozz_reference(sk, [(a, w, ones)], rest=rest, threshold=0.1))
    # a joint no layer covers (mask 0) takes the rest pose even where others are driven
    mask = np.ones(sk.num_joints)
    mask[2] = 0.0
    got = blend_poses(sk, [BlendLayer(a, 1.0, joint_weights=mask)], rest=rest)
    assert _same_rotation(_joint_quats(sk, got)[:, 2], _joint_quats(sk, rest[None])[:, 2]).max() < 2e-3


def test_additive_layers_apply_the_delta_from_their_reference_on_top():
    sk = _skeleton()
    base, layer, _ = _far_poses(sk, 40, seed=9)
    ref = _far_poses(sk, 40, seed=10)[0]
    ones = np.ones(sk.num_joints)
    # on top of the reference itself, a full-weight additive layer gives the layer's pose
    got = blend_poses(sk, [BlendLayer(ref, 1.0)], additive=[BlendLayer(layer, 1.0, reference=ref)])
    assert _same_rotation(_joint_quats(sk, got), _joint_quats(sk, layer))[:, _rot_joints(sk)].max() < 3e-3
    for w in (0.5, -0.7, np.linspace(-1, 1, 40)):
        mask = np.linspace(0.0, 1.0, sk.num_joints)
        got = blend_poses(sk, [BlendLayer(base, 1.0)], additive=[BlendLayer(layer, w, mask, ref)])
        want = _ozz_reference(sk, [(base, 1.0, ones)], additive=[(layer, ref, w, mask)])
        _check_blend(sk, got, *want, tol=3e-3)
    # +w then -w cancels
    got = blend_poses(
        sk,
        [BlendLayer(base, 1.0)],
        additive=[BlendLayer(layer, 0.6, reference=ref), BlendLayer(layer, -0.6, reference=ref)],
    )
    assert _same_rotation(_joint_quats(sk, got), _joint_quats(sk, base))[:, _rot_joints(sk)].max() < 3e-3


def test_blend_poses_checks_its_layers():
    sk = _skeleton()
    a = np.zeros((2, sk.num_dofs))
    with pytest.raises(ValidationError, match="joint_weights"):
        blend_poses(sk, [BlendLayer(a, 1.0, joint_weights=np.ones(3))])
    with pytest.raises(ValidationError, match="pose"):
        blend_poses(sk, [BlendLayer(a, 1.0), BlendLayer(np.zeros((3, sk.num_dofs)))])
    with pytest.raises(ValidationError, match="no layers"):
        blend_poses(sk, [])


# -- state machine and cross-dissolve --------------------------------------------------


def _ball():
    return Skeleton(
        [
            Joint("root", -1, (0, 0, 0), [DOF("ty")]),
            Joint("ball", 0, (0, 1, 0), [DOF("rx"), DOF("ry"), DOF("rz")]),
        ],
        device="cpu",
    )


def test_a_quaternion_blend_state_blends_like_slerp():
    sk = _ball()
    pa, pb = np.array([[0.0, 0.0, 0.0, 0.0]]), np.array([[1.0, math.pi, math.pi, math.pi]])
    ca = BakedClip(np.repeat(pa, 2, 0), 1.0, device="cpu")
    cb = BakedClip(np.repeat(pb, 2, 0), 1.0, device="cpu")
    for rotation, expect_identity in (("quaternion", True), ("dof", False)):
        m = StateMachine()
        m.add_state("mix", BlendState(ca, cb, weight=0.5, rotation=rotation))
        inst = m.instantiate(1, device="cpu", skeleton=sk)
        inst.update(0.0)
        pose = inst.pose().numpy()
        assert abs(pose[0, 0] - 0.5) < 1e-6
        identity = _same_rotation(_joint_quats(sk, pose)[:, 1], np.array([[0, 0, 0, 1.0]])).max() < 1e-5
        assert identity == expect_identity
    with pytest.raises(ValidationError, match="skeleton"):
        m = StateMachine()
        m.add_state("mix", BlendState(ca, cb, rotation="quaternion"))
        m.instantiate(1, device="cpu")
    with pytest.raises(ValidationError, match="rotation"):
        BlendState(ca, cb, rotation="euler")


def test_quaternion_transitions_cross_dissolve_along_the_shortest_arc():
    sk = _ball()
    pa, pb = np.array([[0.0, 0.2, -0.4, 1.0]]), np.array([[1.0, 2.9, 2.8, -2.9]])
    ca = BakedClip(np.repeat(pa, 2, 0), 1.0, device="cpu")
    cb = BakedClip(np.repeat(pb, 2, 0), 1.0, device="cpu")
    m = StateMachine(rotation="quaternion")
    m.add_state("a", ca, start=True).add_state("b", cb)
    m.add_transition("a", "b", "GO", duration=1.0)
    inst = m.instantiate(1, device="cpu", skeleton=sk)
    inst.send("GO")
    inst.update(0.0)
    inst.update(0.5)
    pose = inst.pose().numpy()
    want = _slerp_ref(_joint_quats(sk, pa), _joint_quats(sk, pb), [0.5])  # smoothstep(0.5) = 0.5
    assert _same_rotation(_joint_quats(sk, pose), want).max() < 1e-4
    cd = CrossDissolve(1.0, rotation="quaternion", skeleton=sk)
    got = cd.apply(pa, pb, np.array([0.5]))
    assert _same_rotation(_joint_quats(sk, got), want).max() < 1e-4
    with pytest.raises(ValidationError, match="skeleton"):
        CrossDissolve(1.0, rotation="quaternion")
