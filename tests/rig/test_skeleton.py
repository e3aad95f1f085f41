"""Skeleton FK against a float64 numpy implementation of the course's equations."""

import math

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_skel
from warpanim.rig.skeleton import DOF, Joint, Skeleton, free_dofs, hinge_dof

from ..course_fixtures import BOXES
from .reference import box_bounds, fk_ball_skeleton

# test.skel's boxes as the file lists them (depth-first joint order)
_LEG = ((-0.05, -0.3, -0.05), (0.05, 0.0, 0.05))
TEST_SKEL_BOXES = {
    "root": ((-0.2, -0.3, -0.15), (0.2, 0.3, 0.15)),
    "head": ((-0.1, 0.0, -0.1), (0.1, 0.2, 0.1)),
    "hip_l": _LEG,
    "knee_l": _LEG,
    "hip_r": _LEG,
    "knee_r": _LEG,
}


def _random_pose(skel, rng, n):
    lo = np.where(np.isfinite(skel.dof_min), skel.dof_min, -math.pi)
    hi = np.where(np.isfinite(skel.dof_max), skel.dof_max, math.pi)
    return rng.uniform(lo, hi, (n, skel.num_dofs))


def _fixed(skel):
    """Joints without DOFs (the .skel's ``joint``: the hexapod's feet)."""
    return set(np.flatnonzero(np.diff(skel.dof_start) == 0).tolist())


@pytest.fixture(params=["hexapod", "wasp"])
def course_skel(request):
    """A .skel read from a file: the hexapod's (written by the tests) or the course's wasp."""
    if request.param == "hexapod":
        skel = read_skel(request.getfixturevalue("course_format")["skel"])
        assert skel.num_joints == 21 and skel.num_dofs == 3 + 3 * 15 and len(_fixed(skel)) == 6  # 6 fixed feet
    else:
        skel = read_skel(request.getfixturevalue("cse169") / "wasp.skel")
        assert skel.num_joints == 23 and skel.num_dofs == 3 + 3 * 23
    return skel


def test_fk_matches_numpy_at_the_file_pose_and_random_poses(course_skel):
    skel = course_skel
    J = skel.num_joints
    rng = np.random.default_rng(0)
    poses = np.vstack([skel.pose_dofs(), _random_pose(skel, rng, 16)])
    poses[1:, :3] = rng.uniform(-2, 2, (16, 3))  # root translation too
    world = skel.fk(poses)
    assert world.shape == (17, J, 4, 4)
    for n in range(17):
        ref = fk_ball_skeleton(skel.parents, skel.offsets, poses[n], fixed=_fixed(skel))
        np.testing.assert_allclose(world[n], ref, atol=2e-6)


def test_pose_values_are_clamped_to_limits(cse169):
    skel = read_skel(cse169 / "test.skel")
    k = skel.dof_index("knee_r.rx")
    np.testing.assert_array_equal(skel.pose_dofs()[k : k + 3], [-2.0, 0.0, 0.0])  # file: pose -3 1 2
    d = skel.pose_dofs()
    d[k : k + 3] = [-5.0, 0.7, -0.3]
    clamped = skel.clamp(d)
    np.testing.assert_allclose(skel.fk(d), skel.fk(clamped), atol=1e-7)
    np.testing.assert_allclose(skel.fk(clamped)[0], fk_ball_skeleton(skel.parents, skel.offsets, clamped), atol=2e-6)


def test_chain_reads_the_fixed_end_joint_without_dofs(cse169):
    skel = read_skel(cse169 / "chain.skel", root="ball")
    assert skel.joint_names == ["chain_1", "chain_2", "chain_3", "chain_4", "chain_5", "end"]
    assert skel.num_dofs == 15
    pos = skel.joint_positions(np.zeros(15))[0]
    np.testing.assert_allclose(pos[-1], [0, 4, 0], atol=1e-6)  # four unit offsets up the chain
    pos = skel.joint_positions(np.full(15, 5.0))[0]  # clamped to +-1.57
    assert np.all(np.isfinite(pos))


