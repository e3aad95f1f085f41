"""Particles, cloth and hair against rigid bodies: the body collider keeps particles
outside every shape (against the exact signed distance), bounces them by e^2, carries
them with a moving body, drapes cloth over a body that then moves; a flag pinned to a
swinging pole body follows it, and a body pinned to a cloth corner moves with the cloth."""

import math

import numpy as np
import pytest
import trimesh

import warpanim as wa
from warpanim.sim.coupling.body_colliders import BodyCollider, BodyPinTargets
from warpanim.sim.coupling.body_springs import BodyParticleSprings, advance_together
from warpanim.sim.rigid.bodies import RigidBodyBuilder, RigidBodySolver, quat_to_matrix
from warpanim.sim.rigid.contact import ContactSolver
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.joints import BallJoints

RNG = np.random.default_rng(11)


def _body_frame(s, b, pts):
    R = s.rotations()[b]
    return (pts - s.positions()[b]) @ R


def _sdf(kind, size, p, mesh=None):
    """float64 reference signed distances in the body frame."""
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - size[0]
    if kind == "box":
        q = np.abs(p) - size
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    if kind == "capsule":
        c = np.zeros_like(p)
        c[:, 1] = np.clip(p[:, 1], -size[1], size[1])
        return np.linalg.norm(p - c, axis=1) - size[0]
    if kind == "cylinder":
        d = np.stack([np.hypot(p[:, 0], p[:, 2]) - size[0], np.abs(p[:, 1]) - size[1]], 1)
        return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(1), 0)
    # a convex mesh: the largest face-plane distance (exact inside and over faces, a lower
    # bound of the distance outside near edges, so "outside by at least r" stays honest)
    n = mesh.face_normals
    off = np.einsum("fi,fi->f", n, mesh.triangles[:, 0])
    return (p @ n.T - off).max(axis=1)


@pytest.mark.parametrize("kind", ["sphere", "box", "capsule", "cylinder", "mesh"])
def test_particles_rain_onto_each_shape_and_stay_outside(kind):
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    b = RigidBodyBuilder()
    mesh = trimesh.creation.icosahedron()
    mesh.apply_scale(0.5)
    if kind == "sphere":
        b.add_sphere(0.4, static=True, q=q)
    elif kind == "box":
        b.add_box((0.5, 0.2, 0.3), static=True, q=q)
    elif kind == "capsule":
        b.add_capsule(0.2, 0.3, static=True, q=q)
    elif kind == "cylinder":
        b.add_cylinder(0.3, 0.25, static=True, q=q)
    else:
        b.add_mesh(mesh.vertices, mesh.faces, static=True, q=q)
    bodies = b.build(device="cpu")
    n = 400
    x0 = np.column_stack([RNG.uniform(-0.4, 0.4, n), RNG.uniform(0.8, 1.5, n), RNG.uniform(-0.4, 0.4, n)])
    p = wa.ParticleSystem(x0, mass=0.01, radius=0.01, device="cpu")
    p.add_force(wa.Gravity())
    p.add_constraint(BodyCollider(bodies, friction=0.5))
    p.add_constraint(wa.Ground(height=-2.0))
    min_d = np.inf
    for _ in range(40):
        p.advance(1 / 60, 8)
        local = _body_frame(bodies, 0, p.positions().astype(float))
        m = mesh if kind != "mesh" else trimesh.Trimesh(bodies.model.meshes[0][0], bodies.model.meshes[0][1])
        d = _sdf(kind, bodies.model.shape_size_host[0], local, m)
        min_d = min(min_d, d.min())
    assert min_d > 0.01 - 2e-3  # particle radius, float32 and one substep of slack
    assert (p.positions()[:, 1] < 0.0).any()  # some slid off the sides and fell past
    # some are still resting on the body: within a particle radius of its surface
    assert (np.abs(d - 0.01) < 3e-3).sum() > 5


def test_bounce_off_a_body_follows_e_squared():
    b = RigidBodyBuilder()
    b.add_sphere(0.5, static=True)
    bodies = b.build(device="cpu")
    e, h0 = 0.6, 1.0
    p = wa.ParticleSystem([[0.0, 0.5 + h0, 0.0]], mass=0.1, radius=0.0, device="cpu")
    p.add_force(wa.Gravity())
    p.add_constraint(BodyCollider(bodies, restitution=e, friction=0.0))
    ys = []
    for _ in range(3000):
        p.advance(5e-4, 1)
        ys.append(p.positions()[0, 1])
    ys = np.array(ys) - 0.5
    i = np.argmin(ys[:1000])  # the first contact
    peak = ys[i : i + 2000].max()
    assert peak == pytest.approx(e * e * h0, rel=0.02)


