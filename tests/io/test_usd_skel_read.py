"""Reading UsdSkel characters other tools wrote, checked against UsdSkel's own skinning.

Every case authors its stage with usd-core, reads it with warpanim
(``read_usd_skins`` / ``read_usd_skel`` + ``read_usd_anim``), plays it with
warpanim's FK and skinning kernels, and compares the points with
``SkinningQuery.ComputeSkinnedPoints`` given the skeleton query's skinning
transforms, taken to the stage by the skeleton's local-to-world, the up axis
and metersPerUnit: max error under 1e-5 of the model size at several times.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

from warpanim.io.usd_anim import read_usd_anim  # noqa: E402
from warpanim.io.usd_skel import read_usd_skel  # noqa: E402
from warpanim.io.usd_skel_read import read_usd_skins, stage_frame  # noqa: E402

TIMES = (0.0, 3.0, 6.5, 10.0, 14.25)  # time codes, some between samples
FPS = 24.0


# -- authoring -----------------------------------------------------------------------
def _m(rot_deg=(0, 0, 0), t=(0, 0, 0), s=1.0) -> Gf.Matrix4d:
    r = Gf.Rotation(Gf.Vec3d(1, 0, 0), rot_deg[0]) * Gf.Rotation(Gf.Vec3d(0, 1, 0), rot_deg[1])
    r = r * Gf.Rotation(Gf.Vec3d(0, 0, 1), rot_deg[2])
    m = Gf.Matrix4d().SetScale(s) * Gf.Matrix4d().SetRotate(r)
    return m.SetTranslateOnly(Gf.Vec3d(*t))


def _q(rot_deg) -> Gf.Quatf:
    return Gf.Quatf(_m(rot_deg).ExtractRotationQuat())


def _grid(nx=4, ny=6, size=(1.0, 3.0), quads=True, ngon=False):
    """A tube-ish sheet of quads (or one n-gon cap) along +Y: points, counts, indices."""
    xs = np.linspace(-size[0] / 2, size[0] / 2, nx)
    ys = np.linspace(0, size[1], ny)
    pts = np.array([(x, y, 0.1 * x * x) for y in ys for x in xs])
    counts, idx = [], []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = j * nx + i
            if quads:
                counts.append(4)
                idx += [a, a + 1, a + nx + 1, a + nx]
            else:
                counts += [3, 3]
                idx += [a, a + 1, a + nx + 1, a, a + nx + 1, a + nx]
    if ngon:  # a pentagon fan over the first row, plus the top row as one n-gon
        counts.append(nx)
        idx += list(range((ny - 1) * nx, ny * nx))[::-1]
    return pts, counts, idx


class Char:
    """A SkelRoot with one Skeleton, meshes and an animation, authored through UsdSkel's API."""

    def __init__(self, path, up="Y", mpu=1.0):
        self.path = str(path)
        self.stage = Usd.Stage.CreateNew(self.path)
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.z if up == "Z" else UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(self.stage, mpu)
        self.stage.SetTimeCodesPerSecond(FPS)
        self.stage.SetStartTimeCode(0)
        self.stage.SetEndTimeCode(14)

    def root(self, path="/Char", xform=None):
        r = UsdSkel.Root.Define(self.stage, path)
        if xform is not None:
            UsdGeom.Xformable(r).AddTransformOp().Set(xform)
        return r

    def skeleton(self, path, joints, rest, xform=None, bind=None):
        sk = UsdSkel.Skeleton.Define(self.stage, path)
        sk.CreateJointsAttr(joints)
        rest = Vt.Matrix4dArray(rest)
        sk.CreateRestTransformsAttr(rest)
        if bind is None:  # world binds = rest composed down the chain
            topo = UsdSkel.Topology(joints)
            bind = UsdSkel.ConcatJointTransforms(topo, rest)
        sk.CreateBindTransformsAttr(Vt.Matrix4dArray(bind))
        if xform is not None:
            UsdGeom.Xformable(sk).AddTransformOp().Set(xform)
        return sk

    def mesh(self, path, skel, pts, counts, idx, ji, jw, k, *, joints=None, gbt=None, constant=False, normals=None):
        m = UsdGeom.Mesh.Define(self.stage, path)
        m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(pts, np.float32)))
        m.CreateFaceVertexCountsAttr(counts)
        m.CreateFaceVertexIndicesAttr(idx)
        if normals is not None:
            m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(normals[0], np.float32)))
            m.SetNormalsInterpolation(normals[1])
        b = UsdSkel.BindingAPI.Apply(m.GetPrim())
        if skel is not None:
            b.CreateSkeletonRel().SetTargets([skel.GetPath()])
        interp = UsdGeom.Tokens.constant if constant else UsdGeom.Tokens.vertex
        b.CreateJointIndicesPrimvar(constant, k).Set(Vt.IntArray([int(x) for x in np.ravel(ji)]))
        b.CreateJointWeightsPrimvar(constant, k).Set(Vt.FloatArray([float(x) for x in np.ravel(jw)]))
        assert b.GetJointIndicesPrimvar().GetInterpolation() == interp
        if joints is not None:
            b.CreateJointsAttr(joints)
        if gbt is not None:
            b.CreateGeomBindTransformAttr(gbt)
        return m

    def anim(self, path, skel, joints, keys):
        """``keys``: {time: (translations, rotations_deg, scales)}, any None left out."""
        a = UsdSkel.Animation.Define(self.stage, path)
        a.CreateJointsAttr(joints)
        ta, ra, sa = a.CreateTranslationsAttr(), a.CreateRotationsAttr(), a.CreateScalesAttr()
        for t, (tr, rot, sc) in keys.items():
            if tr is not None:
                ta.Set(Vt.Vec3fArray([Gf.Vec3f(*v) for v in tr]), t)
            if rot is not None:
                ra.Set(Vt.QuatfArray([_q(r) for r in rot]), t)
            sa.Set(Vt.Vec3hArray([Gf.Vec3h(*v) for v in (sc or [(1, 1, 1)] * len(joints))]), t)
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([a.GetPath()])
        return a

    def save(self):
        self.stage.GetRootLayer().Save()
        return self.path


