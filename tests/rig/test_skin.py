"""Smooth skinning and blend shapes against float64 numpy references."""

import math

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_morph, read_skel, read_skin
from warpanim.rig.skeleton import Joint, Skeleton, ball_dofs
from warpanim.rig.skin import Skin

from ..course_fixtures import blend_f64, read_morph_f64
from .reference import lbs


def _rig(request, kind):
    """``(skel, skin, morph files)`` from course-format files: the hexapod's (written by the
    tests, everywhere) or the course's wasp / head (skipped where ../shared is absent)."""
    if kind == "hexapod":
        f = request.getfixturevalue("course_format")
        skel, skin_path, morphs = read_skel(f["skel"]), f["skin"], [f["morph_a"], f["morph_b"]]
    else:
        d = request.getfixturevalue("cse169")
        skel = read_skel(d / f"{kind}.skel")
        skin_path = d / ("head_tex.skin" if kind == "head" else f"{kind}.skin")
        morphs = [d / "head1.morph", d / "head2.morph"] if kind == "head" else []
    skin = read_skin(skin_path, skel)
    for m in morphs:
        skin.add_morph(read_morph(m, skin))
    return skel, skin, morphs


@pytest.fixture(params=["hexapod", "wasp"])
def skinned(request):
    return _rig(request, request.param)


@pytest.fixture(params=["hexapod", "head"])
def morphed(request):
    return _rig(request, request.param)


def test_skinning_at_the_bind_matrices_reproduces_the_input_mesh(skinned):
    skel, skin, _ = skinned
    p, n = skin.deform(skin.bind_matrices[None])
    np.testing.assert_allclose(p[0], skin.rest_points, atol=2e-6)
    ref_n = skin.rest_normals / np.linalg.norm(skin.rest_normals, axis=1, keepdims=True)
    np.testing.assert_allclose(n[0], ref_n, atol=2e-6)


def test_skinning_matches_float64_lbs_at_random_poses(skinned):
    skel, skin, _ = skinned
    rng = np.random.default_rng(1)
    poses = rng.uniform(-1.2, 1.2, (8, skel.num_dofs))
    world = skel.fk(poses)
    p, n = skin.deform(world)
    size = np.linalg.norm(skin.rest_points.max(0) - skin.rest_points.min(0))
    for k in range(8):
        rp, rn = lbs(
            skin.rest_points,
            skin.rest_normals,
            skin.joint_indices,
            skin.joint_weights,
            world[k].astype(np.float64),
            skin.bind_matrices,
        )
        assert np.abs(p[k] - rp).max() / size < 1e-5
        assert np.abs(n[k] - rn).max() < 1e-5
        np.testing.assert_allclose(np.linalg.norm(n[k], axis=1), 1.0, atol=1e-6)


def test_blend_shapes_follow_the_formula_and_normals_stay_unit(morphed):
    skel, skin, files = morphed
    targets = [read_morph_f64(f, skin.num_vertices) for f in files]  # float64, read from the text
    world = skin.bind_matrices[None]  # rigid identity skinning isolates the morph
    for w in ([0, 0], [1, 0], [0, 1], [0.5, 0], [0.5, 0.5], [1, 1], [0.3, 0.8]):
        p, n = skin.deform(world, morph_weights=np.array([w]))
        # the two targets add deltas: v' = v + sum phi_i (v_i - v)
        rp, rn = blend_f64(skin.rest_points, skin.rest_normals, targets, w)
        np.testing.assert_allclose(p[0], rp, atol=3e-6)
        np.testing.assert_allclose(n[0], rn / np.linalg.norm(rn, axis=1, keepdims=True), atol=3e-5)
        np.testing.assert_allclose(np.linalg.norm(n[0], axis=1), 1.0, atol=1e-6)
    full, _ = skin.deform(world, morph_weights=np.array([[1.0, 0.0]]))
    changed = np.flatnonzero(np.abs(full[0] - skin.rest_points).max(1) > 1e-6)
    assert set(changed) <= set(targets[0][0].tolist()) and len(changed) > 100
    # morph first, then skin: at a random pose against float64 LBS of the float64 blend
    dofs = skel.clamp(np.random.default_rng(8).uniform(-0.6, 0.6, (1, skel.num_dofs)))
    world = skel.fk(dofs)
    p, n = skin.deform(world, morph_weights=np.array([[0.7, 0.4]]))
    rp, rn = blend_f64(skin.rest_points, skin.rest_normals, targets, [0.7, 0.4])
    rp, rn = lbs(rp, rn, skin.joint_indices, skin.joint_weights, world[0].astype(np.float64), skin.bind_matrices)
    size = np.linalg.norm(skin.rest_points.max(0) - skin.rest_points.min(0))
    assert np.abs(p[0] - rp).max() / size < 1e-5
    assert np.abs(n[0] - rn).max() < 1e-4


