"""The USD boundary: matrices transpose there (Warp column vectors, USD row vectors), quaternions keep (i, j, k, real)."""

import inspect

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom

import warpanim as wa
from warpanim.io import usd_math, usd_skel
from warpanim.io.usd_mesh import read_usd_mesh, triangulate


def _rigid(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = q * np.sign(np.linalg.det(q))
    m[:3, 3] = rng.normal(size=3)
    return m


def test_a_column_vector_matrix_becomes_the_usd_matrix_that_moves_points_the_same_way():
    m = _rigid(np.random.default_rng(0))
    g = usd_math.to_usd_matrix(m)
    p = np.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose(np.array(g.Transform(Gf.Vec3d(*p))), m[:3, :3] @ p + m[:3, 3], atol=1e-12)
    np.testing.assert_allclose(np.array(g.ExtractTranslation()), m[:3, 3], atol=1e-12)  # USD keeps it in the last row
    np.testing.assert_array_equal(usd_math.from_usd_matrix(g), m)
    ms = np.stack([_rigid(np.random.default_rng(k)) for k in range(4)])
    arr = usd_math.to_usd_matrices(ms)
    assert all(arr[k] == usd_math.to_usd_matrix(ms[k]) for k in range(4))
    np.testing.assert_array_equal(usd_math.from_usd_matrices(arr), ms)
    np.testing.assert_allclose(usd_math.transform_points(m, [p]), [m[:3, :3] @ p + m[:3, 3]])


def test_quaternions_are_ijk_real_and_invert_to_the_same_rotations():
    rng = np.random.default_rng(1)
    R = np.stack(
        [_rigid(rng)[:3, :3] for _ in range(50)]
        + [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
    )
    q = usd_math.quaternions(R)
    np.testing.assert_allclose(usd_math.rotation_matrices(q), R, atol=1e-12)
    g = Gf.Rotation(Gf.Quatd(float(q[0, 3]), Gf.Vec3d(*q[0, :3])))  # GfQuat(real, imaginary)
    np.testing.assert_allclose(np.array(Gf.Matrix3d(g.GetQuat())).T, R[0], atol=1e-12)  # Gf is row-vector too


def test_extent_is_per_column_and_shows_a_nan():
    p = np.random.default_rng(2).normal(size=(1000, 3)).astype(np.float32)
    lo, hi = usd_math.extent(p)
    np.testing.assert_array_equal(lo, p.min(0))
    np.testing.assert_array_equal(hi, p.max(0))
    p[500, 1] = np.nan
    assert not np.all(np.isfinite(np.concatenate(usd_math.extent(p))))


def test_read_usd_mesh_gives_world_points_fan_triangles_and_texcoords(tmp_path):
    path = tmp_path / "m.usda"
    stage = Usd.Stage.CreateNew(str(path))
    xf = UsdGeom.Xform.Define(stage, "/W")
    m = _rigid(np.random.default_rng(3))
    xf.AddTransformOp().Set(usd_math.to_usd_matrix(m))
    mesh = UsdGeom.Mesh.Define(stage, "/W/M")
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0]], dtype=np.float32)
    mesh.CreatePointsAttr(pts)
    mesh.CreateFaceVertexCountsAttr([4, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 1, 4, 2])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    st.Set(pts[:, :2])
    stage.Save()
    p, tris, tc = read_usd_mesh(path, "/W/M")
    np.testing.assert_allclose(p, pts @ m[:3, :3].T + m[:3, 3], atol=1e-6)
    assert sorted(map(tuple, tris.tolist())) == [
        (0, 1, 2),
        (0, 2, 3),
        (1, 4, 2),
    ]  # the quad fanned from its first vertex
    np.testing.assert_array_equal(tris, triangulate([4, 3], [0, 1, 2, 3, 1, 4, 2]))
    np.testing.assert_allclose(tc, pts[:, :2])
    cloth = wa.ClothMesh.from_usd(path, "/W/M")
    np.testing.assert_allclose(cloth.points, p)


def test_the_package_level_usd_skel_functions_have_the_implementations_signatures():
    for name in ("write_usd_skel", "read_usd_skel"):
        ours = inspect.signature(getattr(wa, name))
        impl = inspect.signature(getattr(usd_skel, name))
        assert [(p.name, p.kind, p.default) for p in ours.parameters.values()] == [
            (p.name, p.kind, p.default) for p in impl.parameters.values()
        ], name
        assert not any(p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in ours.parameters.values())
        assert getattr(wa, name).__doc__ and "Args:" in getattr(usd_skel, name).__doc__