def test_hinge_translation_and_free_joints_compose_translation_after_rotation():
    joints = [
        Joint("root", -1, (1.0, 0.0, 0.0), free_dofs()),
        Joint("elbow", 0, (0.0, 2.0, 0.0), hinge_dof((0, 0, 1), lo=-1.0, hi=1.0)),
        Joint("slider", 1, (0.0, 1.0, 0.0), [DOF("tx", 0.0, -0.5, 0.5)]),
    ]
    s = Skeleton(joints, device="cpu")
    d = np.array([0.5, 0, 0, 0, 0, math.pi / 2, 2.0, 3.0])  # elbow 2.0 clamps to 1.0; slider 3.0 to 0.5
    w = s.fk(d)[0]
    # root: translate (1.5, 0, 0), rotate 90 deg about z
    np.testing.assert_allclose(w[0, :3, 3], [1.5, 0, 0], atol=1e-6)
    e = w[0] @ np.array([0, 2, 0, 1])
    np.testing.assert_allclose(w[1, :3, 3], e[:3], atol=1e-6)
    c, s1 = math.cos(math.pi / 2 + 1.0), math.sin(math.pi / 2 + 1.0)
    expect = w[1, :3, 3] + np.array([[c, -s1, 0], [s1, c, 0], [0, 0, 1]]) @ np.array([0.5, 1.0, 0.0])
    np.testing.assert_allclose(w[2, :3, 3], expect, atol=1e-6)


def test_batched_fk_of_many_instances_equals_one_at_a_time(course_skel):
    skel = course_skel
    poses = _random_pose(skel, np.random.default_rng(4), 200)
    all_at_once = skel.fk(poses)
    for n in (0, 77, 199):
        np.testing.assert_array_equal(all_at_once[n], skel.fk(poses[n])[0])


@pytest.fixture(params=["boxes", "test"])
def boxed(request):
    """``(skeleton, {joint: (boxmin, boxmax)} as the file lists them)``: the tests' boxes.skel
    (asymmetric boxes, a default one, a fixed joint) or the course's test.skel."""
    if request.param == "boxes":
        return read_skel(request.getfixturevalue("course_format")["boxes"]), BOXES
    return read_skel(request.getfixturevalue("cse169") / "test.skel"), TEST_SKEL_BOXES


def test_boxmin_and_boxmax_parse_and_bounds_match_float64_fk_of_the_box_corners(boxed):
    skel, boxes = boxed
    assert skel.joint_names == list(boxes)
    np.testing.assert_array_equal(skel.boxes, np.array([boxes[j] for j in skel.joint_names]))
    rng = np.random.default_rng(9)
    poses = np.vstack([skel.pose_dofs(), _random_pose(skel, rng, 6)])
    poses[1:, :3] = rng.uniform(-1, 1, (6, 3))
    lo, hi = skel.bounds(poses)
    assert lo.shape == hi.shape == (7, 3)
    for n in range(7):
        W = fk_ball_skeleton(skel.parents, skel.offsets, poses[n], fixed=_fixed(skel))
        ref_lo, ref_hi = box_bounds(W, [boxes[j] for j in skel.joint_names])
        np.testing.assert_allclose(lo[n], ref_lo, atol=2e-6)
        np.testing.assert_allclose(hi[n], ref_hi, atol=2e-6)
        p = W[:, :3, 3]  # every joint lies inside (each box here contains its joint's origin)
        assert np.all(p >= lo[n] - 1e-6) and np.all(p <= hi[n] + 1e-6)


def test_limits_and_out_of_range_poses_of_a_written_skel_are_clamped(course_format):
    skel = read_skel(course_format["boxes"])
    assert skel.dof_names[:6] == [f"pelvis.{d}" for d in ("tx", "ty", "tz", "rx", "ry", "rz")]
    assert _fixed(skel) == {skel.joint_names.index("toe")}
    t, s_ = skel.dof_index("thigh.rx"), skel.dof_index("shin.rx")
    assert (skel.dof_min[t], skel.dof_max[t]) == (-1.5, 0.5) and np.isinf(skel.dof_min[t + 1])
    np.testing.assert_array_equal(skel.dof_min[s_ : s_ + 3], [0, 0, 0])
    np.testing.assert_array_equal(skel.dof_max[s_ : s_ + 3], [2.4, 0, 0])
    d = skel.pose_dofs()
    np.testing.assert_allclose(d[3:6], [0.1, -0.2, 0.3])  # the root's pose, unlimited
    np.testing.assert_allclose(d[t : t + 3], [-1.5, 0, 0])  # file: pose -2.5 0 0, limit -1.5 0.5
    np.testing.assert_allclose(d[s_ : s_ + 3], [0.8, 0, 0])  # file: pose 0.8 0.7 -0.3, y and z locked
    w = skel.fk(d)[0]
    np.testing.assert_allclose(w, fk_ball_skeleton(skel.parents, skel.offsets, d, fixed=_fixed(skel)), atol=2e-6)
    np.testing.assert_allclose(w[0, :3, 3], [0.1, 0.9, -0.2], atol=1e-7)