def usdskel_points(path, mesh_path, tc) -> np.ndarray:
    """UsdSkel's skinned points of ``mesh_path`` at time code ``tc``, in warpanim's stage frame."""
    stage = Usd.Stage.Open(path)
    cache = UsdSkel.Cache()
    prim = stage.GetPrimAtPath(mesh_path)
    root = UsdSkel.Root.Find(prim)
    cache.Populate(root, Usd.TraverseInstanceProxies())
    for binding in cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies()):
        for sq in binding.GetSkinningTargets():
            if sq.GetPrim().GetPath() != prim.GetPath():
                continue
            skq = cache.GetSkelQuery(binding.GetSkeleton())
            xf = skq.ComputeSkinningTransforms(tc)
            pts = UsdGeom.Mesh(prim).GetPointsAttr().Get(tc)
            pts = Vt.Vec3fArray(pts)
            assert sq.ComputeSkinnedPoints(xf, pts, tc)
            world = UsdGeom.Xformable(binding.GetSkeleton().GetPrim()).ComputeLocalToWorldTransform(tc)
            p = np.array(pts, dtype=np.float64)
            w = stage_frame(stage) @ np.array(world).T
            return p @ w[:3, :3].T + w[:3, 3]
    raise AssertionError(f"{mesh_path} not skinned")


def max_error(path, binding=None, times=TIMES, mesh=None) -> tuple[float, float]:
    """Max distance between warpanim and UsdSkel over ``times``, and the model size (stage frame)."""
    if binding is None:
        binding = next(b for b in read_usd_skins(path, device="cpu") if mesh is None or b.mesh_path == mesh)
    clip = read_usd_anim(path, binding.skeleton)
    dofs = clip.evaluate(np.asarray(times) / FPS)
    pts, _ = binding.skin.deform(binding.skeleton.fk(dofs))
    err, size = 0.0, 0.0
    for n, tc in enumerate(times):
        ref = usdskel_points(path, binding.mesh_path, tc)
        size = max(size, float(np.ptp(ref, axis=0).max()))
        err = max(err, float(np.abs(pts[n] - ref[binding.point_index]).max()))
    return err, size


def _chain(n=3, length=1.0):
    joints = ["Hips"] + ["/".join(["Hips"] + [f"J{i}" for i in range(1, k + 1)]) for k in range(1, n)]
    return joints


def _weights(pts, n, length):
    """Each point between two consecutive joints of a +Y chain, linear weights (k=2)."""
    y = np.clip(pts[:, 1] / length, 0, n - 1 - 1e-9)
    a = np.floor(y).astype(int)
    f = y - a
    ji = np.stack([a, np.minimum(a + 1, n - 1)], 1)
    jw = np.stack([1 - f, f], 1)
    return ji, jw


def _standard(tmp_path, name="c.usda", up="Y", mpu=1.0, root_xf=None, skel_xf=None, **mesh_kw):
    """Three-joint chain with rest rotations, quads, animated rotations and translations."""
    c = Char(tmp_path / name, up, mpu)
    c.root("/Char", root_xf)
    joints = _chain(3)
    rest = [_m((0, 0, 10), (0.2, 0, 0.1)), _m((15, 0, -10), (0, 1.0, 0)), _m((0, 30, 5), (0, 1.0, 0))]
    sk = c.skeleton("/Char/Skel", joints, rest, skel_xf)
    pts, counts, idx = _grid(ny=7, size=(1.0, 3.0), ngon=mesh_kw.pop("ngon", False))
    ji, jw = _weights(pts, 3, 1.0)
    c.mesh("/Char/Body", sk, pts, counts, idx, ji, jw, 2, **mesh_kw)
    keys = {
        0: ([(0.2, 0, 0.1), (0, 1, 0), (0, 1, 0)], [(0, 0, 10), (15, 0, -10), (0, 30, 5)], None),
        5: ([(0.4, 0.1, 0.1), (0, 1.2, 0), (0, 1, 0)], [(20, 10, 10), (40, -20, -10), (0, 60, 45)], None),
        12: ([(0.1, 0.3, 0.0), (0, 1, 0.3), (0, 0.8, 0)], [(-30, 50, 0), (80, 0, 10), (10, -70, 5)], None),
    }
    c.anim("/Char/Skel/Anim", sk, joints, keys)
    return c.save()


