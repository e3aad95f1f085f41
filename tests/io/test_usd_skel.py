"""UsdSkel export: USD's own skinning is the oracle; the round trip rebuilds the rig."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

from warpanim.io.cse169 import read_morph, read_skel, read_skin
from warpanim.io.usd_skel import read_usd_skel, write_usd_skel
from warpanim.rig.skeleton import Joint, Skeleton, ball_dofs
from warpanim.rig.skin import Skin


def _usd_skinned(path, times, with_blend_shapes=False):
    """Points as USD computes them: UsdSkel.Cache + (BlendShapeQuery) + SkinningQuery."""
    stage = Usd.Stage.Open(str(path))
    root = UsdSkel.Root(stage.GetPrimAtPath("/World/Character"))
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    mesh_prim = stage.GetPrimAtPath("/World/Character/Mesh")
    skel_q = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton")))
    skin_q = cache.GetSkinningQuery(mesh_prim)
    out = []
    for t in times:
        pts = UsdGeom.Mesh(mesh_prim).GetPointsAttr().Get()
        if with_blend_shapes:
            bq = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(mesh_prim))
            weights = skel_q.GetAnimQuery().ComputeBlendShapeWeights(t)
            sub_w, shape_i, sub_i = bq.ComputeSubShapeWeights(weights)
            assert bq.ComputeDeformedPoints(
                sub_w, shape_i, sub_i, bq.ComputeBlendShapePointIndices(), bq.ComputeSubShapePointOffsets(), pts
            )
        assert skin_q.ComputeSkinnedPoints(skel_q.ComputeSkinningTransforms(t), pts, t)
        out.append(np.asarray(pts, dtype=np.float64))
    return np.array(out)


def _rig(request, kind, morphs=0):
    """``(skel, skin)`` from course-format files: the hexapod's, written by the tests (every
    clone), or the course's wasp / head (skipped without ../shared); ``morphs`` targets added."""
    if kind == "hexapod":
        f = request.getfixturevalue("course_format")
        skel_path, skin_path, morph_paths = f["skel"], f["skin"], [f["morph_a"], f["morph_b"]]
    else:
        d = request.getfixturevalue("cse169")
        skel_path = d / f"{kind}.skel"
        skin_path = d / ("head_tex.skin" if kind == "head" else f"{kind}.skin")
        morph_paths = [d / "head1.morph", d / "head2.morph"]
    skel = read_skel(skel_path)
    skin = read_skin(skin_path, skel)
    for m in morph_paths[:morphs]:
        skin.add_morph(read_morph(m, skin))
    return skel, skin


@pytest.mark.parametrize("kind", ["hexapod", "wasp"])
def test_usdskel_skinning_matches_warpanim_at_several_poses(request, tmp_path, kind):
    skel, skin = _rig(request, kind)
    rng = np.random.default_rng(0)
    poses = np.vstack([skel.pose_dofs(), rng.uniform(-1.2, 1.2, (5, skel.num_dofs))])
    path = write_usd_skel(tmp_path / "wasp.usdc", skel, skin, animation=poses)
    ref = _usd_skinned(path, range(len(poses)))
    ours, _ = skin.deform(skel.fk(poses))
    size = np.linalg.norm(skin.rest_points.max(0) - skin.rest_points.min(0))
    assert np.abs(ours - ref).max() / size < 1e-5
    assert np.abs(ref[1:] - skin.rest_points).max() / size > 0.05  # the poses really moved it


@pytest.mark.parametrize("kind", ["hexapod", "head"])
def test_usdskel_blend_shapes_then_skinning_match_warpanim(request, tmp_path, kind):
    skel, skin = _rig(request, kind, morphs=2)
    weights = np.array([[0, 0], [1, 0], [0, 1], [0.5, 0.5], [1, 1]])
    poses = np.tile(skel.pose_dofs(), (5, 1))
    poses[:, 3:6] = np.random.default_rng(1).uniform(-0.6, 0.6, (5, 3))  # turn the head too
    path = write_usd_skel(tmp_path / "head.usda", skel, skin, animation=poses, morph_animation=weights)
    ref = _usd_skinned(path, range(5), with_blend_shapes=True)
    ours, _ = skin.deform(skel.fk(poses), morph_weights=weights)
    size = np.linalg.norm(skin.rest_points.max(0) - skin.rest_points.min(0))
    assert np.abs(ours - ref).max() / size < 1e-5
    assert np.abs(ref[1] - ref[0]).max() > 0.01  # the morph really moved the face


