"""Character kernels split over CPU threads: the same bits at 1, 2 and 4 threads.

Each case checks that ``warpanim.parallel.plan_chunks`` really splits the launch
at 2 and 4 threads (so an unsplit launch cannot pass silently), then compares
the outputs bit for bit (``uint32`` views: NaN payloads and zero signs count).
Skinning runs on the course's skins (the hexapod's, written by the tests, and
the wasp's where the course files are present) and on a 100k-vertex synthetic
one; FK on many characters through the generic and the skeleton-specialised
kernels (which must agree bit for bit, and with a float64 reference); channels,
the DOF map and the whole crowd frame (player -> channels -> FK -> skin).
"""

import math

import numpy as np
import pytest
import warp as wp

from warpanim import parallel
from warpanim.anim import Player, blend
from warpanim.io.cse169 import read_anim, read_morph, read_skel, read_skin
from warpanim.rig import DOF, DofMap, Joint, Morph, Rig, Skeleton, Skin, ball_dofs
from warpanim.rig import skeleton as skeleton_mod
from warpanim.rig import skin as skin_mod

from .reference import fk_ball_skeleton, lbs

THREADS = (1, 2, 4)


def _bits(a) -> np.ndarray:
    a = np.ascontiguousarray(a.numpy() if isinstance(a, wp.array) else a)
    return a.view(np.uint32 if a.dtype.itemsize == 4 else np.uint64)


def _same_at_every_count(run):
    """``run()`` returns a tuple of arrays; they must be identical at every thread count."""
    outs = {}
    for t in THREADS:
        with parallel.using_threads(t):
            outs[t] = [_bits(a).copy() for a in run()]
    for t in THREADS[1:]:
        for k, (a, b) in enumerate(zip(outs[1], outs[t])):
            assert a.shape == b.shape
            assert np.array_equal(a, b), f"output {k} differs between 1 and {t} threads"
    return outs[1]


def _splits(dim, cost_ns, min_us=parallel.MIN_CHUNK_US):
    return all(parallel.plan_chunks(dim, cost_ns, t, min_us) > 1 for t in (2, 4))


def _random_pose(skel, rng, n):
    lo = np.where(np.isfinite(skel.dof_min), skel.dof_min, -math.pi)
    hi = np.where(np.isfinite(skel.dof_max), skel.dof_max, math.pi)
    return rng.uniform(lo, hi, (n, skel.num_dofs))