# -- cases ---------------------------------------------------------------------------
def test_quads_with_rest_rotations_match_usdskel(tmp_path):
    err, size = max_error(_standard(tmp_path))
    assert err < 1e-5 * size, (err, size)


def test_ngons_are_fan_triangulated_with_a_face_map(tmp_path):
    path = _standard(tmp_path, ngon=True)
    (b,) = read_usd_skins(path, device="cpu")
    stage = Usd.Stage.Open(path)
    counts = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Body")).GetFaceVertexCountsAttr().Get())
    assert len(b.skin.triangles) == int((counts - 2).sum())
    assert np.array_equal(np.bincount(b.face_index), counts - 2)
    err, size = max_error(path, b)
    assert err < 1e-5 * size


def test_rest_pose_dofs_give_usdskel_rest_pose(tmp_path):
    path = _standard(tmp_path)
    skel, skin = read_usd_skel(path, device="cpu")
    stage = Usd.Stage.Open(path)
    cache = UsdSkel.Cache()
    q = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Char/Skel")))
    ref = np.array([np.array(m).T for m in q.ComputeJointSkelTransforms(Usd.TimeCode.Default(), True)])
    got = skel.fk(skel.pose_dofs())[0]
    assert np.abs(got - ref).max() < 1e-5


def test_skeleton_and_root_transforms_with_scale_half_match_usdskel(tmp_path):
    root_xf = _m((0, 25, 0), (1.0, 0.5, -2.0), 0.5)
    skel_xf = _m((10, 0, 0), (0.0, 0.3, 0.0))
    err, size = max_error(_standard(tmp_path, root_xf=root_xf, skel_xf=skel_xf))
    assert err < 1e-5 * size, (err, size)


@pytest.mark.parametrize(("up", "mpu"), [("Z", 1.0), ("Y", 0.01), ("Z", 0.01)])
def test_z_up_and_centimetre_stages_come_out_y_up_in_metres(tmp_path, up, mpu):
    path = _standard(tmp_path, up=up, mpu=mpu)
    err, size = max_error(path)
    assert err < 1e-5 * size, (err, size)
    (b,) = read_usd_skins(path, device="cpu")
    ref, _ = read_usd_skins(_standard(tmp_path, name="y.usda"), device="cpu")[0].skin.deform(
        read_usd_skins(_standard(tmp_path, name="y2.usda"), device="cpu")[0].skeleton.fk(
            read_usd_skins(_standard(tmp_path, name="y3.usda"), device="cpu")[0].skeleton.pose_dofs()
        )
    )
    got, _ = b.skin.deform(b.skeleton.fk(b.skeleton.pose_dofs()))
    # the Y-up metre version of the same numbers: rotate Z-up to Y-up, scale by mpu
    rot = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]) if up == "Z" else np.eye(3)
    assert np.abs(got - mpu * ref @ rot.T).max() < 1e-6


def test_geom_bind_transform_is_applied(tmp_path):
    err, size = max_error(_standard(tmp_path, gbt=_m((0, 0, 30), (0.3, -0.2, 0.1), 1.5)))
    assert err < 1e-5 * size, (err, size)


def test_face_varying_normals_are_carried_per_corner(tmp_path):
    pts, counts, idx = _grid(ny=7, size=(1.0, 3.0))
    rng = np.random.default_rng(3)
    fv = rng.normal(size=(len(idx), 3))
    fv /= np.linalg.norm(fv, axis=1, keepdims=True)
    path = _standard(tmp_path, normals=(fv, UsdGeom.Tokens.faceVarying))
    (b,) = read_usd_skins(path, device="cpu")
    assert b.skin.num_vertices == len(idx)  # every corner its own normal
    # each triangle corner carries the authored normal of its face corner (rest pose: rotation only)
    tri_corner_normals = b.skin.rest_normals[b.skin.triangles]
    from warpanim.io.usd_skel_read import _triangulate

    corners, _ = _triangulate(np.asarray(counts), False)
    assert np.abs(tri_corner_normals - fv[corners]).max() < 1e-6
    err, size = max_error(path, b)
    assert err < 1e-5 * size


def test_uniform_normals_split_vertices_per_face(tmp_path):
    pts, counts, idx = _grid(ny=7, size=(1.0, 3.0))
    un = np.tile([[0.0, 0.0, 1.0]], (len(counts), 1)) * np.arange(1, len(counts) + 1)[:, None]
    un /= np.linalg.norm(un, axis=1, keepdims=True)
    un[::2] = [1.0, 0.0, 0.0]
    path = _standard(tmp_path, normals=(un, UsdGeom.Tokens.uniform))
    (b,) = read_usd_skins(path, device="cpu")
    from warpanim.io.usd_skel_read import _triangulate

    corners, face = _triangulate(np.asarray(counts), False)
    assert np.abs(b.skin.rest_normals[b.skin.triangles] - un[face][:, None, :]).max() < 1e-6