def test_unnamed_and_repeated_joints_get_unique_names_and_keep_the_originals(tmp_path):
    f = tmp_path / "dup.skel"
    f.write_text(
        "balljoint {\r\n\toffset 0 0 0\r\n  balljoint arm { offset 1 0 0 }\n  balljoint arm {offset -1 0 0}\tballjoint 9x{}\r\n}"
    )
    s = read_skel(f)
    assert s.joint_names == ["joint0", "arm", "arm_2", "_9x"]
    assert s.original_names == [None, "arm", "arm", "9x"]


def test_bad_skeleton_arrays_are_refused():
    with pytest.raises(ValidationError, match=r"joints\[1\]: parent 2"):
        Skeleton([Joint("a", -1, (0, 0, 0)), Joint("b", 2, (0, 0, 0)), Joint("c", 0, (0, 0, 0))], device="cpu")
    with pytest.raises(ValidationError, match="limits"):
        DOF("rx", 0.0, 1.0, -1.0)
    s = Skeleton([Joint("a", -1, (0, 0, 0), free_dofs())], device="cpu")
    with pytest.raises(ValidationError, match=r"dofs: expected shape \(N, 6\)"):
        s.fk(np.zeros((2, 5)))
    with pytest.raises(ValidationError, match=r"dofs\[1, 4\] \(a.ry\): not finite"):
        s.fk(np.array([[0.0] * 6, [0, 0, 0, 0, np.nan, 0]]))


def test_the_fk_pass_writes_local_matrices_equal_to_the_course_equations(course_skel):
    skel = course_skel
    rng = np.random.default_rng(5)
    poses = _random_pose(skel, rng, 6)
    poses[:, :3] = rng.uniform(-2, 2, (6, 3))
    local = skel.fk_local(poses)
    assert local.shape == (6, skel.num_joints, 4, 4)
    for n in range(6):
        W = fk_ball_skeleton(skel.parents, skel.offsets, poses[n], fixed=_fixed(skel))
        ref = np.array([W[j] if p < 0 else np.linalg.inv(W[p]) @ W[j] for j, p in enumerate(skel.parents)])
        np.testing.assert_allclose(local[n], ref, atol=2e-6)


import warp as wp  # noqa: E402

from warpanim.kernels.rig import skeleton as K  # noqa: E402


@wp.kernel
def _end_effector(dofs: wp.array2d(dtype=float), skel: K.SkeletonModel, j: int, out: wp.array(dtype=wp.mat44)):
    n = wp.tid()
    out[n] = K.rigid_matrix(K.joint_world(skel, dofs, n, j))


def test_joint_world_func_evaluates_one_chain_inside_another_kernel_as_the_fk_pass_does(course_skel):
    skel = course_skel
    poses = _random_pose(skel, np.random.default_rng(6), 8)
    d = skel.as_dof_array(poses)
    world = skel.fk(poses)
    deepest = int(np.argmax([len(list(_chain(skel.parents, j))) for j in range(skel.num_joints)]))
    out = wp.empty(8, dtype=wp.mat44, device=skel.device)
    wp.launch(_end_effector, 8, inputs=[d, skel.model, deepest], outputs=[out], device=skel.device)
    np.testing.assert_allclose(out.numpy(), world[:, deepest], atol=2e-6)
    assert len(list(_chain(skel.parents, deepest))) >= 4  # a real chain, not a root


def _chain(parents, j):
    while j >= 0:
        yield j
        j = parents[j]