def _skin_blocks(skin, n, normals=True):
    dim = n * ((skin.num_vertices + skin_mod.BLOCK - 1) // skin_mod.BLOCK)
    cost = skin_mod._skin_block_ns(skin.live_width, normals, skin.skinning_method == "dualQuaternion")
    return dim, cost


@pytest.fixture(params=["hexapod", "wasp"])
def course_skin(request):
    """A course .skel/.skin pair: the built-in hexapod's files (every clone) with its two
    morphs, or the course's wasp (skipped where the course files are absent)."""
    if request.param == "hexapod":
        f = request.getfixturevalue("course_format")
        skel = read_skel(f["skel"])
        skin = read_skin(f["skin"], skel)
        for key in ("morph_a", "morph_b"):
            skin.add_morph(read_morph(f[key], skin))
        return skel, skin
    d = request.getfixturevalue("cse169")
    skel = read_skel(d / "wasp.skel")
    skin = read_skin(d / "wasp.skin", skel)
    sel = np.arange(0, skin.num_vertices, 3)
    skin.add_morph(Morph("bulge", skin.num_vertices, sel, np.random.default_rng(5).normal(0, 0.02, (len(sel), 3))))
    return skel, skin


@pytest.mark.parametrize("method", ["classicLinear", "dualQuaternion"])
def test_course_skin_with_blend_shapes_is_bit_identical_at_1_2_4_threads(course_skin, method):
    skel, skin = course_skin
    skin.skinning_method = method
    n = 48
    rng = np.random.default_rng(1)
    world = wp.array(skel.fk(_random_pose(skel, rng, n)), dtype=wp.mat44)
    mw = skin.morph_weight_array(rng.uniform(0, 1, (n, skin.num_morphs)), n)
    assert _splits(*_skin_blocks(skin, n))
    assert (
        parallel.plan_chunks((n, skel.num_joints), skin_mod.MATS_NS, 2, parallel.MIN_CHUNK_US) == 1
    )  # small: one thread

    def run():
        mats = skin.skinning_matrices(world)
        p = wp.empty((n, skin.num_vertices), dtype=wp.vec3)
        q = wp.empty_like(p)
        skin.deform_device(mats, mw, p, q)
        only = wp.empty_like(p)
        skin.deform_device(mats, mw, only)  # the points-only kernel
        return p, q, only

    p, q, only = _same_at_every_count(run)
    assert np.array_equal(p, only)
    assert np.isfinite(p.view(np.float32)).all() and np.isfinite(q.view(np.float32)).all()


@pytest.fixture(scope="module")
def synthetic_100k():
    """100k vertices x 4 influences x 64 joints (the skin_100k benchmark's data), one pose."""
    rng = np.random.default_rng(0)
    J, V, K = 64, 100_000, 4
    joints = [
        Joint(f"j{i}", -1 if i == 0 else int(rng.integers(0, i)), tuple(rng.uniform(-0.3, 0.3, 3)), ball_dofs())
        for i in range(J)
    ]
    skel = Skeleton(joints, device="cpu")
    pts = rng.uniform(-1, 1, (V, 3))
    idx = np.argsort(rng.random((V, J)), axis=1)[:, :K]
    w = rng.uniform(0.1, 1, (V, K))
    w /= w.sum(1, keepdims=True)
    bind = skel.fk(np.zeros(skel.num_dofs))[0].astype(np.float64)
    skin = Skin(skel, pts, (idx, w), rng.integers(0, V, (V // 2, 3)), bind)
    return skel, skin, rng.uniform(-1, 1, (1, skel.num_dofs))


@pytest.mark.parametrize("method", ["classicLinear", "dualQuaternion"])
def test_100k_vertex_skin_is_bit_identical_at_1_2_4_threads_and_matches_float64(synthetic_100k, method):
    skel, skin, pose = synthetic_100k
    skin.skinning_method = method
    assert skin.live_width == 4
    assert _splits(*_skin_blocks(skin, 1))
    world = skel.fk_device(skel.as_dof_array(pose))
    mw = skin.morph_weight_array(None, 1)

    def run():
        p = wp.empty((1, skin.num_vertices), dtype=wp.vec3)
        q = wp.empty_like(p)
        skin.deform_device(skin.skinning_matrices(world), mw, p, q)
        return p, q

    p, _ = _same_at_every_count(run)
    if method == "classicLinear":
        ref, _ = lbs(skin.rest_points, skin.rest_normals, skin.joint_indices, skin.joint_weights,
                     world.numpy()[0].astype(np.float64), skin.bind_matrices)  # fmt: skip
        assert np.abs(p.view(np.float32).reshape(-1, 3) - ref).max() < 2e-5


def test_fk_of_many_course_characters_is_bit_identical_at_1_2_4_threads(course_skin):
    skel, _ = course_skin
    n = 400
    assert not skel.use_fixed_kernel(n)  # the generic kernel
    assert _splits(n, skeleton_mod.FK_JOINT_NS * skel.num_joints)
    d = skel.as_dof_array(_random_pose(skel, np.random.default_rng(2), n))

    def run():
        local = wp.empty((n, skel.num_joints), dtype=wp.mat44)
        return skel.fk_device(d, local=local), local

    _same_at_every_count(run)


def _general_skeleton():
    """Hinges about oblique axes, sliders, limits and a joint without DOFs: every FK code path."""
    joints = [Joint("root", -1, (0.1, 0.2, 0.3), [DOF("tx"), DOF("ty"), DOF("tz"), *ball_dofs()])]
    rng = np.random.default_rng(3)
    for j in range(1, 30):
        dofs = [
            DOF("bend", 0.0, -1.0, 1.2, axis=tuple(rng.normal(size=3)), kind="rotate"),
            DOF("rz", 0.0, -0.5, 0.5),
            DOF("push", 0.0, -0.1, 0.2, axis=tuple(rng.normal(size=3)), kind="translate"),
            DOF("tx", 0.0, -0.3, 0.3),
        ]
        joints.append(Joint(f"j{j}", int(rng.integers(0, j)), tuple(rng.uniform(-0.4, 0.4, 3)), dofs if j % 7 else []))
    return Skeleton(joints, device="cpu")


def _fk64(skel, dofs):
    """float64 FK with the skeleton's own DOF semantics (rotations in DOF order, then translations)."""
    from scipy.spatial.transform import Rotation

    W = np.zeros((skel.num_joints, 4, 4))
    x = skel.clamp(dofs)
    for j in range(skel.num_joints):
        R, t = np.eye(3), np.array(skel.offsets[j])
        for k in range(skel.dof_start[j], skel.dof_start[j + 1]):
            a = np.array(skel.dof_axis[k])
            if skel.dof_kind[k] == 0:
                R = Rotation.from_rotvec(a * x[k]).as_matrix() @ R
            else:
                t = t + x[k] * a
        L = np.eye(4)
        L[:3, :3], L[:3, 3] = R, t
        W[j] = L if skel.parents[j] < 0 else W[skel.parents[j]] @ L
    return W


@pytest.mark.parametrize("which", ["wasp", "general"])
def test_specialised_fk_kernel_gives_the_generic_kernels_bits_at_1_2_4_threads(request, which):
    if which == "wasp":
        skel = read_skel(request.getfixturevalue("cse169") / "wasp.skel")
    else:
        skel = _general_skeleton()
    n = -(-skeleton_mod.FIXED_MIN_TRANSFORMS // skel.num_joints)
    assert skel.use_fixed_kernel(n) and not skel.use_fixed_kernel(n - 1)
    assert _splits(n, skeleton_mod.FK_FIXED_JOINT_NS * skel.num_joints)
    x = _random_pose(skel, np.random.default_rng(4), n) * 1.3  # some values beyond the limits
    x[7, skel.num_dofs // 2] = np.nan  # a NaN stays NaN (the writers' checks)
    d = wp.array(x, dtype=float)

    def run():
        local = wp.empty((n, skel.num_joints), dtype=wp.mat44)
        return skel.fk_device(d, local=local), local

    world, local = _same_at_every_count(run)
    skel.fixed_fk = False  # the generic kernel on the same batch
    try:
        g_world, g_local = run()
    finally:
        skel.fixed_fk = True
    assert np.array_equal(world, _bits(g_world)) and np.array_equal(local, _bits(g_local))
    w = world.view(np.float32).reshape(n, skel.num_joints, 4, 4)
    assert np.isnan(w[7]).any() and np.isfinite(np.delete(w, 7, axis=0)).all()
    for i in (0, 1, n - 1):
        if which == "wasp":
            ref = fk_ball_skeleton(skel.parents, skel.offsets, skel.clamp(x[i]))
        else:
            ref = _fk64(skel, x[i])
        np.testing.assert_allclose(w[i], ref, atol=3e-6)


def _keyed_clip():
    """72 channels of 2-14 keys each, every extrapolation rule, some single-key channels."""
    from warpanim.anim import Channel, Clip
    from warpanim.anim.channel import EXTRAPOLATIONS

    rng = np.random.default_rng(13)
    chans = []
    for c in range(72):
        k = 1 if c % 17 == 0 else int(rng.integers(2, 15))
        t = np.cumsum(rng.uniform(0.05, 0.4, k))
        keys = [(float(a), float(b)) for a, b in zip(t, rng.uniform(-2, 2, k))]
        rules = (EXTRAPOLATIONS[c % 5], EXTRAPOLATIONS[(c // 5) % 5])
        chans.append(Channel(keys, extrapolate=rules, name=f"c{c}"))
    return Clip(chans)


@pytest.mark.parametrize("which", ["wasp_walk", "keyed", "baked"])
def test_channels_are_bit_identical_at_1_2_4_threads(request, which):
    if which == "wasp_walk":
        clip = read_anim(request.getfixturevalue("cse169") / "wasp_walk.anim")
    elif which == "keyed":
        clip = _keyed_clip()
    else:
        clip = _keyed_clip().bake(30.0)
        clip.set_extrapolation("cycle_offset", "bounce")
    n = 2000
    from warpanim.anim.clip import CHANNEL_NS

    assert _splits(n, CHANNEL_NS * clip.num_channels)
    t = np.random.default_rng(6).uniform(clip.start - 3, clip.end + 3, n)  # extrapolation on both sides
    tw = wp.array(t, dtype=float)

    def run():
        out = wp.empty((n, clip.num_channels), dtype=float)
        der = wp.empty_like(out)
        clip.evaluate_device(tw, out, der)
        cache = wp.zeros((n, clip.num_channels), dtype=wp.int32)
        cached = wp.empty_like(out)
        clip.evaluate_device(tw, cached, span_cache=cache)
        return out, der, cached, cache

    out, _, cached, _ = _same_at_every_count(run)
    assert np.array_equal(out, cached)
    if which == "baked":
        ref = clip.interpolate(t)
    else:
        ref = np.stack([ch.evaluate(t) for ch in clip.channels], axis=1)
    err = np.abs(out.view(np.float32).reshape(n, -1) - ref)
    assert err.max() < 1e-4 * max(1.0, np.abs(ref).max())


def test_dof_map_with_drivers_is_bit_identical_at_1_2_4_threads(course_skin):
    skel, skin = course_skin
    names = skin.morphs[0].name, *(m.name for m in skin.morphs[1:])
    dm = DofMap.identity(skel, morphs=names, extra_inputs=["curl"])
    dm.drive_curve(skel.dof_names[5], "curl", [(-1, -0.5), (0, 0), (1, 0.8)], mode="add")
    dm.drive(f"morph:{names[0]}", "curl", gain=0.5, lo=0.0, hi=1.0)
    n = 1000
    from warpanim.rig.dofmap import DRIVER_NS, SLOT_NS

    assert _splits(n, SLOT_NS * 2 * (dm.num_inputs + len(dm.outputs)) + DRIVER_NS * len(dm.drivers))
    x = np.random.default_rng(7).uniform(-1, 1, (n, dm.num_inputs))
    outs = _same_at_every_count(lambda: dm.evaluate(x))
    dofs = outs[0].view(np.float32).reshape(n, -1)
    np.testing.assert_allclose(dofs[:, 0], x[:, 0], atol=1e-6)  # a pass-through DOF


def test_pose_blends_are_bit_identical_at_1_2_4_threads():
    n, d = 2000, 72
    assert _splits((n, d), blend.POSE_NS)
    rng = np.random.default_rng(8)
    a = wp.array(rng.uniform(-3, 3, (n, d)), dtype=float)
    b = wp.array(rng.uniform(-3, 3, (n, d)), dtype=float)
    w = rng.uniform(0, 1, n)
    wrap = (np.arange(d) % 2).astype(np.int32)

    def run():
        return (
            blend.lerp(a, b, w, wrap=wrap),
            blend.add(a, b),
            blend.combine(a, b, np.linspace(0, 1, d)),
            blend.additive(a, b, a, w),
        )

    _same_at_every_count(run)


def test_whole_crowd_frame_is_bit_identical_at_1_2_4_threads(course_skin, request):
    """Player -> channels -> FK (the specialised kernel) -> blend shapes + skin, over frames."""
    skel, skin = course_skin
    if skel.num_dofs == 72:
        clip = read_anim(request.getfixturevalue("cse169") / "wasp_walk.anim")
    else:  # the hexapod: a two-key clip over its DOFs
        from warpanim.anim import Clip

        rng = np.random.default_rng(9)
        keys = _random_pose(skel, rng, 3)
        clip = Clip([[(0.0, keys[0][k]), (0.5, keys[1][k]), (1.0, keys[2][k])] for k in range(skel.num_dofs)])
    n = -(-skeleton_mod.FIXED_MIN_TRANSFORMS // skel.num_joints)
    assert skel.use_fixed_kernel(n)
    assert _splits(*_skin_blocks(skin, n))
    rig = Rig(skel, skin)
    seek = np.random.default_rng(10).uniform(clip.start, clip.end, n)
    weights = np.random.default_rng(11).uniform(0, 1, (n, skin.num_morphs))

    def run():
        player = Player(clip, n)
        player.seek(seek)
        player.play()
        for _ in range(2 if skin.num_vertices > 2000 else 4):
            player.update(1 / 24)
            pose = player.pose()
            inputs = wp.array(np.hstack([pose.numpy(), weights]), dtype=float)
            b = rig.evaluate_device(inputs)
        return pose, b["world"], b["points"], b["normals"]

    pose, world, points, _ = _same_at_every_count(run)
    W = world.view(np.float32).reshape(n, skel.num_joints, 4, 4)
    # the crowd's first character against the generic FK of its pose (the same bits)
    one = skel.fk(pose.view(np.float32).reshape(n, -1)[:1])
    assert np.array_equal(_bits(one), _bits(W[:1]))
    assert np.isfinite(points.view(np.float32)).all()


def test_atomics_free_outputs_do_not_depend_on_the_split(course_skin):
    """A launch split at odd sizes (chunk edges inside a character's vertex blocks) still
    writes every element exactly once: the outputs equal the one-thread ones everywhere."""
    skel, skin = course_skin
    n = 37  # blocks per character do not divide the chunk size
    x = _random_pose(skel, np.random.default_rng(12), n)
    world = wp.array(skel.fk(x), dtype=wp.mat44)
    mats = skin.skinning_matrices(world)
    mw = skin.morph_weight_array(np.full((n, skin.num_morphs), 0.5), n)
    outs = []
    for t in (1, 3):
        with parallel.using_threads(t):
            p = wp.full((n, skin.num_vertices), wp.vec3(np.nan, np.nan, np.nan), dtype=wp.vec3)
            skin.deform_device(mats, mw, p)
            outs.append(_bits(p))
    assert parallel.plan_chunks(*_skin_blocks(skin, n, normals=False), 3, parallel.MIN_CHUNK_US) == 3
    assert np.array_equal(outs[0], outs[1]) and np.isfinite(outs[1].view(np.float32)).all()


def test_player_clocks_and_state_machines_of_a_big_crowd_are_bit_identical_at_1_2_4_threads():
    """The course's jump machine for 64k characters (events for some of them, exit-time
    transitions, blends) and a player's clocks: launches big enough to split."""
    from warpanim.anim import Channel, Clip
    from warpanim.anim.jump import jump_clips, jump_machine
    from warpanim.anim.statemachine import SM_NS

    n = 64_000
    assert _splits(n, SM_NS) and _splits(n, 2.0)
    machine = jump_machine(jump_clips([0.0, 1.0, 0.0], [0.0, 0.6, 0.5], [0.0, 1.0, -0.3], height_dof=1, device="cpu"))
    clip = Clip([Channel([(0.0, 0.0), (1.0, 1.0)], extrapolate=("cycle", "cycle"))])
    rng = np.random.default_rng(14)
    pressed = np.flatnonzero(rng.random(n) < 0.3)
    speed = rng.uniform(-1.5, 2.0, n)

    def run():
        sm = machine.instantiate(n, device="cpu")
        player = Player(clip, n, loop=False)
        player.set_speed(speed)
        player.play()
        for f in range(24):
            if f == 2:
                sm.send("JUMP_PRESS", pressed)
            if f == 3:
                sm.send("JUMP_RELEASE", pressed[0::3])  # a quick tap: a hop, then stand again
            if f == 12:
                sm.send("JUMP_RELEASE", pressed[1::3])  # from the crouch: takeoff, then float
            sm.update(1 / 24)
            player.update(1 / 24)
        return sm.pose(), sm.current_state, sm.state_time, sm.fired, player.time, player.playing

    _, state, _, fired, _, playing = _same_at_every_count(run)
    assert len(np.unique(state)) >= 3 and fired.max() >= 2  # characters really are in different states
    assert 0 < playing.sum() < n  # some clocks ran past an end and stopped