def test_two_meshes_share_one_skeleton(tmp_path):
    c = Char(tmp_path / "two.usda")
    c.root()
    joints = _chain(3)
    rest = [_m((0, 0, 10), (0.2, 0, 0.1)), _m((15, 0, -10), (0, 1.0, 0)), _m((0, 30, 5), (0, 1.0, 0))]
    sk = c.skeleton("/Char/Skel", joints, rest)
    for name, dx in (("A", 0.0), ("B", 2.0)):
        pts, counts, idx = _grid(ny=7, size=(1.0, 3.0))
        ji, jw = _weights(pts, 3, 1.0)
        c.mesh(f"/Char/{name}", sk, pts + [dx, 0, 0], counts, idx, ji, jw, 2)
    tr = [(0.2, 0, 0.1), (0, 1, 0), (0, 1, 0)]
    keys = {
        0: (tr, [(0, 0, 10), (15, 0, -10), (0, 30, 5)], None),
        10: (tr, [(0, 0, 60), (15, 40, -10), (0, 0, 5)], None),
    }
    c.anim("/Char/Skel/Anim", sk, joints, keys)
    path = c.save()
    bs = read_usd_skins(path, device="cpu")
    assert [b.mesh_path for b in bs] == ["/Char/A", "/Char/B"]
    assert bs[0].skeleton is bs[1].skeleton
    for b in bs:
        err, size = max_error(path, b)
        assert err < 1e-5 * size, (b.mesh_path, err)
    skel, skin = read_usd_skel(path, device="cpu", mesh="/Char/B")
    assert np.allclose(skin.rest_points, bs[1].skin.rest_points)


def _two_skeletons(tmp_path):
    """Two characters; the second skeleton is authored first, and bindings are inherited from the root."""
    c = Char(tmp_path / "twoskel.usda")
    joints = _chain(3)
    for name, dx, bend in (("Second", 3.0, 70), ("First", 0.0, -40)):
        c.root(f"/{name}")
        rest = [_m((0, 0, 0), (dx, 0, 0)), _m((0, 0, 0), (0, 1.0, 0)), _m((0, 0, 0), (0, 1.0, 0))]
        sk = c.skeleton(f"/{name}/Skel", joints, rest)
        UsdSkel.BindingAPI.Apply(c.stage.GetPrimAtPath(f"/{name}")).CreateSkeletonRel().SetTargets([sk.GetPath()])
        pts, counts, idx = _grid(ny=7, size=(1.0, 3.0))
        ji, jw = _weights(pts, 3, 1.0)
        UsdGeom.Xform.Define(c.stage, f"/{name}/Geo")  # UsdSkel prunes non-imageable prims
        c.mesh(f"/{name}/Geo/Body", None, pts + [dx, 0, 0], counts, idx, ji, jw, 2)
        tr = [(dx, 0, 0), (0, 1, 0), (0, 1, 0)]
        c.anim(f"/{name}/Anim", sk, joints, {0: (tr, [(0, 0, 0)] * 3, None), 12: (tr, [(0, 0, bend)] * 3, None)})
    return c.save()


def test_each_mesh_gets_the_skeleton_it_binds_through_inherited_bindings(tmp_path):
    path = _two_skeletons(tmp_path)
    bs = read_usd_skins(path, device="cpu")
    assert {b.mesh_path: b.skeleton_path for b in bs} == {
        "/Second/Geo/Body": "/Second/Skel",
        "/First/Geo/Body": "/First/Skel",
    }
    for b in bs:
        err, size = max_error(path, b)
        assert err < 1e-5 * size, (b.mesh_path, err)


def test_an_animation_usdskel_ignores_plays_the_rest_pose_with_a_warning(tmp_path):
    c = Char(tmp_path / "notr.usda")
    c.root()
    joints = _chain(3)
    rest = [_m((0, 0, 10), (0.2, 0, 0.1)), _m((15, 0, -10), (0, 1.0, 0)), _m((0, 30, 5), (0, 1.0, 0))]
    sk = c.skeleton("/Char/Skel", joints, rest)
    pts, counts, idx = _grid(ny=7, size=(1.0, 3.0))
    ji, jw = _weights(pts, 3, 1.0)
    c.mesh("/Char/Body", sk, pts, counts, idx, ji, jw, 2)
    c.anim("/Char/Skel/Anim", sk, joints, {0: (None, [(0, 0, 60)] * 3, None)})  # no translations
    path = c.save()
    with pytest.warns(UserWarning, match="UsdSkel ignores it"):
        err, size = max_error(path)
    assert err < 1e-5 * size


