"""Mass properties: closed forms, the divergence theorem on meshes (against the closed
forms and trimesh's independent integrator), principal axes, parallel axis, compounds,
and the inputs that are refused."""

import numpy as np
import pytest
import trimesh

from warpanim.errors import ValidationError
from warpanim.sim.rigid import mass as M
from warpanim.sim.rigid.bodies import RigidBodyBuilder, quat_to_matrix

RNG = np.random.default_rng(3)


def _rotation(rng):
    q = rng.normal(size=4)
    return quat_to_matrix(q / np.linalg.norm(q))


def test_closed_forms_match_the_textbook_numbers():
    b = M.box_mass((0.5, 1.0, 1.5), mass=6.0)  # 1 x 2 x 3 m box, 6 kg: m/12 (b^2 + c^2) ...
    np.testing.assert_allclose(np.diag(b.inertia), [6.5, 5.0, 2.5])
    s = M.sphere_mass(2.0, density=1.0)
    assert s.mass == pytest.approx(4 / 3 * np.pi * 8)
    np.testing.assert_allclose(np.diag(s.inertia), 0.4 * s.mass * 4.0)
    c = M.cylinder_mass(1.0, 2.0, mass=3.0)  # r 1, length 4: m r^2/2 and m (3 r^2 + l^2)/12
    np.testing.assert_allclose(np.diag(c.inertia), [3 * (3 + 16) / 12, 1.5, 3 * (3 + 16) / 12])
    assert M.box_mass((1, 1, 1), density=2.0).mass == pytest.approx(16.0)


def test_box_mesh_by_divergence_theorem_equals_the_closed_form():
    mesh = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    p = M.mesh_mass(mesh.vertices, mesh.faces, density=700.0)
    ref = M.box_mass((0.5, 1.0, 1.5), density=700.0)
    assert p.volume == pytest.approx(6.0, rel=1e-13)
    assert p.mass == pytest.approx(ref.mass, rel=1e-13)
    np.testing.assert_allclose(p.com, 0.0, atol=1e-13)
    np.testing.assert_allclose(p.inertia, ref.inertia, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize(
    "shape,make,closed",
    [
        ("sphere", lambda: trimesh.creation.icosphere(6, radius=0.7), lambda: M.sphere_mass(0.7, density=1.0)),
        (
            "capsule",
            lambda: trimesh.creation.capsule(height=1.2, radius=0.4, count=[256, 256]),
            lambda: M.capsule_mass(0.4, 0.6, density=1.0),
        ),
        (
            "cylinder",
            lambda: trimesh.creation.cylinder(radius=0.5, height=2.0, sections=1024),
            lambda: M.cylinder_mass(0.5, 1.0, density=1.0),
        ),
    ],
)
def test_fine_meshes_converge_to_the_closed_forms(shape, make, closed):
    mesh = make()
    if shape != "sphere":  # trimesh builds these along z; ours are along y
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    p = M.mesh_mass(mesh.vertices, mesh.faces, density=1.0)
    ref = closed()
    # an inscribed polyhedron: volume and inertia fall short by O(1/n^2)
    assert p.volume == pytest.approx(ref.volume, rel=2e-3)
    np.testing.assert_allclose(np.diag(p.inertia), np.diag(ref.inertia), rtol=4e-3)
    np.testing.assert_allclose(p.com, 0.0, atol=1e-9)
    # and equals trimesh's own integrator (an independent implementation) on the same mesh
    np.testing.assert_allclose(p.inertia, mesh.moment_inertia, rtol=1e-9, atol=1e-12)


def test_random_closed_mesh_matches_trimesh_volume_com_and_inertia():
    hull = trimesh.convex.convex_hull(RNG.normal(size=(60, 3)) * [1.0, 2.0, 0.5] + [3.0, -1.0, 2.0])
    p = M.mesh_mass(hull.vertices, hull.faces, density=1.0)
    assert p.volume == pytest.approx(hull.volume, rel=1e-12)
    np.testing.assert_allclose(p.com, hull.center_mass, rtol=1e-12)
    np.testing.assert_allclose(p.inertia, hull.moment_inertia, rtol=1e-10, atol=1e-12)


def test_inward_wound_mesh_gives_the_same_properties():
    mesh = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    a = M.mesh_mass(mesh.vertices, mesh.faces)
    b = M.mesh_mass(mesh.vertices, mesh.faces[:, ::-1])
    np.testing.assert_allclose(a.inertia, b.inertia)
    assert a.mass == pytest.approx(b.mass)


def test_rotated_box_principal_axes_recovered():
    R = _rotation(RNG)
    t = np.array([1.0, -2.0, 0.5])
    mesh = trimesh.creation.box(extents=(0.6, 1.0, 2.0))  # moments ascending along z, y, x
    v = mesh.vertices @ R.T + t
    p = M.mesh_mass(v, mesh.faces, mass=5.0)
    np.testing.assert_allclose(p.com, t, atol=1e-12)
    moments, A = p.principal()
    ref = np.sort(np.diag(M.box_mass((0.3, 0.5, 1.0), mass=5.0).inertia))
    np.testing.assert_allclose(moments, ref, rtol=1e-12)
    np.testing.assert_allclose(A @ np.diag(moments) @ A.T, p.inertia, atol=1e-12)
    assert np.linalg.det(A) == pytest.approx(1.0)
    # smallest moment is about the box's long (z) axis, largest about its short (x) axis
    assert abs(A[:, 0] @ R[:, 2]) == pytest.approx(1.0, abs=1e-9)
    assert abs(A[:, 2] @ R[:, 0]) == pytest.approx(1.0, abs=1e-9)


def test_builder_aligns_a_mesh_body_frame_to_its_principal_axes():
    R = _rotation(RNG)
    t = np.array([0.3, 2.0, -1.0])
    mesh = trimesh.creation.box(extents=(0.6, 1.0, 2.0))
    b = RigidBodyBuilder()
    b.add_mesh(mesh.vertices @ R.T + t, mesh.faces, mass=5.0)
    s = b.build(device="cpu")
    np.testing.assert_allclose(s.positions()[0], t, atol=1e-6)
    Rb = s.rotations()[0]
    I_world = Rb @ np.diag(s.model.inertia_host[0]) @ Rb.T
    ref = R @ M.box_mass((0.3, 0.5, 1.0), mass=5.0).inertia @ R.T
    np.testing.assert_allclose(I_world, ref, rtol=1e-5, atol=1e-5)
    verts, _ = s.model.meshes[0]  # body-frame vertices: centred, axis-aligned extents
    np.testing.assert_allclose(verts.mean(0), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.ptp(verts, axis=0)), [0.6, 1.0, 2.0], atol=1e-9)


