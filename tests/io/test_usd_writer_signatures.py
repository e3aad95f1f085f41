"""One writer signature: every UsdCache writer takes the prim path first and the thing to
write second, accepts what the package's systems return, and still takes the old order
for one release with a DeprecationWarning, writing the same file either way.

The oracle is the file itself: both forms are read back with pxr and every attribute's
default and time samples (points, translations, rotations, positions, ...) compared exactly.
"""

import warnings

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.errors import ValidationError
from warpanim.io.usd_cache import UsdCache
from warpanim.rig import Joint, Rig, Skeleton, Skin, ball_dofs, free_dofs
from warpanim.sim.cloth.cloth import ClothMesh
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.forces import BodyGravity

FRAMES = 3


def _rig():
    """Two joints (free root, ball) and a 2x3-vertex ribbon skinned to them."""
    skel = Skeleton(
        [Joint("root", -1, (0.0, 1.0, 0.0), free_dofs()), Joint("tip", 0, (0.0, 0.5, 0.0), ball_dofs())],
        device="cpu",
    )
    pts = np.array([[x, y, 0.0] for y in (1.0, 1.4, 1.8) for x in (-0.1, 0.1)])
    infl = [[(0, 1.0)]] * 2 + [[(0, 0.5), (1, 0.5)]] * 2 + [[(1, 1.0)]] * 2
    tris = [[0, 1, 3], [0, 3, 2], [2, 3, 5], [2, 5, 4]]
    return skel, Skin(skel, pts, infl, tris, skel.fk(skel.pose_dofs())[0].astype(np.float64))


def _dofs(skel, frame):
    return np.sin(0.3 * frame + np.arange(skel.num_dofs))


def _rewound(s, define):
    """``define``, with the system's state put back to where it was first (both files see the same run)."""
    start = s.state.copy()

    def wrapped(cache):
        s.state.assign(start)
        return define(cache)

    return wrapped


def _bodies():
    b = RigidBodyBuilder()
    b.add_box((0.2, 0.3, 0.4), x=(0.0, 2.0, 0.0), w=(1.0, 2.0, 0.5), name="box")
    b.add_sphere(0.3, x=(1.0, 2.0, 0.0), name="ball")
    b.add_capsule(0.2, 0.3, x=(2.0, 2.0, 0.0), w=(0.0, 1.0, 3.0), name="pill")
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    return s


def _contents(path) -> dict:
    """Every prim's type and every attribute's default and time samples, as numpy arrays."""
    stage = Usd.Stage.Open(str(path))
    out = {}
    for prim in Usd.PrimRange.AllPrims(stage.GetPseudoRoot()):
        out[str(prim.GetPath())] = prim.GetTypeName()
        for a in prim.GetAttributes():
            for t in [Usd.TimeCode.Default(), *a.GetTimeSamples()]:
                v = a.Get(t)
                out[f"{a.GetPath()}@{t}"] = np.asarray(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
        for r in prim.GetRelationships():
            out[str(r.GetPath())] = [str(x) for x in r.GetTargets()]
    return out


def _assert_same_file(a, b):
    ca, cb = _contents(a), _contents(b)
    assert ca.keys() == cb.keys()
    for k in ca:
        x, y = ca[k], cb[k]
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), k
        else:
            assert x == y, k


def _write(path, define, write):
    with UsdCache(path, fps=24) as cache:
        track = define(cache)
        for f in range(FRAMES):
            write(track, f)
            cache.end_frame(f)
    return path