def _star(tmp_path, name, *, mesh_joints=None, anim_joints=None, keys=None, constant=False, leaf="Mid"):
    """Hips with two arms of two joints each whose leaves share one name (``Mid``)."""
    c = Char(tmp_path / name)
    c.root()
    joints = ["Hips", "Hips/L", f"Hips/L/{leaf}", "Hips/R", f"Hips/R/{leaf}"]
    rest = [
        _m((0, 0, 0), (0, 1, 0)),
        _m((0, 0, 90), (0.3, 0, 0)),
        _m((10, 0, 0), (0, 1, 0)),
        _m((0, 0, -90), (-0.3, 0, 0)),
        _m((-10, 0, 0), (0, 1, 0)),
    ]
    sk = c.skeleton("/Char/Skel", joints, rest)
    pts, counts, idx = _grid(nx=9, ny=4, size=(3.0, 0.6))
    pts = pts + [0, 0.7, 0]
    side = np.where(pts[:, 0] > 0, 1, 3)
    far = np.clip((np.abs(pts[:, 0]) - 0.3) / 1.0, 0, 1)
    ji = np.stack([side, side + 1], 1)
    jw = np.stack([1 - far, far], 1)
    order = None
    if mesh_joints is not None:  # the mesh names its own joint order
        order = [joints[j] for j in mesh_joints]
        inv = {j: k for k, j in enumerate(mesh_joints)}
        ji = np.vectorize(inv.__getitem__)(ji)
    if constant:
        c.mesh("/Char/Body", sk, pts, counts, idx, [1, 2], [0.3, 0.7], 2, joints=order, constant=True)
    else:
        c.mesh("/Char/Body", sk, pts, counts, idx, ji, jw, 2, joints=order)
    aj = [joints[j] for j in (anim_joints or range(5))]
    c.anim("/Char/Skel/Anim", sk, aj, keys)
    return c.save()


def _star_keys(n, pitch=60):
    rots = [(0, 0, 0), (0, 0, 90), (10, 0, 0), (0, 0, -90), (-10, 0, 0)][:n]
    tr = [(0, 1, 0), (0.3, 0, 0), (0, 1, 0), (-0.3, 0, 0), (0, 1, 0)][:n]
    bent = [(0, 30, 0), (0, pitch, 90), (40, 0, 20), (30, 0, -90), (-10, 45, 0)][:n]
    return {0: (tr, rots, None), 8: (tr, bent, None), 14: ([(x, y + 0.2, z) for x, y, z in tr], rots, None)}


def test_repeated_leaf_names_are_read_and_played(tmp_path):
    path = _star(tmp_path, "leaf.usda", keys=_star_keys(5))
    skel, _ = read_usd_skel(path, device="cpu")
    assert skel.original_names.count("Mid") == 2
    err, size = max_error(path)
    assert err < 1e-5 * size, (err, size)


def test_mesh_joint_order_subset_is_remapped(tmp_path):
    path = _star(tmp_path, "subset.usda", mesh_joints=[4, 3, 2, 1], keys=_star_keys(5))
    err, size = max_error(path)
    assert err < 1e-5 * size, (err, size)


def test_animation_of_a_joint_subset_leaves_the_rest_at_rest(tmp_path):
    keys = _star_keys(5)
    sub = [3, 1, 0]  # out of order, arms' leaves unanimated
    keys = {t: ([v[0][j] for j in sub], [v[1][j] for j in sub], None) for t, v in keys.items()}
    path = _star(tmp_path, "animsub.usda", anim_joints=sub, keys=keys)
    err, size = max_error(path)
    assert err < 1e-5 * size, (err, size)


def test_constant_rigid_influences_are_expanded_to_every_point(tmp_path):
    path = _star(tmp_path, "rigid.usda", constant=True, keys=_star_keys(5))
    (b,) = read_usd_skins(path, device="cpu")
    assert np.allclose(b.skin.joint_weights[:, :2], [0.3, 0.7], atol=1e-6)
    err, size = max_error(path, b)
    assert err < 1e-5 * size, (err, size)


def test_a_90_degree_pitch_keeps_roll_and_yaw(tmp_path):
    path = _star(tmp_path, "pitch.usda", keys=_star_keys(5, pitch=90))
    err, size = max_error(path, times=(0.0, 8.0, 9.0))
    assert err < 1e-5 * size, (err, size)
    # exactly on the gimbal-locked sample too, for every joint
    (b,) = read_usd_skins(path, device="cpu")
    clip = read_usd_anim(path, b.skeleton)
    stage = Usd.Stage.Open(path)
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Char")), Usd.TraverseInstanceProxies())
    q = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Char/Skel")))
    ref = np.array([np.array(m).T for m in q.ComputeJointSkelTransforms(8.0)])
    got = b.skeleton.fk(clip.evaluate([8.0 / FPS]))[0]
    assert np.abs(got - ref).max() < 1e-5