def test_a_moving_body_sweeps_particles_along_at_its_velocity():
    b = RigidBodyBuilder()
    b.add_box((0.2, 0.5, 0.5), mass=1e6, x=(-1.0, 0.0, 0.0), v=(2.0, 0.0, 0.0))
    bodies = b.build(device="cpu")
    x0 = np.column_stack([np.zeros(50), np.linspace(-0.3, 0.3, 50), np.zeros(50)])
    p = wa.ParticleSystem(x0, mass=0.01, radius=0.01, device="cpu")
    p.add_constraint(BodyCollider(bodies, friction=0.0))
    advance_together([bodies, p], 1.0, 400)  # the body moves first each substep
    local = _body_frame(bodies, 0, p.positions().astype(float))
    d = _sdf("box", bodies.model.shape_size_host[0], local)
    assert d.min() > 0.01 - 2e-3
    # pushed ahead on the face: their velocity along the face normal equals the face's
    n = bodies.rotations()[0][:, 0]
    front = local[:, 0] > 0
    vs = bodies.state.body_v.numpy()[0] + np.cross(
        bodies.state.body_w.numpy()[0], p.positions() - bodies.positions()[0]
    )
    np.testing.assert_allclose((p.velocities()[front] - vs[front]) @ n, 0.0, atol=0.05)
    assert front.sum() > 40


def test_cloth_drapes_on_a_body_and_rides_along_when_it_moves():
    b = RigidBodyBuilder()
    b.add_box((0.3, 0.3, 0.3), mass=1e5, x=(0, 0.3, 0))
    bodies = b.build(device="cpu")
    mesh = wa.ClothMesh.grid_mesh(16, 16, size=(1.2, 1.2), center=(0, 0.75, 0))
    cloth, springs = wa.make_cloth(mesh, density=0.2, ks=(800.0, 200.0, 5.0), kd=(0.05, 0.02, 0.002), device="cpu")
    cloth.add_force(wa.Gravity())
    cloth.add_constraint(BodyCollider(bodies, friction=0.8, thickness=0.005))
    cloth.add_constraint(wa.Ground(friction=0.8))
    sub = wa.sim.cloth.cloth.stable_substeps(cloth, springs, 1 / 60)
    for _ in range(60):
        advance_together([cloth, bodies], 1 / 60, sub)
    top = np.flatnonzero(cloth.positions()[:, 1] > 0.6)
    assert len(top) > 20  # draped over the top face (y = 0.6 + thickness)
    # now the box slides along x at 0.5 m/s; the cloth on top rides with it (friction)
    bodies.state.body_v.assign(np.array([[0.5, 0.0, 0.0]], np.float32))
    bodies.state.body_P.assign(np.array([[0.5e5, 0.0, 0.0]], np.float32))
    x0 = cloth.positions()[top, 0].copy()
    for _ in range(30):
        advance_together([cloth, bodies], 1 / 60, sub)
    dx = cloth.positions()[top, 0] - x0
    assert np.median(dx) == pytest.approx(0.25, abs=0.05)
    local = _body_frame(bodies, 0, cloth.positions().astype(float))
    assert _sdf("box", np.array([0.3, 0.3, 0.3]), local).min() > 0.0


def _pole():
    """A pole hanging from a world pivot at its top (a ball joint), swinging in x."""
    b = RigidBodyBuilder()
    b.add_box((0.03, 1.0, 0.03), mass=5.0, x=(0.0, 2.0, 0.0), q=(0, 0, math.sin(0.3), math.cos(0.3)), name="pole")
    joints = BallJoints([-1], [0], [(0.0, 3.0, 0.0)], [(0.0, 1.0, 0.0)])
    # the pivot is at world (0, 3, 0); place the pole's top there
    R = quat_to_matrix([0, 0, math.sin(0.3), math.cos(0.3)])
    b.rows[0]["x"] = np.array([0.0, 3.0, 0.0]) - R @ np.array([0.0, 1.0, 0.0])
    s = b.build(solver=RigidBodySolver(stages=[ContactSolver(joints=joints, collide=False, warm_start=0.0)]),
                device="cpu")  # fmt: skip
    s.add_force(BodyGravity())
    return s


