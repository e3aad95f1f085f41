"""The pose path on the device: Rig.evaluate_device -> SkelTrack / CrowdTrack / MeshTrack -> USD.

USD's own UsdSkel skinning of what the writers wrote is the oracle for the
joint samples; the writers bring each frame to the host in one copy.
"""

import math

import numpy as np
import pytest
import warp as wp
from pxr import Usd, UsdGeom, UsdSkel

from warpanim.io.staging import HostBlock
from warpanim.io.usd_cache import UsdCache
from warpanim.io.usd_skel_tracks import CrowdTrack, SkelTrack
from warpanim.io.usd_tracks import MeshTrack
from warpanim.rig import Joint, Morph, Rig, Skeleton, Skin, ball_dofs, free_dofs, hinge_dof

COPIES_PER_FRAME = 1  # documented by SkelTrack, CrowdTrack and MeshTrack


def _small_rig():
    """Three joints (free root, ball, hinge), a 2x4-vertex ribbon skinned to them, one blend shape."""
    skel = Skeleton(
        [
            Joint("root", -1, (0.0, 1.0, 0.0), free_dofs()),
            Joint("mid", 0, (0.0, 0.5, 0.0), ball_dofs()),
            Joint("tip", 1, (0.0, 0.5, 0.0), hinge_dof((0.0, 0.0, 1.0))),
        ],
        device="cpu",
    )
    ys = np.array([1.0, 1.5, 2.0, 2.4])
    pts = np.array([[x, y, 0.1 * x] for y in ys for x in (-0.1, 0.1)])
    infl = [[(0, 0.7), (1, 0.3)]] * 2 + [[(1, 1.0)]] * 2 + [[(1, 0.5), (2, 0.5)]] * 2 + [[(2, 1.0)]] * 2
    tris = [[0, 1, 3], [0, 3, 2], [2, 3, 5], [2, 5, 4], [4, 5, 7], [4, 7, 6]]
    skin = Skin(skel, pts, infl, tris, skel.fk(skel.pose_dofs())[0].astype(np.float64))
    skin.add_morph(Morph("bulge", len(pts), np.arange(len(pts)), np.tile([0.0, 0.0, 0.05], (len(pts), 1))))
    return skel, skin


def _inputs(skel, n, seed):
    rng = np.random.default_rng(seed)
    d = rng.uniform(-1.0, 1.0, (n, skel.num_dofs))
    d[:, :3] = rng.uniform(-0.5, 0.5, (n, 3))
    return np.concatenate([d, rng.uniform(0, 1, (n, 1))], 1)


def _usdskel_points(stage, mesh_path, time):
    """The skinned points (skel space) of a UsdSkel-bound mesh, as USD computes them."""
    prim = stage.GetPrimAtPath(mesh_path)
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root.Find(prim), Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate))
    skin_q = cache.GetSkinningQuery(prim)
    skel_q = cache.GetSkelQuery(UsdSkel.BindingAPI(prim).GetInheritedSkeleton())
    pts = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
    b = UsdSkel.BindingAPI(prim)
    if b.GetBlendShapeTargetsRel().GetTargets():
        bq = UsdSkel.BlendShapeQuery(b)
        w = skel_q.GetAnimQuery().ComputeBlendShapeWeights(time)
        sub_w, shape_i, sub_i = bq.ComputeSubShapeWeights(w)
        assert bq.ComputeDeformedPoints(
            sub_w, shape_i, sub_i, bq.ComputeBlendShapePointIndices(), bq.ComputeSubShapePointOffsets(), pts
        )
    assert skin_q.ComputeSkinnedPoints(skel_q.ComputeSkinningTransforms(time), pts, time)
    return np.asarray(pts, dtype=np.float64)


class _Transfers:
    """Counts what crosses to the host: ``wp.array.numpy()`` calls and ``wp.copy`` into CPU memory.

    On the CPU device ``numpy()`` is a view, not a transfer, so the count is of
    the calls a CUDA device would turn into copies; ``pulled`` records which
    arrays were read, to check the rig's own buffers never are.
    """

    def __init__(self, monkeypatch):
        self.count, self.pulled = 0, []
        numpy, copy = wp.array.numpy, wp.copy

        def counted_numpy(arr):
            self.count += 1
            self.pulled.append(arr.ptr)
            return numpy(arr)

        def counted_copy(dest, src, *a, **k):
            if dest.device.is_cpu:
                self.count += 1
                self.pulled.append(src.ptr)
            return copy(dest, src, *a, **k)

        monkeypatch.setattr(wp.array, "numpy", counted_numpy)
        monkeypatch.setattr(wp, "copy", counted_copy)