def test_sparse_samples_interpolate_as_usdskel(tmp_path):
    """Translations and rotations keyed at different, uneven time codes; slerp between."""
    c = Char(tmp_path / "sparse.usda")
    c.root()
    joints = _chain(3)
    rest = [_m((0, 0, 0), (0, 0, 0)), _m((0, 0, 0), (0, 1.0, 0)), _m((0, 0, 0), (0, 1.0, 0))]
    sk = c.skeleton("/Char/Skel", joints, rest)
    pts, counts, idx = _grid(ny=7, size=(1.0, 3.0))
    ji, jw = _weights(pts, 3, 1.0)
    c.mesh("/Char/Body", sk, pts, counts, idx, ji, jw, 2)
    a = UsdSkel.Animation.Define(c.stage, "/Char/Skel/Anim")
    a.CreateJointsAttr(joints)
    for t, tr in ((2.0, [(0, 0, 0), (0, 1, 0), (0, 1, 0)]), (11.0, [(0.5, 0.2, 0), (0, 1.5, 0), (0, 0.7, 0.2)])):
        a.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*v) for v in tr]), t)
    for t, rot in ((0.0, [(0, 0, 0)] * 3), (4.5, [(0, 0, 170), (80, 0, 0), (0, 100, 0)]), (13.0, [(0, 0, -170)] * 3)):
        a.CreateRotationsAttr().Set(Vt.QuatfArray([_q(r) for r in rot]), t)
    a.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * 3))
    UsdSkel.BindingAPI.Apply(sk.GetPrim()).CreateAnimationSourceRel().SetTargets([a.GetPath()])
    path = c.save()
    err, size = max_error(path, times=(-1.0, 1.0, 3.3, 4.5, 7.0, 9.25, 12.0, 16.0))
    assert err < 1e-5 * size, (err, size)
    clip = read_usd_anim(path, read_usd_skins(path, device="cpu")[0].skeleton)
    assert clip.range == (0.0, 13.0 / FPS)


def test_keyed_joint_scale_warns_naming_the_animation(tmp_path):
    keys = _star_keys(5)
    keys[8] = (keys[8][0], keys[8][1], [(1, 1, 1), (1, 2, 0.5), (1, 1, 1), (1, 1, 1), (1, 1, 1)])
    path = _star(tmp_path, "scale.usda", keys=keys)
    (b,) = read_usd_skins(path, device="cpu")
    with pytest.warns(UserWarning, match="/Char/Skel/Anim: joint scales are not supported by DOFs"):
        clip = read_usd_anim(path, b.skeleton)
    # the clip's own joint matrices keep the scales: exact UsdSkel skinning through skin.deform
    times = (0.0, 5.0, 8.0, 11.0)
    pts, _ = b.skin.deform(clip.world_matrices(np.asarray(times) / FPS))
    for n, tc in enumerate(times):
        ref = usdskel_points(path, b.mesh_path, tc)
        size = float(np.ptp(ref, axis=0).max())
        assert np.abs(pts[n] - ref[b.point_index]).max() < 1e-5 * size, tc


def test_world_matrices_equal_fk_of_the_dofs_without_scales(tmp_path):
    path = _standard(tmp_path, root_xf=_m((0, 25, 0), (1.0, 0.5, -2.0), 0.5), up="Z", mpu=0.01)
    (b,) = read_usd_skins(path, device="cpu")
    clip = read_usd_anim(path, b.skeleton)
    t = np.array([0.0, 4.0, 9.5]) / FPS
    assert np.abs(clip.world_matrices(t) - b.skeleton.fk(clip.evaluate(t))).max() < 1e-5


def test_dual_quaternion_skinning_matches_usdskel(tmp_path):
    path = _standard(tmp_path)
    stage = Usd.Stage.Open(path)
    UsdSkel.BindingAPI(stage.GetPrimAtPath("/Char/Body")).CreateSkinningMethodAttr("dualQuaternion")
    stage.GetRootLayer().Save()
    (b,) = read_usd_skins(path, device="cpu")
    assert b.skin.skinning_method == "dualQuaternion"
    err, size = max_error(path, b)
    assert err < 1e-5 * size, (err, size)
    # and it is not linear blending: the same file skinned linearly differs visibly
    lin = read_usd_skins(_standard(tmp_path, name="lin.usda"), device="cpu")[0]
    dofs = read_usd_anim(path, b.skeleton).evaluate([12.0 / FPS])
    p_dq, _ = b.skin.deform(b.skeleton.fk(dofs))
    p_lin, _ = lin.skin.deform(lin.skeleton.fk(dofs))
    assert np.abs(p_dq - p_lin).max() > 1e-3 * size


def baked_points(path, mesh_path, times) -> np.ndarray:
    """``UsdSkel.BakeSkinning`` on a copy of the stage: the mesh's world points per time, stage frame."""
    stage = Usd.Stage.Open(path)
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(stage.GetRootLayer())
    copy = Usd.Stage.Open(layer)
    assert UsdSkel.BakeSkinning(copy.Traverse(), Gf.Interval(min(times), max(times)))
    mesh = UsdGeom.Mesh(copy.GetPrimAtPath(mesh_path))
    out = []
    for tc in times:
        p = np.array(mesh.GetPointsAttr().Get(tc), dtype=np.float64)
        w = stage_frame(copy) @ np.array(mesh.ComputeLocalToWorldTransform(tc)).T
        out.append(p @ w[:3, :3].T + w[:3, 3])
    return np.array(out)