def test_flag_pinned_to_a_swinging_pole_body_follows_it():
    pole = _pole()
    R = pole.rotations()[0]
    top_local = np.array([0.0, 1.0, 0.0])
    # a flag hanging off the pole's upper half: its pole-side column pinned to body points
    ny, nx = 8, 10
    ys = np.linspace(1.0, 0.0, ny)
    local_pts = np.array([[0.03, y, 0.0] for y in ys])
    edge = pole.positions()[0] + local_pts @ R.T
    grid = wa.ClothMesh.grid_mesh(nx, ny, size=(1.0, 1.0), axes="xy")
    pts = np.concatenate([edge + np.array([k / (nx - 1), 0, 0]) for k in range(nx)])
    order = np.arange(nx * ny).reshape(nx, ny).T.reshape(-1)  # grid is row-major: row j, column k
    mesh = wa.ClothMesh(pts[order], grid.triangles, grid.texcoords, grid=(nx, ny))
    pole_side = np.arange(ny) * nx  # column 0
    cloth, springs = wa.make_cloth(mesh, density=0.15, ks=(400.0, 100.0, 2.0), kd=(0.02, 0.01, 0.001),
                                   pinned=pole_side, device="cpu")  # fmt: skip
    cloth.add_force(wa.Gravity())
    pins = BodyPinTargets(cloth, pole_side, pole, 0, local_pts)
    sub = wa.sim.cloth.cloth.stable_substeps(cloth, springs, 1 / 60)
    angles = []
    for _ in range(90):
        pins.set(1 / 60)
        advance_together([pole, cloth], 1 / 60, sub)
        want, _ = pins.targets()
        np.testing.assert_allclose(cloth.positions()[pole_side], want, atol=3e-3)
        top = pole.positions()[0] + pole.rotations()[0] @ top_local
        np.testing.assert_allclose(top, [0.0, 3.0, 0.0], atol=5e-3)  # the pivot holds
        angles.append(math.atan2(*(pole.rotations()[0] @ [0, 1, 0])[[0, 1]]))
    assert max(angles) - min(angles) > 0.3  # the pole really swung
    assert np.all(np.isfinite(cloth.positions()))


def test_body_pinned_to_a_cloth_corner_moves_with_it():
    mesh = wa.ClothMesh.grid_mesh(10, 10, size=(1.0, 1.0), center=(0, 2.0, 0), axes="xy")
    top = np.flatnonzero(np.isclose(mesh.points[:, 1], 2.5))
    corner = int(np.flatnonzero(np.isclose(mesh.points[:, 1], 1.5) & np.isclose(mesh.points[:, 0], 0.5))[0])
    cloth, springs = wa.make_cloth(mesh, density=0.3, ks=(2000.0, 500.0, 5.0), kd=(0.1, 0.05, 0.001), pinned=top,
                                   device="cpu")  # fmt: skip
    cloth.add_force(wa.Gravity())
    pins = wa.PinTargets(cloth, top)
    b = RigidBodyBuilder()
    b.add_sphere(0.05, mass=0.05, x=mesh.points[corner] - [0, 0.1, 0])
    bodies = b.build(device="cpu")
    bodies.add_force(BodyGravity())
    tie = BodyParticleSprings(bodies, cloth, [0], [[0.0, 0.05, 0.0]], [corner], ks=200.0, kd=1.0, rest_length=0.0)
    cloth.add_force(tie.on_particles)
    bodies.add_force(tie.on_bodies)
    sub = wa.sim.cloth.cloth.stable_substeps(cloth, springs, 1 / 60)
    rest = mesh.points[top]
    corner_x, body_x = [], []
    for f in range(120):
        t0, t1 = f / 60, (f + 1) / 60
        shift = lambda t: rest + [0.4 * math.sin(2 * math.pi * 0.5 * t), 0, 0]  # noqa: E731
        pins.set(shift(t0), shift(t1), 1 / 60)
        advance_together([cloth, bodies], 1 / 60, sub)
        corner_x.append(cloth.positions()[corner].copy())
        body_x.append(bodies.positions()[0] + bodies.rotations()[0] @ [0, 0.05, 0])
    corner_x, body_x = np.array(corner_x), np.array(body_x)
    assert np.ptp(corner_x[:, 0]) > 0.3  # the corner swings with the shaken top edge
    # the body's tie point stays on the corner, sagging by about its weight over k
    gap = body_x - corner_x
    assert np.abs(gap[:, 0]).max() < 0.06 and np.abs(gap[:, 2]).max() < 0.06
    assert np.median(gap[:, 1]) == pytest.approx(-0.05 * 9.81 / 200.0, abs=0.01)