def _new_and_old(tmp_path, name, new, old, write, warns):
    """Write the file with the new call and with the old one; the old one must warn naming the new."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new form is silent
        a = _write(tmp_path / f"{name}_new.usda", new, write)
    with pytest.warns(DeprecationWarning, match=warns):
        b = _write(tmp_path / f"{name}_old.usda", old, write)
    _assert_same_file(a, b)
    return a


def test_skel_old_order_warns_and_writes_the_same_character(tmp_path):
    skel, skin = _rig()
    out = _new_and_old(
        tmp_path,
        "skel",
        lambda c: c.skel("/World/Wasp", skel, skin, baked=True),
        lambda c: c.skel(skel, skin, name="Wasp", baked=True),
        lambda tr, f: tr.write(f, _dofs(skel, f)),
        warns=r"cache\.skel\('/World/Wasp', skeleton, skin",
    )
    stage = Usd.Stage.Open(str(out))
    baked = UsdGeom.Mesh(stage.GetPrimAtPath("/World/WaspBaked"))
    assert stage.GetPrimAtPath("/World/Wasp").GetTypeName() == "SkelRoot"
    assert baked.GetPointsAttr().GetTimeSamples() == list(range(FRAMES))


def test_skel_takes_a_rig_and_colors_the_skinned_and_baked_meshes(tmp_path):
    skel, skin = _rig()
    a = _write(
        tmp_path / "rig.usda",
        lambda c: c.skel("/World/R", Rig(skel, skin), baked=True, color=(0.2, 0.4, 0.6)),
        lambda tr, f: tr.write(f, _dofs(skel, f)),
    )
    b = _write(
        tmp_path / "parts.usda",
        lambda c: c.skel("/World/R", skel, skin, baked=True, color=(0.2, 0.4, 0.6)),
        lambda tr, f: tr.write(f, _dofs(skel, f)),
    )
    _assert_same_file(a, b)
    stage = Usd.Stage.Open(str(a))
    for p in ("/World/R/Mesh", "/World/RBaked"):
        c = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath(p)).GetDisplayColorAttr().Get())
        assert np.array_equal(c, np.array([[0.2, 0.4, 0.6]], np.float32))


def test_crowd_old_order_warns_and_writes_the_same_characters(tmp_path):
    import warp as wp

    skel, skin = _rig()
    n = 3
    local = wp.empty((n, skel.num_joints), dtype=wp.mat44, device="cpu")
    world = wp.empty((n, skel.num_joints), dtype=wp.mat44, device="cpu")

    def write(tr, f):
        d = np.stack([_dofs(skel, f + k) for k in range(n)])
        skel.fk_device(skel.as_dof_array(d), world, local)
        tr.write(f, local)

    out = _new_and_old(
        tmp_path,
        "crowd",
        lambda c: c.crowd("/World/Crowd", skel, skin, n, name="arm"),
        lambda c: c.crowd(skel, skin, n, path="/World/Crowd", name="arm"),
        write,
        warns=r"cache\.crowd\('/World/Crowd', skeleton, skin, count",
    )
    stage = Usd.Stage.Open(str(out))
    assert [p.GetName() for p in stage.GetPrimAtPath("/World/Crowd").GetChildren()] == [
        f"arm_{i:04d}" for i in range(n)
    ]


@pytest.mark.parametrize("first", ["system", "model"])
def test_bodies_old_order_warns_and_writes_the_same_xforms(tmp_path, first):
    s = _bodies()
    thing = s if first == "system" else s.model

    def write(tr, f):
        if f:
            s.advance(1 / 24, 2)
        tr.write(f, s.positions(), s.orientations())

    _new_and_old(
        tmp_path,
        f"bodies_{first}",
        _rewound(s, lambda c: c.bodies("/World/Pile", s, colors=[(1, 0, 0)] * 3)),
        _rewound(s, lambda c: c.bodies(thing, "/World/Pile", colors=[(1, 0, 0)] * 3)),
        write,
        warns=r"cache\.bodies\('/World/Pile', system\)",
    )


def test_bodies_given_only_a_system_warns_and_writes_under_world_bodies(tmp_path):
    """The call that used to fail ("'RigidBodySystem' object has no attribute 'body_count'")."""
    s = _bodies()
    with pytest.warns(DeprecationWarning, match="cache.bodies"), UsdCache(tmp_path / "b.usda") as cache:
        tr = cache.bodies(s)
        tr.write(0, s.positions(), s.orientations())
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    assert [p.GetName() for p in stage.GetPrimAtPath("/World/Bodies").GetChildren()] == ["box", "ball", "pill"]


def test_bodies_with_no_path_go_straight_under_world(tmp_path):
    s = _bodies()
    with UsdCache(tmp_path / "b.usda") as cache:
        cache.bodies(None, s).write(0, s.positions(), s.orientations())
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    assert stage.GetPrimAtPath("/World/box").GetTypeName() == "Xform"


def test_bodies_refuse_what_is_not_a_rigid_body_system(tmp_path):
    with (
        UsdCache(tmp_path / "b.usda") as cache,
        pytest.raises(ValidationError, match="RigidBodySystem or a RigidBodyModel"),
    ):
        cache.bodies("/World/B", np.zeros(3))
        cache.end_frame(0)


def test_body_instancer_old_order_warns_and_writes_the_same_instancer(tmp_path):
    s = _bodies()

    def write(tr, f):
        if f:
            s.advance(1 / 24, 2)
        tr.write(f, s.positions(), s.orientations())

    out = _new_and_old(
        tmp_path,
        "inst",
        _rewound(s, lambda c: c.body_instancer("/World/Pile", s)),
        _rewound(s, lambda c: c.body_instancer(s.model, "/World/Pile")),
        write,
        warns=r"cache\.body_instancer\('/World/Pile', system\)",
    )
    stage = Usd.Stage.Open(str(out))
    pos = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Pile")).GetPositionsAttr()
    assert pos.GetTimeSamples() == list(range(FRAMES))


def test_mesh_of_a_cloth_mesh_writes_the_same_mesh_as_its_face_lists(tmp_path):
    cm = ClothMesh.from_mesh(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 3], [0, 3, 2]], [[0, 0], [1, 0], [0, 1], [1, 1]]
    )
    pts = lambda f: cm.points + [0.0, 0.0, 0.1 * f]  # noqa: E731
    a = _write(
        tmp_path / "cloth.usda",
        lambda c: c.mesh("/World/Cloth", cm, color=(0.7, 0.2, 0.25), double_sided=True),
        lambda tr, f: tr.write(f, pts(f)),
    )
    b = _write(
        tmp_path / "lists.usda",
        lambda c: c.mesh(
            "/World/Cloth", [3, 3], cm.triangles.reshape(-1), cm.texcoords, color=(0.7, 0.2, 0.25), double_sided=True
        ),
        lambda tr, f: tr.write(f, pts(f)),
    )
    _assert_same_file(a, b)
    stage = Usd.Stage.Open(str(a))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth"))
    assert mesh.GetDoubleSidedAttr().Get() is True
    assert np.array_equal(np.asarray(mesh.GetPointsAttr().Get(2)), (cm.points + [0, 0, 0.2]).astype(np.float32))


def test_color_and_double_sided_options_write_what_scenes_used_to_set_on_the_prim(tmp_path):
    """cache.points/curves/dynamic_mesh(color=, double_sided=) == the prim calls scenes made themselves."""
    p = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])

    def new(c):
        return (
            c.points("/World/P", color=(0.1, 0.2, 0.3)),
            c.curves("/World/H", [3], color=(0.45, 0.27, 0.12)),
            c.dynamic_mesh("/World/S", color=(0.15, 0.45, 0.85), double_sided=True),
        )

    def by_hand(c):
        tracks = c.points("/World/P"), c.curves("/World/H", [3]), c.dynamic_mesh("/World/S")
        tracks[0].prim.CreateDisplayColorAttr([(0.1, 0.2, 0.3)])
        tracks[1].prim.CreateDisplayColorAttr([(0.45, 0.27, 0.12)])
        tracks[2].prim.CreateDisplayColorAttr([(0.15, 0.45, 0.85)])
        tracks[2].prim.CreateDoubleSidedAttr(True)
        return tracks

    def write(tracks, f):
        tracks[0].write(f, p + f, widths=0.1)
        tracks[1].write(f, p * f, widths=0.01)
        tracks[2].write(f, p - f, [[0, 1, 2]])

    _assert_same_file(_write(tmp_path / "new.usda", new, write), _write(tmp_path / "hand.usda", by_hand, write))


def test_color_must_be_one_rgb(tmp_path):
    with UsdCache(tmp_path / "c.usda") as cache, pytest.raises(ValidationError, match="three finite numbers"):
        cache.points("/World/P", color=(1.0, 0.0))
        cache.end_frame(0)


def test_volume_writer_takes_the_path_first(tmp_path):
    from warpanim.io.usd_volume import read_volume

    d = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    with UsdCache(tmp_path / "v.usda") as cache:
        cache.volume("/World/Smoke", d.shape, 0.5, (1.0, 0.0, 0.0), fields=("density",)).write(0, density=d)
        cache.end_frame(0)
    got = read_volume(Usd.Stage.Open(str(tmp_path / "v.usda")), "/World/Smoke", 0)
    assert got["dims"] == (2, 3, 4) and got["spacing"] == 0.5 and np.array_equal(got["fields"]["density"], d)


def test_old_keyword_forms_warn_too(tmp_path):
    skel, skin = _rig()
    s = _bodies()
    with UsdCache(tmp_path / "k.usda") as cache:
        with pytest.warns(DeprecationWarning, match=r"cache\.skel\('/World/K'"):
            tr = cache.skel(skeleton=skel, skin=skin, name="K")
        with pytest.warns(DeprecationWarning, match=r"cache\.bodies\('/World/Bodies', system\)"):
            bodies = cache.bodies(model=s.model)
        tr.write(0, _dofs(skel, 0))
        bodies.write(0, s.positions(), s.orientations())
        cache.end_frame(0)
    stage = Usd.Stage.Open(str(tmp_path / "k.usda"))
    assert stage.GetPrimAtPath("/World/K/Skeleton") and stage.GetPrimAtPath("/World/Bodies/box")


def test_new_keyword_form_is_silent(tmp_path):
    s = _bodies()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with UsdCache(tmp_path / "k.usda") as cache:
            cache.bodies(path="/World/B", system=s).write(0, s.positions(), s.orientations())
            cache.end_frame(0)


def test_a_path_first_call_with_an_old_only_keyword_is_refused_not_guessed(tmp_path):
    skel, skin = _rig()
    with UsdCache(tmp_path / "m.usda") as cache, pytest.raises(TypeError, match="name"):
        cache.skel("/World/W", skel, skin, name="W")
        cache.end_frame(0)