def test_blend_shapes_with_inbetweens_normal_offsets_and_animated_weights_match_bake_skinning(tmp_path):
    path = _standard(tmp_path)
    stage = Usd.Stage.Open(path)
    mesh = stage.GetPrimAtPath("/Char/Body")
    n = len(UsdGeom.Mesh(mesh).GetPointsAttr().Get())
    rng = np.random.default_rng(5)
    names = ["Smile", "Bulge"]
    for k, name in enumerate(names):
        shape = UsdSkel.BlendShape.Define(stage, f"/Char/Body/{name}")
        idx = np.arange(0, n, 2 + k)  # sparse point indices
        shape.CreatePointIndicesAttr(Vt.IntArray([int(i) for i in idx]))
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(rng.normal(0, 0.2, (len(idx), 3)).astype(np.float32)))
        shape.CreateNormalOffsetsAttr(Vt.Vec3fArray.FromNumpy(rng.normal(0, 0.1, (len(idx), 3)).astype(np.float32)))
        if k == 0:  # two inbetweens, authored out of order
            for w in (0.7, 0.3):
                ib = shape.CreateInbetween(f"ib{int(w * 10)}")
                ib.SetWeight(w)
                ib.SetOffsets(Vt.Vec3fArray.FromNumpy(rng.normal(0, 0.3, (len(idx), 3)).astype(np.float32)))
    b = UsdSkel.BindingAPI(mesh)
    b.CreateBlendShapesAttr(names)
    b.CreateBlendShapeTargetsRel().SetTargets([Sdf.Path(f"/Char/Body/{x}") for x in names])
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Char/Skel/Anim"))
    anim.CreateBlendShapesAttr(["Bulge", "Smile"])  # the animation's own order
    for t, w in ((0, (0.0, 0.0)), (6, (0.5, 0.2)), (12, (1.0, 0.9))):
        anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray(list(w)), t)
    stage.GetRootLayer().Save()

    (bd,) = read_usd_skins(path, device="cpu")
    assert bd.skin.num_morphs == 4  # Smile: two inbetweens and the target; Bulge
    clip = read_usd_anim(path, bd.skeleton)
    times = (0.0, 3.0, 5.0, 9.0, 12.0)
    sec = np.asarray(times) / FPS
    pts, _ = bd.skin.deform(bd.skeleton.fk(clip.evaluate(sec)), bd.morph_weights(clip, sec))
    ref = baked_points(path, "/Char/Body", times)
    size = float(np.ptp(ref[0], axis=0).max())
    err = float(np.abs(pts - ref[:, bd.point_index]).max())
    assert err < 1e-5 * size, (err, size)
    # the inbetweens matter: without them (target only) the error is visible
    assert np.abs(bd.morph_weights(clip, sec)[:, :2]).max() > 0.2


def test_instanced_characters_are_each_read_in_place(tmp_path):
    proto = _standard(tmp_path, name="proto.usda")
    c = Char(tmp_path / "crowd.usda")
    for k, xf in enumerate((_m((0, 0, 0), (-2, 0, 0)), _m((0, 90, 0), (3, 0, 1), 0.5))):
        UsdGeom.Xform.Define(c.stage, "/World")
        x = c.stage.DefinePrim(f"/World/C{k}")  # typed by the reference: a SkelRoot
        x.GetReferences().AddReference(proto, "/Char")
        UsdGeom.Xformable(x).AddTransformOp().Set(xf)
        x.SetInstanceable(True)
    path = c.save()
    bs = read_usd_skins(path, device="cpu")
    assert [b.mesh_path for b in bs] == ["/World/C0/Body", "/World/C1/Body"]
    assert bs[0].skeleton is not bs[1].skeleton
    for b in bs:
        err, size = max_error(path, b)
        assert err < 1e-5 * size, (b.mesh_path, err)


def test_a_skeleton_no_mesh_binds_reads_as_skeleton_alone(tmp_path):
    c = Char(tmp_path / "bare.usda")
    c.root()
    rest = [_m((0, 0, 10), (0.2, 0, 0.1)), _m((15, 0, -10), (0, 1.0, 0)), _m((0, 30, 5), (0, 1.0, 0))]
    c.skeleton("/Char/Skel", _chain(3), rest)
    path = c.save()
    skel, skin = read_usd_skel(path, device="cpu")
    assert skin is None
    topo = UsdSkel.Topology(_chain(3))
    ref = np.array([np.array(m).T for m in UsdSkel.ConcatJointTransforms(topo, Vt.Matrix4dArray(rest))])
    assert np.abs(skel.fk(skel.pose_dofs())[0] - ref).max() < 1e-5