def test_hair_is_combed_by_a_moving_capsule_body_without_passing_through():
    roots = np.column_stack([np.linspace(-0.3, 0.3, 12), np.full(12, 1.0), np.zeros(12)])
    hair, springs, _ = wa.make_hair(roots, np.tile([0.0, -1.0, 0.0], (12, 1)), 0.8, segments=10, device="cpu")
    hair.add_force(wa.Gravity())
    b = RigidBodyBuilder()
    # a capsule lying along z, sweeping along +x through the strands at y = 0.5
    q = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))
    b.add_capsule(0.08, 0.3, mass=1e6, x=(-0.8, 0.5, 0.0), q=q, v=(1.0, 0.0, 0.0))
    bodies = b.build(device="cpu")
    hair.add_constraint(BodyCollider(bodies, friction=0.2))
    sub = wa.sim.cloth.cloth.stable_substeps(hair, springs, 1 / 60)
    x0 = hair.positions().copy()
    worst = np.inf
    for _ in range(60):
        advance_together([bodies, hair], 1 / 60, sub)
        local = _body_frame(bodies, 0, hair.positions().astype(float))
        worst = min(worst, _sdf("capsule", bodies.model.shape_size_host[0], local).min())
    assert worst > 0.002 - 2e-3  # hair particle radius
    assert (hair.positions()[:, 0] - x0[:, 0]).max() > 0.2  # strands were swept along


def _rain_on_a_moving_pile(broad, threads=1, steps=30):
    from warpanim import parallel

    rng = np.random.default_rng(7)
    b = RigidBodyBuilder()
    for k in range(40):  # overlapping shapes, so particles touch two bodies at once
        x = (rng.uniform(-0.6, 0.6), rng.uniform(0.0, 0.4), rng.uniform(-0.6, 0.6))
        [b.add_sphere, lambda r, **kw: b.add_box((r, 0.6 * r, 0.8 * r), **kw), lambda r, **kw: b.add_capsule(
            0.5 * r, r, **kw)][k % 3](rng.uniform(0.08, 0.2), x=x, q=rng.normal(size=4), v=(0.3, 0.0, -0.2),
                                     w=(0.0, 2.0, 1.0))  # fmt: skip
    bodies = b.build(device="cpu")  # no gravity, no contacts: they drift and spin through the rain
    n = 3000
    x0 = np.column_stack([rng.uniform(-0.8, 0.8, n), rng.uniform(0.5, 1.5, n), rng.uniform(-0.8, 0.8, n)])
    p = wa.ParticleSystem(x0, mass=0.01, radius=0.012, device="cpu")
    p.add_force(wa.Gravity())
    p.add_constraint(BodyCollider(bodies, indices=np.arange(40)[::-1].copy(), thickness=0.005, friction=0.4,
                                  broad=broad))  # fmt: skip
    with parallel.using_threads(threads):
        for _ in range(steps):
            advance_together([bodies, p], 1 / 60, 4)
    return p.positions(), p.velocities()


def test_body_collider_through_the_hash_grid_matches_brute_force_bit_for_bit():
    xg, vg = _rain_on_a_moving_pile("grid")
    xb, vb = _rain_on_a_moving_pile("brute")
    assert np.array_equal(xg, xb) and np.array_equal(vg, vb)
    x2, v2 = _rain_on_a_moving_pile("grid", threads=2)
    assert np.array_equal(xg, x2) and np.array_equal(vg, v2)
    assert np.isfinite(xg).all() and (xg[:, 1] < 0.4).any()  # the rain reached the bodies
    with pytest.raises(wa.WarpanimError, match="broad"):
        BodyCollider(None, indices=[], broad="octree")