def test_parallel_axis_and_compounds():
    box = M.box_mass((0.5, 0.5, 0.5), mass=2.0)
    d = np.array([1.0, 2.0, 0.0])
    moved = box.transformed(translation=d)
    mesh = trimesh.creation.box(extents=(1, 1, 1))
    p = M.mesh_mass(mesh.vertices + d, mesh.faces, mass=2.0)
    # about the origin: the mesh integral about its com, shifted, equals the parallel-axis rule
    np.testing.assert_allclose(moved.about((0, 0, 0)), M.parallel_axis(p.inertia, 2.0, p.com), atol=1e-12)
    np.testing.assert_allclose(moved.about((0, 0, 0))[2, 2], box.inertia[2, 2] + 2.0 * 5.0)
    # two unit boxes side by side are one 2 x 1 x 1 box
    a = box.transformed(translation=(-0.5, 0, 0))
    b = box.transformed(translation=(0.5, 0, 0))
    both = M.compound([a, b])
    ref = M.box_mass((1.0, 0.5, 0.5), mass=4.0)
    np.testing.assert_allclose(both.com, 0.0, atol=1e-15)
    np.testing.assert_allclose(both.inertia, ref.inertia, rtol=1e-13)
    np.testing.assert_allclose((a + b).inertia, ref.inertia, rtol=1e-13)
    # a rotated part: R I R^T
    R = _rotation(RNG)
    rot = M.box_mass((0.2, 0.4, 0.8), mass=1.0).transformed(R)
    np.testing.assert_allclose(rot.inertia, R @ np.diag(np.diag(M.box_mass((0.2, 0.4, 0.8), mass=1.0).inertia)) @ R.T)


@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: M.box_mass((1, 1, 1), mass=0.0), "mass"),
        (lambda: M.sphere_mass(1.0, mass=-2.0), "mass"),
        (lambda: M.sphere_mass(1.0, density=-1.0), "density"),
        (lambda: M.box_mass((1, 0, 1)), "half_extents"),
        (lambda: M.capsule_mass(0.0, 1.0), "radius"),
        (lambda: M.box_mass((1, 1, 1), density=1.0, mass=1.0), "not both"),
        (lambda: M.principal_axes(np.diag([1.0, 1.0, 3.0])), "I1 \\+ I2 >= I3"),
        (lambda: M.principal_axes(np.diag([1.0, -1.0, 1.0])), "> 0"),
        (lambda: M.principal_axes([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
    ],
)
def test_bad_mass_inputs_are_refused(call, match):
    with pytest.raises(ValidationError, match=match):
        call()


def test_open_and_broken_meshes_are_refused():
    mesh = trimesh.creation.box(extents=(1, 1, 1))
    with pytest.raises(ValidationError, match="not closed"):
        M.mesh_mass(mesh.vertices, mesh.faces[1:])
    flipped = mesh.faces.copy()
    flipped[0] = flipped[0, ::-1]
    with pytest.raises(ValidationError, match="same direction"):
        M.mesh_mass(mesh.vertices, flipped)
    v = mesh.vertices.copy()
    v[3, 1] = np.nan
    with pytest.raises(ValidationError, match=r"vertices\[3\]: not finite"):
        M.mesh_mass(v, mesh.faces)
    with pytest.raises(ValidationError, match="out of range"):
        M.mesh_mass(mesh.vertices, mesh.faces + 100)
    flat = mesh.vertices * [1, 1, 0]  # closed but flat: no volume
    with pytest.raises(ValidationError, match="no volume"):
        M.mesh_mass(flat, mesh.faces)
    b = RigidBodyBuilder()
    with pytest.raises(ValidationError, match="body 0 mesh: not closed"):
        b.add_mesh(mesh.vertices, mesh.faces[:-1])


def test_builder_refuses_nan_transforms_and_bad_mass():
    b = RigidBodyBuilder()
    with pytest.raises(ValidationError, match=r"body 0 \(crate\) x\[1\]: not finite"):
        b.add_box((1, 1, 1), x=(0, np.nan, 0), name="crate")
    with pytest.raises(ValidationError, match="w"):
        b.add_box((1, 1, 1), w=(np.inf, 0, 0))
    with pytest.raises(ValidationError, match="mass"):
        b.add_sphere(0.5, mass=0.0)
    with pytest.raises(ValidationError, match="mass"):
        b.add_body(M.MassProperties(-1.0, np.zeros(3), np.eye(3)), "sphere", (1, 0, 0))
    with pytest.raises(ValidationError, match="restitution"):
        b.add_sphere(0.5, restitution=1.5)
    assert b.count == 0  # nothing half-added