def test_a_blend_shape_only_skeleton_is_skipped_with_a_warning(tmp_path):
    path = _standard(tmp_path)
    stage = Usd.Stage.Open(path)
    UsdSkel.Root.Define(stage, "/Face")
    UsdSkel.Skeleton.Define(stage, "/Face/Skel")
    m = UsdGeom.Mesh.Define(stage, "/Face/Mesh")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2])
    UsdSkel.BindingAPI.Apply(m.GetPrim()).CreateSkeletonRel().SetTargets(["/Face/Skel"])
    stage.GetRootLayer().Save()
    with pytest.warns(UserWarning, match="/Face/Skel: a skeleton without joints"):
        bs = read_usd_skins(path, device="cpu")
    assert [b.mesh_path for b in bs] == ["/Char/Body"]


def test_a_file_that_is_not_usd_is_refused_naming_it(tmp_path):
    from warpanim.errors import WarpanimError

    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef Mesh "M" {\n  int[] faceVertexCounts = [3\n')
    with pytest.raises(WarpanimError, match=r"bad.usda: USD could not open it: .*bad.usda:4:1: parse error"):
        read_usd_skins(bad, device="cpu")
    plain = tmp_path / "plain.usda"
    s = Usd.Stage.CreateNew(str(plain))
    UsdGeom.Mesh.Define(s, "/M")
    s.GetRootLayer().Save()
    with pytest.raises(WarpanimError, match="plain.usda: no skinned Mesh under a SkelRoot"):
        read_usd_skins(plain, device="cpu")


def test_out_of_range_face_indices_are_refused_naming_the_mesh(tmp_path):
    from warpanim.errors import WarpanimError

    path = _standard(tmp_path)
    stage = Usd.Stage.Open(path)
    m = UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Body"))
    idx = list(m.GetFaceVertexIndicesAttr().Get())
    idx[5] = 10_000
    m.GetFaceVertexIndicesAttr().Set(idx)
    stage.GetRootLayer().Save()
    with pytest.raises(WarpanimError, match="/Char/Body: faceVertexIndices"):
        read_usd_skins(path, device="cpu")


def test_time_sampled_points_under_skinning_warn_naming_the_mesh(tmp_path):
    path = _standard(tmp_path)
    stage = Usd.Stage.Open(path)
    pa = UsdGeom.Mesh(stage.GetPrimAtPath("/Char/Body")).GetPointsAttr()
    p = np.array(pa.Get())
    pa.Set(Vt.Vec3fArray.FromNumpy(p.astype(np.float32)), 0)
    pa.Set(Vt.Vec3fArray.FromNumpy((p * 1.1).astype(np.float32)), 10)
    stage.GetRootLayer().Save()
    with pytest.warns(UserWarning, match="/Char/Body: time-sampled points"):
        read_usd_skins(path, device="cpu")


def test_a_read_character_written_by_warpanim_reads_back_the_same(tmp_path):
    from warpanim.io.usd_skel import write_usd_skel

    path = _standard(tmp_path, up="Z", mpu=0.01, root_xf=_m((0, 25, 0), (1.0, 0.5, -2.0), 0.5))
    (b,) = read_usd_skins(path, device="cpu")
    dofs = read_usd_anim(path, b.skeleton).evaluate(np.arange(15) / FPS)
    out = write_usd_skel(tmp_path / "out.usda", b.skeleton, b.skin, animation=dofs, fps=FPS)
    sk2, skin2 = read_usd_skel(out, device="cpu")
    dofs2 = read_usd_anim(out, sk2).evaluate(np.arange(15) / FPS)
    p1, _ = b.skin.deform(b.skeleton.fk(dofs))
    p2, _ = skin2.deform(sk2.fk(dofs2))
    size = float(np.ptp(p1[0], axis=0).max())
    assert np.abs(p1 - p2).max() < 1e-5 * size


def test_render_places_skinned_meshes_by_their_skeleton_and_stands_z_up_stages_upright(tmp_path):
    from warpanim.render.stage_geometry import MeshGeom, frame_geometry

    # the skeleton moved away from the mesh's own transform, on a Z-up stage in metres
    path = _standard(tmp_path, up="Z", skel_xf=_m((0, 0, 30), (2.0, 1.0, 0.5)))
    stage = Usd.Stage.Open(path)
    UsdGeom.Xformable(stage.GetPrimAtPath("/Char/Body")).AddTranslateOp().Set((50.0, 0, 0))  # UsdSkel ignores it
    stage.GetRootLayer().Save()
    (g,) = [m for m in frame_geometry(Usd.Stage.Open(path), 6.0) if isinstance(m, MeshGeom)]
    ref = usdskel_points(path, "/Char/Body", 6.0)  # stage frame: Y-up
    assert np.abs(g.points - ref).max() < 1e-5 * np.ptp(ref, axis=0).max()


def test_an_unbound_animation_is_not_played_as_usdskel_does(tmp_path):
    path = _standard(tmp_path)
    stage = Usd.Stage.Open(path)
    UsdSkel.BindingAPI(stage.GetPrimAtPath("/Char/Skel")).GetAnimationSourceRel().ClearTargets(True)
    stage.GetRootLayer().Save()
    (b,) = read_usd_skins(path, device="cpu")
    with pytest.warns(UserWarning, match="unbound /Char/Skel/Anim ignored"):
        err, size = max_error(path, b)
    assert err < 1e-5 * size