def test_a_pose_written_from_the_device_is_skinned_by_usdskel_as_the_rig_skins_it(tmp_path, monkeypatch):
    skel, skin = _small_rig()
    rig = Rig(skel, skin)
    x = _inputs(skel, 4, seed=0)
    size = np.linalg.norm(np.ptp(skin.rest_points, axis=0))
    with UsdCache(tmp_path / "c.usda") as cache:
        track = SkelTrack(cache.stage, skel, skin, name="Ribbon", baked=True)
        expect = []
        for f in range(4):
            b = rig.evaluate_device(wp.array(x[f : f + 1], dtype=float, device="cpu"))
            expect.append(b["points"].numpy()[0].copy())
            rig_buffers = {v.ptr for v in b.values()}
            spy = _Transfers(monkeypatch)
            track.write_rig(f, b)
            monkeypatch.undo()
            assert spy.count == COPIES_PER_FRAME and not rig_buffers & set(spy.pulled)
            cache.end_frame(f)
    stage = Usd.Stage.Open(str(tmp_path / "c.usda"))
    baked = UsdGeom.Mesh(stage.GetPrimAtPath("/World/RibbonBaked"))
    for f in range(4):
        got = _usdskel_points(stage, "/World/Ribbon/Mesh", f)
        assert np.abs(got - expect[f]).max() / size < 1e-5
        np.testing.assert_array_equal(np.asarray(baked.GetPointsAttr().Get(f)), expect[f])
    assert np.abs(expect[1] - expect[0]).max() > 0.05  # the poses differ


def test_one_instance_of_a_batch_goes_to_its_own_track(tmp_path):
    skel, skin = _small_rig()
    rig = Rig(skel, skin)
    b = rig.evaluate_device(wp.array(_inputs(skel, 3, seed=1), dtype=float, device="cpu"))
    pts = b["points"].numpy().copy()
    with UsdCache(tmp_path / "i.usdc") as cache:
        tracks = [SkelTrack(cache.stage, skel, skin, name=f"R{i}") for i in range(3)]
        for i, tr in enumerate(tracks):
            tr.write_rig(0, b, instance=i)
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "i.usdc"))
    for i in range(3):
        np.testing.assert_allclose(_usdskel_points(stage, f"/World/R{i}/Mesh", 0), pts[i], atol=2e-6)


def test_host_dofs_and_device_buffers_write_the_same_samples(tmp_path):
    skel, skin = _small_rig()
    x = _inputs(skel, 1, seed=2)[0]
    D = skel.num_dofs
    with UsdCache(tmp_path / "h.usda") as cache:
        host = SkelTrack(cache.stage, skel, skin, name="Host")
        dev = SkelTrack(cache.stage, skel, skin, name="Dev")
        host.write(0, x[:D], x[D:])
        dev.write_rig(0, Rig(skel, skin).evaluate_device(wp.array(x[None], dtype=float, device="cpu")))
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "h.usda"))
    for attr in ("translations", "rotations", "blendShapeWeights"):
        a = np.asarray(stage.GetPrimAtPath("/World/Host/Anim").GetAttribute(attr).Get(0))
        b = np.asarray(stage.GetPrimAtPath("/World/Dev/Anim").GetAttribute(attr).Get(0))
        np.testing.assert_array_equal(a, b)
    scales = stage.GetPrimAtPath("/World/Host/Anim").GetAttribute("scales")
    assert scales.GetNumTimeSamples() == 0 and np.all(np.asarray(scales.Get()) == 1)  # once, not per frame


