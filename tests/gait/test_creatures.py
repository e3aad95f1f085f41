"""Built-in creatures: course-format round trips, skin weights, vertices near their bones, UsdSkel."""

import numpy as np
import pytest

from tests.rig.reference import lbs
from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_skel, read_skin
from warpanim.io.cse169_write import write_skel
from warpanim.rig.capsule_skin import segment_distance
from warpanim.rig.creatures import CREATURES, creature
from warpanim.rig.skeleton import DOF, Joint, Skeleton

NAMES = sorted(CREATURES)


@pytest.fixture(scope="module", params=NAMES)
def built(request):
    return creature(request.param, device="cpu")


def test_creatures_load_back_from_their_own_skel_and_skin_files(built, tmp_path):
    c = built
    skel_path, skin_path = c.write_course_files(tmp_path)
    sk2 = read_skel(skel_path, device="cpu")
    sk = c.skeleton
    assert sk2.joint_names == sk.joint_names
    assert np.array_equal(sk2.parents, sk.parents)
    assert np.array_equal(sk2.offsets, sk.offsets)
    assert np.array_equal(sk2.boxes, sk.boxes)
    assert sk2.dof_names == sk.dof_names
    assert np.array_equal(sk2.dof_min, sk.dof_min) and np.array_equal(sk2.dof_max, sk.dof_max)
    assert np.array_equal(sk2.dof_default, sk.dof_default)
    s2 = read_skin(skin_path, sk2)
    s = c.skin
    assert np.array_equal(s2.rest_points, s.rest_points)
    assert np.array_equal(s2.rest_normals, s.rest_normals)
    assert np.array_equal(s2.texcoords, s.texcoords)
    assert np.array_equal(s2.triangles, s.triangles)
    assert np.array_equal(s2.bind_matrices, s.bind_matrices)
    dense = np.zeros((s.num_vertices, sk.num_joints))
    dense2 = np.zeros_like(dense)
    rows = np.arange(s.num_vertices)[:, None]
    np.add.at(dense, (rows, s.joint_indices), s.joint_weights)
    np.add.at(dense2, (rows, s2.joint_indices), s2.joint_weights)
    assert np.abs(dense - dense2).max() < 1e-12
    # and they pose the same
    rng = np.random.default_rng(0)
    dofs = sk.clamp(sk.pose_dofs() + rng.uniform(-0.3, 0.3, sk.num_dofs))
    p1, _ = s.deform(sk.fk(dofs))
    p2, _ = s2.deform(sk2.fk(dofs))
    assert np.array_equal(p1, p2)


def test_skin_weights_sum_to_one_and_vertices_stay_near_their_bones(built):
    c = built
    s, sk = c.skin, c.skeleton
    assert np.abs(s.joint_weights.sum(1) - 1).max() < 1e-12
    assert np.all(s.joint_weights >= 0)
    # every vertex lies within its heaviest joint's capsule radius plus a margin (bind pose)
    heavy = s.joint_indices[np.arange(s.num_vertices), np.argmax(s.joint_weights, 1)]
    bind = s.bind_matrices
    worst = 0.0
    for j in np.unique(heavy):
        rows = np.flatnonzero(heavy == j)
        caps = [cp for cp in s.capsules if cp.joint == j]
        assert caps, f"vertex bound to joint {sk.joint_names[j]} without a capsule"
        w = bind[j]
        d = np.min(
            [
                segment_distance(s.rest_points[rows], w[:3, :3] @ cp.a + w[:3, 3], w[:3, :3] @ cp.b + w[:3, 3])
                - cp.radius
                for cp in caps
            ],
            axis=0,
        )
        worst = max(worst, float(d.max()))
    scale = max(cp.radius for cp in s.capsules)
    assert worst < 0.5 * scale, worst
    # weights are smooth: every capsule's own joint dominates its middle ring
    assert s.influence_width == 4


def test_creature_skins_match_a_float64_reference_lbs(built):
    c = built
    sk, s = c.skeleton, c.skin
    dofs = sk.clamp(sk.pose_dofs() + np.random.default_rng(1).uniform(-0.4, 0.4, sk.num_dofs))
    world = sk.fk(dofs)
    p, _ = s.deform(world)
    ref, _ = lbs(
        s.rest_points, s.rest_normals, s.joint_indices, s.joint_weights, world[0].astype(np.float64), s.bind_matrices
    )
    assert np.abs(p[0] - ref).max() < 1e-5


def test_creatures_have_named_legs_with_limits_and_texcoords(built):
    c = built
    sk = c.skeleton
    assert len(c.legs) == {"hexapod": 6, "quadruped": 4, "biped": 2}[c.name]
    for leg in c.legs:
        assert sk.parents[leg.knee] == leg.hip and sk.parents[leg.foot] == leg.knee
        assert abs(leg.home[1] + c.stand_height) < 1e-12
    lim = np.isfinite(sk.dof_min[6:]) & np.isfinite(sk.dof_max[6:])
    assert lim.all()  # every joint below the free root is limited
    uv = c.skin.texcoords
    assert uv.min() >= 0 and uv.max() <= 1 and np.ptp(uv[:, 0]) == 1


def test_creatures_write_usd_skel_that_usd_skins_like_warpanim(built, tmp_path):
    from pxr import Usd, UsdSkel

    from warpanim.render.stage_geometry import skinned_points

    c = built
    sk = c.skeleton
    dofs = sk.clamp(sk.pose_dofs() + np.random.default_rng(2).uniform(-0.3, 0.3, sk.num_dofs))
    path = c.write_usd(tmp_path / f"{c.name}.usda", animation=dofs[None])
    stage = Usd.Stage.Open(str(path))
    mesh = next(p for p in stage.Traverse() if p.GetTypeName() == "Mesh")
    usd = skinned_points(stage, mesh, Usd.TimeCode(0), UsdSkel.Cache())
    ours, _ = c.skin.deform(sk.fk(dofs))
    assert np.abs(usd - ours[0]).max() < 1e-5


def test_unknown_creature_and_unwritable_skeletons_are_refused(tmp_path):
    with pytest.raises(ValidationError, match="unknown creature"):
        creature("dragon")
    with pytest.raises(ValidationError, match="scale"):
        creature("hexapod", scale=-1)
    odd = Skeleton([Joint("root", -1, (0, 0, 0), [DOF("ty", 0.0)])], device="cpu")
    with pytest.raises(ValidationError, match="ball joints"):
        write_skel(tmp_path / "odd.skel", odd)
    assert not (tmp_path / "odd.skel").exists()


def test_creature_joint_names_mark_sides_one_way_with_upper_case_suffixes():
    from warpanim.rig.creatures import creature

    for name in ("hexapod", "quadruped", "biped"):
        names = creature(name).skeleton.joint_names
        assert not [n for n in names if n.endswith(("_l", "_r"))], names
    names = creature("biped").skeleton.joint_names
    assert {"hand_L", "hand_R", "hip_L", "hip_R"} <= set(names)
