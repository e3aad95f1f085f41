"""Broad phase against brute force, and narrow-phase contacts against closed forms."""

import numpy as np
import pytest
import trimesh

from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.collide import Collider
from warpanim.sim.rigid.joints import BallJoints


def contacts_of(builder, planes=(), margin=0.0, **kw):
    sys = builder.build(device="cpu")
    c = Collider(planes=planes, margin=margin, **kw)
    c.bind(sys.model)
    c.detect(sys.model, sys.state)
    return c.contacts(), c, sys


def rot(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (*(axis * np.sin(ang / 2)), np.cos(ang / 2))


# -- broad phase -----------------------------------------------------------------------
def _random_scene(seed, n):
    rng = np.random.default_rng(seed)
    b = RigidBodyBuilder()
    for _k in range(n):
        x = rng.uniform(-2, 2, 3)
        q = rng.normal(size=4)
        kind = rng.integers(3)
        static = bool(rng.random() < 0.1)
        if kind == 0:
            b.add_box(rng.uniform(0.02, 0.25, 3), x=x, q=q, static=static)
        elif kind == 1:
            b.add_sphere(rng.uniform(0.02, 0.3), x=x, static=static)
        else:
            b.add_capsule(rng.uniform(0.02, 0.1), rng.uniform(0.02, 0.3), x=x, q=q, static=static)
    return b


@pytest.mark.parametrize("seed,n", [(0, 300), (1, 800), (2, 1500)])
def test_hash_grid_pairs_equal_brute_force(seed, n):
    b = _random_scene(seed, n)
    planes = [((0, 1, 0), -1.5), ((1, 0, 0), -1.8)]
    _, grid, _ = contacts_of(b, planes=planes, margin=0.01)
    _, brute, _ = contacts_of(b, planes=planes, margin=0.01, broad="brute")
    pg = {tuple(p) for p in grid.pairs()}
    pb = {tuple(p) for p in brute.pairs()}
    assert len(pg) == grid.pair_count  # no duplicates
    assert pg == pb
    assert len(pb) > n // 4  # the scenes are crowded enough to matter (and grow the arrays)


def test_pairs_and_contacts_come_in_the_same_order_every_time():
    b = _random_scene(4, 400)
    c1, g1, _ = contacts_of(b, planes=[((0, 1, 0), -1.0)], margin=0.01)
    c2, g2, _ = contacts_of(b, planes=[((0, 1, 0), -1.0)], margin=0.01)
    assert np.array_equal(g1.pairs(), g2.pairs())
    for k in c1:
        assert np.array_equal(c1[k], c2[k])
    a = g1.pairs()
    assert np.all(np.diff(a[:, 0]) >= 0)  # grouped by body a (the warm start relies on it)


# -- narrow phase: closed forms -----------------------------------------------------------
def test_sphere_sphere_contact_point_normal_and_depth():
    b = RigidBodyBuilder()
    b.add_sphere(0.3, x=(0.5, 0, 0))
    b.add_sphere(0.4, x=(0, 0, 0))
    c, _, _ = contacts_of(b)
    assert len(c["sep"]) == 1
    assert c["sep"][0] == pytest.approx(0.5 - 0.7, abs=1e-6)
    np.testing.assert_allclose(c["normal"][0], [1, 0, 0], atol=1e-6)  # from b to a
    np.testing.assert_allclose(c["point"][0], [0.3, 0, 0], atol=1e-6)  # midway between the surfaces


def test_sphere_box_face_edge_and_inside():
    q = rot((0, 1, 0), 0.4)
    b = RigidBodyBuilder()
    b.add_box((0.5, 0.2, 0.3), x=(0, 0, 0), q=q)
    b.add_sphere(0.1, x=(0, 0.25, 0))  # over the top face: 5 cm in
    b.add_sphere(0.1, x=(0.0, 0.0, 0.0), static=True)  # a static sphere at the centre (deep inside)
    c, _, _ = contacts_of(b)
    by_b = {int(bb): k for k, bb in enumerate(c["body_b"])}
    k = by_b[1]
    assert c["body_a"][k] == 0
    assert c["sep"][k] == pytest.approx(0.25 - 0.2 - 0.1, abs=1e-5)
    np.testing.assert_allclose(c["normal"][k], [0, -1, 0], atol=1e-5)  # from the sphere to the box
    k = by_b[2]
    assert c["sep"][k] == pytest.approx(-0.2 - 0.1, abs=1e-5)  # pushed out through the nearest face (y)
    # near an edge: the sphere beside the box's +x,+y edge along z (box unrotated)
    b = RigidBodyBuilder()
    b.add_sphere(0.1, x=(0.5 + 0.05, 0.2 + 0.05, 0))
    b.add_box((0.5, 0.2, 0.3), x=(0, 0, 0))
    c, _, _ = contacts_of(b)
    assert c["sep"][0] == pytest.approx(np.hypot(0.05, 0.05) - 0.1, abs=1e-5)
    np.testing.assert_allclose(c["normal"][0], [np.sqrt(0.5), np.sqrt(0.5), 0], atol=1e-5)


def test_box_on_plane_has_four_corner_contacts():
    b = RigidBodyBuilder()
    b.add_box((0.3, 0.2, 0.1), x=(1, 0.19, 2))
    c, _, _ = contacts_of(b, planes=[((0, 1, 0), 0.0)], margin=0.02)
    assert len(c["sep"]) == 4
    np.testing.assert_allclose(c["sep"], -0.01, atol=1e-6)
    np.testing.assert_allclose(np.sort(c["point"][:, 0]), [0.7, 0.7, 1.3, 1.3], atol=1e-6)
    # tilted about z: one edge down, the two corners of that edge only
    b = RigidBodyBuilder()
    b.add_box((0.3, 0.2, 0.1), x=(0, 0.27, 0), q=rot((0, 0, 1), 0.3))
    c, _, _ = contacts_of(b, planes=[((0, 1, 0), 0.0)])
    lowest = 0.27 - (0.3 * np.sin(0.3) + 0.2 * np.cos(0.3))
    assert len(c["sep"]) == 2
    np.testing.assert_allclose(c["sep"], lowest, atol=1e-5)


def test_capsule_contacts_with_plane_and_capsules():
    b = RigidBodyBuilder()
    b.add_capsule(0.1, 0.3, x=(0, 0.09, 0), q=rot((0, 0, 1), np.pi / 2))  # lying along x
    c, _, _ = contacts_of(b, planes=[((0, 1, 0), 0.0)])
    assert len(c["sep"]) == 2
    np.testing.assert_allclose(c["sep"], -0.01, atol=1e-5)
    np.testing.assert_allclose(np.sort(c["point"][:, 0]), [-0.3, 0.3], atol=1e-5)
    # parallel capsules side by side: two points; crossed: one
    lying = rot((0, 0, 1), np.pi / 2)
    b = RigidBodyBuilder()
    b.add_capsule(0.1, 0.3, x=(0, 0.19, 0), q=lying)
    b.add_capsule(0.1, 0.3, x=(0.1, 0, 0), q=lying)
    c, _, _ = contacts_of(b)
    assert 2 <= len(c["sep"]) <= 4
    np.testing.assert_allclose(c["sep"], -0.01, atol=1e-5)
    np.testing.assert_allclose(c["normal"], np.tile([0, 1, 0], (len(c["sep"]), 1)), atol=1e-5)
    b = RigidBodyBuilder()
    b.add_capsule(0.1, 0.3, x=(0, 0.19, 0), q=lying)
    b.add_capsule(0.1, 0.3, x=(0, 0, 0), q=rot((1, 0, 0), np.pi / 2))
    c, _, _ = contacts_of(b)
    assert len(c["sep"]) == 1 and c["sep"][0] == pytest.approx(-0.01, abs=1e-5)


def test_box_box_face_manifold_is_clipped_to_four_points():
    b = RigidBodyBuilder()
    b.add_box((0.3, 0.1, 0.3), x=(0.05, 0.19, 0.02), q=rot((0, 1, 0), np.pi / 4))  # rotated 45 deg: octagon overlap
    b.add_box((0.3, 0.1, 0.3), x=(0, 0, 0))
    c, _, _ = contacts_of(b)
    assert len(c["sep"]) == 4
    np.testing.assert_allclose(c["sep"], -0.01, atol=1e-5)
    np.testing.assert_allclose(c["normal"], np.tile([0, 1, 0], (4, 1)), atol=1e-5)
    p = c["point"]
    assert np.all(np.abs(p[:, [0, 2]]) <= 0.3 + 1e-5)  # inside the reference face
    np.testing.assert_allclose(p[:, 1], 0.095, atol=1e-5)  # midway through the overlap
    hull = trimesh.PointCloud(np.c_[p[:, 0], np.zeros(4), p[:, 2]])
    assert hull.bounds[1, 0] - hull.bounds[0, 0] > 0.4  # the 4 points span the overlap


def test_box_box_edge_edge_contact():
    h = 0.2
    b = RigidBodyBuilder()
    b.add_box((h, h, h), x=(0, 2 * h * np.sqrt(2) - 0.01, 0), q=rot((1, 0, 0), np.pi / 4))  # edge along x down
    b.add_box((h, h, h), x=(0, 0, 0), q=rot((0, 0, 1), np.pi / 4))  # edge along z up
    c, _, _ = contacts_of(b)
    assert len(c["sep"]) == 1
    assert c["sep"][0] == pytest.approx(-0.01, abs=1e-5)
    np.testing.assert_allclose(c["normal"][0], [0, 1, 0], atol=1e-5)
    np.testing.assert_allclose(c["point"][0], [0, h * np.sqrt(2) - 0.005, 0], atol=1e-5)


def _box_mesh(h):
    m = trimesh.creation.box(extents=2 * np.asarray(h))
    return m.vertices, m.faces


def test_mesh_contacts_match_the_primitive_box():
    h = (0.4, 0.2, 0.3)
    v, f = _box_mesh(h)
    b = RigidBodyBuilder()
    b.add_mesh(v, f, x=(0, 0, 0))
    b.add_sphere(0.1, x=(0.1, 0.27, 0.05))  # 3 cm into the top face
    c, _, _ = contacts_of(b)
    assert len(c["sep"]) == 1
    assert c["sep"][0] == pytest.approx(-0.03, abs=1e-5)
    np.testing.assert_allclose(c["normal"][0], [0, -1, 0], atol=1e-5)  # from the sphere (b) to the mesh (a)
    # mesh on the ground: its four lowest vertices
    b = RigidBodyBuilder()
    b.add_mesh(v, f, x=(0, 0.19, 0))
    c, _, _ = contacts_of(b, planes=[((0, 1, 0), 0.0)])
    assert len(c["sep"]) == 4
    np.testing.assert_allclose(c["sep"], -0.01, atol=1e-5)
    # a smaller mesh box resting 1 cm into a mesh / a box: its 4 bottom vertices (vertex-face contacts)
    vs, fs = _box_mesh((0.2, 0.1, 0.15))
    for other in ("mesh", "box"):
        b = RigidBodyBuilder()
        b.add_mesh(vs, fs, x=(0.1, 0.29, 0.05))
        if other == "mesh":
            b.add_mesh(v, f, x=(0, 0, 0))
        else:
            b.add_box(h, x=(0, 0, 0))
        c, _, _ = contacts_of(b)
        assert len(c["sep"]) == 4, other
        np.testing.assert_allclose(c["sep"], -0.01, atol=1e-5)
        np.testing.assert_allclose(c["normal"], np.tile([0, 1, 0], (4, 1)), atol=1e-5)


def test_jointed_bodies_do_not_collide():
    b = RigidBodyBuilder()
    b.add_sphere(0.2, x=(0, 0, 0))
    b.add_sphere(0.2, x=(0.3, 0, 0))
    b.add_sphere(0.2, x=(0.6, 0, 0))
    sys = b.build(device="cpu")
    c = Collider(planes=())
    c.bind(sys.model)
    c.set_excluded(BallJoints([0], [1], [(0.15, 0, 0)], [(-0.15, 0, 0)]).excluded_pairs(3))
    c.detect(sys.model, sys.state)
    got = {(int(a), int(bb)) for a, bb in zip(c.contacts()["body_a"], c.contacts()["body_b"])}
    assert got == {(1, 2)}


def test_cylinder_on_plane_standing_and_lying():
    b = RigidBodyBuilder()
    b.add_cylinder(0.2, 0.3, x=(0, 0.29, 0))  # standing on its cap, 1 cm in: 4 of the 5 rim points
    c, _, _ = contacts_of(b, planes=[((0, 1, 0), 0.0)])
    assert len(c["sep"]) == 4
    np.testing.assert_allclose(c["sep"], -0.01, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(c["point"][:, [0, 2]], axis=1), 0.2, atol=1e-5)  # on the rim
    b = RigidBodyBuilder()
    b.add_cylinder(0.2, 0.3, x=(0, 0.19, 0), q=rot((1, 0, 0), np.pi / 2))  # lying along z: one line of contact
    c, _, _ = contacts_of(b, planes=[((0, 1, 0), 0.0)])
    assert len(c["sep"]) >= 2
    np.testing.assert_allclose(c["sep"][:2], -0.01, atol=1e-5)
    np.testing.assert_allclose(np.sort(c["point"][:, 2])[[0, -1]], [-0.3, 0.3], atol=1e-5)