@pytest.mark.parametrize("kind", ["hexapod", "head"])
def test_round_trip_course_files_to_usd_and_back_gives_the_same_rig(request, tmp_path, kind):
    skel, skin = _rig(request, kind, morphs=1)
    path = write_usd_skel(tmp_path / "head.usdc", skel, skin)
    skel2, skin2 = read_usd_skel(path, device="cpu")
    assert skel2.joint_names == skel.joint_names and skel2.num_dofs == skel.num_dofs
    np.testing.assert_array_equal(skel2.dof_min, skel.dof_min)
    rng = np.random.default_rng(3)
    poses = rng.uniform(-1, 1, (4, skel.num_dofs))
    np.testing.assert_array_equal(skel2.fk(poses), skel.fk(poses))
    w = rng.uniform(0, 1, (4, 1))
    p1, n1 = skin.deform(skel.fk(poses), w)
    p2, n2 = skin2.deform(skel2.fk(poses), w)
    np.testing.assert_allclose(p2, p1, atol=1e-6)
    np.testing.assert_allclose(n2, n1, atol=1e-5)
    np.testing.assert_allclose(skin2.texcoords, skin.texcoords, atol=1e-7)
    assert np.abs(p1 - skin.rest_points).max() > 0.05  # posed and morphed, not the rest mesh
    if kind == "head":
        assert (tmp_path / "head.bmp").exists()  # texture copied beside the file


@pytest.mark.parametrize("kind", ["hexapod", "wasp"])
def test_round_trip_keeps_joint_matrices_and_skinned_points(request, tmp_path, kind):
    skel, skin = _rig(request, kind)
    skel2, skin2 = read_usd_skel(write_usd_skel(tmp_path / "w.usdc", skel, skin), device="cpu")
    d = skel.pose_dofs()
    np.testing.assert_array_equal(skel2.fk(d), skel.fk(d))
    np.testing.assert_allclose(skin2.deform(skel2.fk(d))[0], skin.deform(skel.fk(d))[0], atol=1e-6)


@pytest.mark.parametrize("kind", ["hexapod", "head"])
def test_usd_file_follows_the_usdskel_and_blender_conventions(request, tmp_path, kind):
    skel, skin = _rig(request, kind, morphs=1)
    stage = Usd.Stage.Open(str(write_usd_skel(tmp_path / "h.usda", skel, skin, baked=True)))
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    sk = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton"))
    joints = list(sk.GetJointsAttr().Get())
    assert len({j.rsplit("/", 1)[-1] for j in joints}) == len(joints)  # unique leaf names
    for m in sk.GetBindTransformsAttr().Get():
        assert m.ExtractRotationMatrix().GetDeterminant() > 0
    mesh = stage.GetPrimAtPath("/World/Character/Mesh")
    b = UsdSkel.BindingAPI(mesh)
    assert b.GetJointIndicesPrimvar().GetElementSize() == skin.influence_width
    w = np.asarray(b.GetJointWeightsPrimvar().Get()).reshape(-1, skin.influence_width)
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-6)
    geom_bind = b.GetGeomBindTransformAttr()
    assert geom_bind.HasAuthoredValue()  # UsdSkel needs it authored; the mesh is bound in the skeleton's space
    np.testing.assert_array_equal(np.array(geom_bind.Get()), np.eye(4))
    assert UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").HasValue()
    shape = UsdSkel.BlendShape(stage.GetPrimAtPath(f"/World/Character/Mesh/{skin.morphs[0].name}"))
    assert shape.GetInbetweens() == []
    assert len(shape.GetPointIndicesAttr().Get()) == skin.morphs[0].num_entries
    baked = UsdGeom.Mesh(stage.GetPrimAtPath("/World/CharacterBaked"))
    p, _ = skin.deform(skel.fk(skel.pose_dofs()))
    np.testing.assert_allclose(np.asarray(baked.GetPointsAttr().Get(0)), p[0], atol=1e-6)


def test_negative_determinant_bind_matrix_is_warned_about(tmp_path):
    skel = Skeleton([Joint("a", -1, (0, 0, 0), ball_dofs())], device="cpu")
    mirror = np.diag([-1.0, 1, 1, 1])[None]
    skin = Skin(skel, np.eye(3), [[(0, 1.0)]] * 3, [[0, 1, 2]], mirror)
    with pytest.warns(UserWarning, match="joint a: bind matrix has a negative determinant"):
        write_usd_skel(tmp_path / "m.usda", skel, skin)
