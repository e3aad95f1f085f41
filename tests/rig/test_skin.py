"""Smooth skinning and blend shapes against float64 numpy references."""

import math

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_morph, read_skel, read_skin
from warpanim.rig.skeleton import Joint, Skeleton, ball_dofs
from warpanim.rig.skin import Skin

from .reference import lbs


@pytest.fixture
def wasp(cse169):
    skel = read_skel(cse169 / "wasp.skel")
    return skel, read_skin(cse169 / "wasp.skin", skel)


@pytest.fixture
def head(cse169):
    skel = read_skel(cse169 / "head.skel")
    skin = read_skin(cse169 / "head_tex.skin", skel)
    skin.add_morph(read_morph(cse169 / "head1.morph", skin))
    skin.add_morph(read_morph(cse169 / "head2.morph", skin))
    return skel, skin


def test_skinning_at_the_bind_matrices_reproduces_the_input_mesh(wasp):
    skel, skin = wasp
    p, n = skin.deform(skin.bind_matrices[None])
    np.testing.assert_allclose(p[0], skin.rest_points, atol=2e-6)
    ref_n = skin.rest_normals / np.linalg.norm(skin.rest_normals, axis=1, keepdims=True)
    np.testing.assert_allclose(n[0], ref_n, atol=2e-6)


def test_wasp_skinning_matches_float64_lbs_at_random_poses(wasp):
    skel, skin = wasp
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


def test_blend_shapes_follow_the_formula_and_normals_stay_unit(head):
    skel, skin = head
    m1, m2 = skin.morphs
    world = skin.bind_matrices[None]  # rigid identity skinning isolates the morph
    for w in ([0, 0], [1, 0], [0, 1], [0.5, 0], [0.5, 0.5], [1, 1], [0.3, 0.8]):
        p, n = skin.deform(world, morph_weights=np.array([w]))
        rp, rn = m1.apply(skin.rest_points, skin.rest_normals, w[0])
        rp, rn = m2.apply(rp, rn, w[1])
        # the two targets add deltas: v' = v + sum phi_i (v_i - v)
        np.testing.assert_allclose(p[0], rp, atol=3e-6)
        np.testing.assert_allclose(n[0], rn / np.linalg.norm(rn, axis=1, keepdims=True), atol=3e-5)
        np.testing.assert_allclose(np.linalg.norm(n[0], axis=1), 1.0, atol=1e-6)
    full, _ = skin.deform(world, morph_weights=np.array([[1.0, 0.0]]))
    changed = np.flatnonzero(np.abs(full[0] - skin.rest_points).max(1) > 1e-6)
    assert set(changed) <= set(m1.indices.tolist()) and len(changed) > 100


def test_morph_weights_are_per_instance(head):
    skel, skin = head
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