def test_morph_weights_are_per_instance(morphed):
    skel, skin, _ = morphed
    w = np.array([[0, 0], [1, 0], [0, 1]])
    p, _ = skin.deform(np.repeat(skin.bind_matrices[None], 3, 0), morph_weights=w)
    for k in range(3):
        q, _ = skin.deform(skin.bind_matrices[None], morph_weights=w[k : k + 1])
        np.testing.assert_array_equal(p[k], q[0])


def test_more_than_four_influences_pack_to_eight_and_still_match():
    rng = np.random.default_rng(2)
    joints = [Joint(f"j{i}", i - 1, (0.0, 0.3, 0.0), ball_dofs()) for i in range(10)]
    skel = Skeleton(joints, device="cpu")
    V = 300
    pts = rng.uniform(-1, 1, (V, 3))
    rows = []
    for _v in range(V):
        k = int(rng.integers(1, 7))
        js = rng.choice(10, k, replace=False)
        ws = rng.uniform(0.1, 1, k)
        rows.append(list(zip(js.tolist(), (ws / ws.sum()).tolist())))
    tris = rng.integers(0, V, (100, 3))
    bind = skel.fk(np.zeros(skel.num_dofs))[0].astype(np.float64)
    skin = Skin(skel, pts, rows, tris, bind)
    assert skin.influence_width == 8
    world = skel.fk(rng.uniform(-1, 1, (2, skel.num_dofs)))
    p, n = skin.deform(world)
    for k in range(2):
        rp, rn = lbs(pts, skin.rest_normals, skin.joint_indices, skin.joint_weights, world[k].astype(np.float64), bind)
        np.testing.assert_allclose(p[k], rp, atol=2e-5)
        np.testing.assert_allclose(n[k], rn, atol=2e-4)


def test_non_rigid_blend_uses_the_inverse_transpose_for_normals():
    # one joint scaled non-uniformly: a plane's normal must tilt the opposite way to its points
    skel = Skeleton([Joint("a", -1, (0, 0, 0), ball_dofs())], device="cpu")
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1.0]])
    nrm = np.array([[1.0, 1.0, 0.0]] * 3) / math.sqrt(2)
    skin = Skin(skel, pts, [[(0, 1.0)]] * 3, [[0, 1, 2]], np.eye(4)[None], normals=nrm)
    world = np.diag([2.0, 1.0, 1.0, 1.0])[None, None]
    _, n = skin.deform(world)
    np.testing.assert_allclose(n[0, 0], np.array([0.5, 1.0, 0.0]) / np.linalg.norm([0.5, 1.0, 0.0]), atol=1e-6)


def test_bad_skin_arrays_are_refused_naming_the_vertex():
    skel = Skeleton([Joint("a", -1, (0, 0, 0), ball_dofs())], device="cpu")
    pts = np.zeros((3, 3))
    with pytest.raises(ValidationError, match="vertex 2: joint index 4 but the skeleton has 1 joints"):
        Skin(skel, pts, [[(0, 1.0)], [(0, 1.0)], [(4, 1.0)]], [[0, 1, 2]], np.eye(4)[None])
    with pytest.raises(ValidationError, match="vertex 1: weights sum to 0"):
        Skin(skel, pts, [[(0, 1.0)], [(0, 0.0)], [(0, 1.0)]], [[0, 1, 2]], np.eye(4)[None])
    with pytest.raises(ValidationError, match=r"triangles\[0\]: index \[0, 1, 3\] out of range"):
        Skin(skel, pts, [[(0, 1.0)]] * 3, [[0, 1, 3]], np.eye(4)[None])
    with pytest.raises(ValidationError, match=r"bind_matrices\[0\]: singular"):
        Skin(skel, pts, [[(0, 1.0)]] * 3, [[0, 1, 2]], np.zeros((1, 4, 4)))