def test_joint_samples_are_the_local_matrices_translations_and_rotations(tmp_path):
    skel, _ = _small_rig()
    d = _inputs(skel, 1, seed=3)[:, : skel.num_dofs]
    local = skel.fk_local(d)[0]
    with UsdCache(tmp_path / "q.usda") as cache:
        SkelTrack(cache.stage, skel, name="Q").write(0, d[0])
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "q.usda"))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Q/Anim"))
    t = np.asarray(anim.GetTranslationsAttr().Get(0))
    q = np.asarray(anim.GetRotationsAttr().Get(0))  # (i, j, k, real)
    np.testing.assert_allclose(t, local[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    x, y, z, w = q.T
    R = np.stack(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    ).transpose(2, 0, 1)
    np.testing.assert_allclose(R, local[:, :3, :3], atol=2e-6)


@pytest.mark.parametrize("instanced", [False, True])
def test_a_crowd_written_from_device_local_matrices_matches_the_rig_in_one_copy_per_frame(
    tmp_path, monkeypatch, instanced
):
    skel, skin = _small_rig()
    n = 5
    rig = Rig(skel, skin)
    x = _inputs(skel, n, seed=4)
    x[:, -1] = 0.0  # the crowd's characters share the prototype's (zero) blend-shape weights
    b = rig.evaluate_device(wp.array(x, dtype=float, device="cpu"))
    expect = b["points"].numpy().copy()
    with UsdCache(tmp_path / "crowd.usdc") as cache:
        crowd = CrowdTrack(cache.stage, skel, skin, n, name="r", prototype="/_proto/R", instanced=instanced)
        spy = _Transfers(monkeypatch)
        crowd.write(0, b["local"])
        monkeypatch.undo()
        assert spy.count == COPIES_PER_FRAME and b["local"].ptr not in spy.pulled
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "crowd.usdc"))
    assert stage.GetPrimAtPath("/World/Crowd/r_0003").IsInstance() == instanced
    size = np.linalg.norm(np.ptp(skin.rest_points, axis=0))
    for i in range(n):
        got = _usdskel_points(stage, f"/World/Crowd/r_{i:04d}/Mesh", 0)
        assert np.abs(got - expect[i]).max() / size < 1e-5


def test_a_mesh_track_writes_device_points_and_normals_of_every_instance_in_one_copy(tmp_path, monkeypatch):
    skel, skin = _small_rig()
    b = Rig(skel, skin).evaluate_device(wp.array(_inputs(skel, 3, seed=5), dtype=float, device="cpu"))
    V, T = skin.num_vertices, skin.triangles
    faces = (T[None] + V * np.arange(3)[:, None, None]).reshape(-1)
    with UsdCache(tmp_path / "m.usda") as cache:
        mesh = MeshTrack(cache.stage, "/World/M", [3] * (3 * len(T)), faces)
        spy = _Transfers(monkeypatch)
        mesh.write(0, b["points"], b["normals"])
        monkeypatch.undo()
        assert spy.count == COPIES_PER_FRAME
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "m.usda"))
    m = UsdGeom.Mesh(stage.GetPrimAtPath("/World/M"))
    np.testing.assert_array_equal(np.asarray(m.GetPointsAttr().Get(0)), b["points"].numpy().reshape(-1, 3))
    np.testing.assert_array_equal(np.asarray(m.GetNormalsAttr().Get(0)), b["normals"].numpy().reshape(-1, 3))
    lo, hi = np.asarray(m.GetExtentAttr().Get(0))
    np.testing.assert_allclose(
        [lo, hi], [b["points"].numpy().reshape(-1, 3).min(0), b["points"].numpy().reshape(-1, 3).max(0)]
    )


def test_a_non_finite_device_pose_is_refused_naming_the_character(tmp_path):
    from warpanim.errors import SimulationError

    skel, skin = _small_rig()
    x = _inputs(skel, 3, seed=6)
    x[1, 0] = math.nan
    b = Rig(skel, skin).evaluate_device(wp.array(x, dtype=float, device="cpu"))
    with UsdCache(tmp_path / "nan.usda") as cache:
        crowd = CrowdTrack(cache.stage, skel, skin, 3, name="r", prototype="/_proto/R")
        with pytest.raises(SimulationError, match=r"/World/Crowd/r_0001: frame 7: translations\[0\] is not finite"):
            crowd.write(7, b["local"])


def test_the_host_block_refuses_arrays_of_the_wrong_shape_or_rows():
    from warpanim.errors import ValidationError
    from warpanim.io.staging import JointSamples, Vec3Rows

    block = HostBlock("cpu")
    local = wp.zeros((2, 3), dtype=wp.mat44, device="cpu")
    with pytest.raises(ValidationError, match=r"local: rows 1\.\.2 but the array has 2"):
        block.gather([JointSamples(local, 1, 2)])
    with pytest.raises(ValidationError, match="points: expected a 2-d Warp array of vec3"):
        block.gather([Vec3Rows(local)])
    assert block.copies == 0
