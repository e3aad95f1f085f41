"""Rigid bodies as moving Akinci boundaries of SPH fluid: they push it, and (two-way) it pushes back."""

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.sim.coupling.body_springs import advance_together
from warpanim.sim.coupling.sph_rigid import RigidBoundary
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.sph.dfsph import DFSPHFluid
from warpanim.sim.sph.fluid import boundary_gap, calibrated_mass, fluid_box_boundary, lattice
from warpanim.sim.sph.pcisph import PCISPHFluid

D, DT = 0.04, 2e-3


def _blob_and_ball(two_way: bool, solver=DFSPHFluid):
    """A 0.32 m cube of fluid at rest in zero gravity and a 0.08 m ball (500 kg/m^3) flying into it at 1.5 m/s."""
    x = lattice((0, 0, 0), (0.32, 0.32, 0.32), D)
    bb = RigidBodyBuilder()
    bb.add_sphere(0.08, density=500.0, x=(0.16, 0.16, -0.2), v=(0.0, 0.0, 1.5))
    bodies = bb.build(device="cpu")
    rb = RigidBoundary(bodies, D / 2, two_way=two_way)
    s = wa.ParticleSystem(x, mass=calibrated_mass(D, 2 * D, 1000.0), radius=D / 2, device="cpu")
    fluid = s.set_solver(solver(2 * D, D, DT, max_speed=2.0, boundary=rb.boundary))
    rb.attach(s, fluid)
    return s, bodies, rb


def _momentum(s, bodies):
    fluid = (s.model.mass_host[:, None] * s.velocities().astype(np.float64)).sum(0)
    return fluid, bodies.model.mass_host[0] * bodies.state.body_v.numpy()[0].astype(np.float64)


@pytest.mark.parametrize("solver", [DFSPHFluid, PCISPHFluid])
def test_a_ball_pushes_fluid_aside_and_fluid_plus_ball_keep_their_momentum(solver):
    s, bodies, rb = _blob_and_ball(two_way=True, solver=solver)
    p0 = sum(_momentum(s, bodies))
    for _ in range(150):  # 0.3 s: the ball enters the blob
        advance_together([s, bodies], DT, 1)
        r = np.linalg.norm(s.positions() - bodies.state.body_x.numpy()[0], axis=1)
        assert r.min() > 0.08 - 0.25 * D  # fluid stays out of the ball (measured >= 0.080 m; its particles at 0.056)
    fluid, ball = _momentum(s, bodies)
    np.testing.assert_allclose(fluid + ball, p0, atol=5e-7 * abs(p0[2]))  # opposite impulses: measured 5e-8, 1.6e-7
    assert ball[2] < 0.4 * p0[2] and fluid[2] > 0.6 * p0[2]  # it gave most of its momentum away (0.27 left)


def test_one_way_the_ball_keeps_its_velocity_and_still_pushes():
    s, bodies, rb = _blob_and_ball(two_way=False)
    for _ in range(100):
        advance_together([s, bodies], DT, 1)
    np.testing.assert_allclose(bodies.state.body_v.numpy()[0], (0.0, 0.0, 1.5), atol=1e-6)
    fluid, _ = _momentum(s, bodies)
    assert fluid[2] > 0.5  # kg m/s: the fluid was pushed along +z
    r = np.linalg.norm(s.positions() - bodies.state.body_x.numpy()[0], axis=1)
    assert r.min() > 0.08 - 0.25 * D  # measured 0.077 m at the end


def test_a_submerged_box_feels_the_buoyancy_of_its_own_volume():
    # a fixed 0.16 x 0.12 x 0.16 m box in a resting tank (gravity on). Its particles sit
    # e = gap - d/2 inside its faces, where the fluid's volume ends, so the water it keeps out
    # is the particle box grown by e with rounded edges: Steiner's formula for a box's
    # parallel body, V = abc + 2 (ab + bc + ca) e + pi (a + b + c) e^2 + 4/3 pi e^3
    W, H, d = 0.4, 0.44, D
    gap = boundary_gap(d, 2 * d, "cubic")
    he, c = np.array([0.08, 0.06, 0.08]), np.array([W / 2, 0.2, W / 2])
    x = lattice((0, 0, 0), (W, H, W), d)
    x = x[np.any(np.abs(x - c) > he + gap, axis=1)]
    walls, _, _ = fluid_box_boundary((0, 0, 0), (W, H + 0.3, W), d, kernel="cubic")
    bb = RigidBodyBuilder()
    bb.add_box(he, density=1000.0, x=tuple(c), static=True)
    bodies = bb.build(device="cpu")
    rb = RigidBoundary(bodies, d / 2, static=walls)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0), radius=d / 2, device="cpu")
    s.add_force(wa.Gravity())
    fluid = s.set_solver(DFSPHFluid(2 * d, d, DT, max_speed=3.0, viscosity=1.0, boundary=rb.boundary))
    rb.attach(s, fluid)
    F, T = [], []
    for k in range(500):
        advance_together([s, bodies], DT, 1)
        if k >= 250:  # the second half second, time-averaged (per-step pressure noise)
            f, t = rb.wrench()
            F.append(f[0])
            T.append(t[0])
    F, T = np.mean(F, 0), np.mean(T, 0)
    g = 1000.0 * 9.81
    a, b, c = 2 * (he - rb.inset)
    e = gap - 0.5 * d
    steiner = a * b * c + 2 * (a * b + b * c + c * a) * e + np.pi * (a + b + c) * e**2 + 4 / 3 * np.pi * e**3
    assert rb.inset == pytest.approx(e)
    assert F[1] == pytest.approx(g * steiner, rel=0.06)  # measured 0.944 (was 0.96): the README's 4% is not met
    assert F[1] < g * np.prod(2 * he)  # the sharp-cornered box's 30.1 N bounds it
    assert np.abs(F[[0, 2]]).max() < 0.05 * F[1]  # no sideways push
    assert np.abs(T).max() < 0.05 * F[1] * he.min()  # nor a turn (N m)


def test_bad_coupling_is_refused():
    bb = RigidBodyBuilder()
    bb.add_box((0.1, 0.1, 0.1), density=500.0)
    bodies = bb.build(device="cpu")
    with pytest.raises(ValidationError, match="body_ids"):
        RigidBoundary(bodies, 0.02, body_ids=[0, 3])
    rb = RigidBoundary(bodies, 0.02)
    x = lattice((0.3, 0.3, 0.3), (0.46, 0.46, 0.46), D)
    s = wa.ParticleSystem(x, mass=calibrated_mass(D, 2 * D, 1000.0), radius=D / 2, device="cpu")
    with pytest.raises(ValidationError, match="boundary=rigid_boundary.boundary"):
        rb.attach(s, s.set_solver(DFSPHFluid(2 * D, D, DT)))


def test_a_spinning_box_stirs_the_fluid_and_fluid_plus_box_keep_their_angular_momentum():
    # pair forces along x_i - x_b: central, so angular momentum about any point is kept
    x = lattice((0, 0, 0), (0.32, 0.32, 0.32), D)
    bb = RigidBodyBuilder()
    bb.add_box((0.1, 0.03, 0.03), density=800.0, x=(0.16, 0.16, -0.16), v=(0.0, 0.0, 1.0), w=(0.0, 0.0, 20.0))
    bodies = bb.build(device="cpu")
    rb = RigidBoundary(bodies, D / 2)
    s = wa.ParticleSystem(x, mass=calibrated_mass(D, 2 * D, 1000.0), radius=D / 2, device="cpu")
    rb.attach(s, s.set_solver(DFSPHFluid(2 * D, D, DT, max_speed=3.0, boundary=rb.boundary)))

    def angular():
        m = s.model.mass_host[:, None]
        fluid = (m * np.cross(s.positions().astype(np.float64), s.velocities().astype(np.float64))).sum(0)
        st = bodies.state
        X, P, L = (getattr(st, k).numpy()[0].astype(np.float64) for k in ("body_x", "body_P", "body_L"))
        return fluid, L + np.cross(X, P), L

    f0, b0, spin0 = angular()
    for _ in range(120):
        advance_together([s, bodies], DT, 1)
    f1, b1, spin1 = angular()
    np.testing.assert_allclose(f1 + b1, f0 + b0, atol=1e-4 * np.abs(b0).max())  # measured 4e-6
    assert spin1[2] < 0.8 * spin0[2]  # the fluid slowed its spin (measured to 0.63)
    assert np.abs(f1 - f0).max() > 0.1 * np.abs(b0).max()  # ...and took up what it lost


def test_floating_scene_drops_a_box_that_floats_at_its_archimedes_draft(tmp_path):
    from pxr import Usd, UsdGeom

    from warpanim.scene import load_scene_module, run_scene

    mod = load_scene_module("floating")
    sc = mod.build(mod.Config(frames=48, device="cpu"))  # 2 s: dropped 0.1 m, it splashes and settles
    stage = Usd.Stage.Open(str(run_scene(sc, tmp_path / "floating.usdc")))
    box = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Box/Box"))
    assert box and len(box.GetTimeSamples()) == 48
    assert len(stage.GetPrimAtPath("/World/Water").GetAttribute("points").Get(47)) == sc.system.count
    assert sc.system.constraints == [] and sc.bodies.model.body_count == 1  # no contact guard anywhere
    he, d = sc.half_extents, sc.d
    X, v = sc.bodies.positions()[0], sc.bodies.state.body_v.numpy()[0]
    p = sc.system.positions()
    far = np.max(np.abs(p[:, [0, 2]] - X[[0, 2]]), axis=1) > he[0] + 2 * d  # the open water around it
    top = p[far, 1].max()
    surface = p[far & (p[:, 1] > top - 0.5 * d), 1].mean() + 0.5 * d  # half a spacing above the top layer
    draft = surface - (X[1] - he[1])
    assert draft == pytest.approx(500.0 / 1000.0 * 2 * he[1], rel=0.12)  # 0.05 m; measured 0.046 (0.92)
    assert np.abs(v).max() < 0.1  # settled (m/s)
    with pytest.raises(ValidationError, match="too small for the fluid's spacing"):
        mod.build(mod.Config(frames=1, half_extents=(0.1, 0.02, 0.1), device="cpu"))


def test_a_ball_that_leaves_a_wall_gets_back_its_isolated_boundary_volume():
    # a ball built touching a wall of boundary particles shares its volume with the wall there
    # (psi_b = rho0 / sum W over every boundary particle); flown away, its particles' volumes
    # must become those of the same ball alone (recomputed each step, as SPlisHSPlasH does)
    wall = np.stack(np.meshgrid(np.arange(-0.3, 0.3, D / 2), np.arange(-0.3, 0.3, D / 2), [0.0]), -1).reshape(-1, 3)

    def ball_fluid(with_wall: bool, z: float, vz: float):
        bb = RigidBodyBuilder()
        bb.add_sphere(0.08, density=500.0, x=(0.0, 0.0, z), v=(0.0, 0.0, vz))
        bodies = bb.build(device="cpu")
        rb = RigidBoundary(bodies, D / 2, static=wall if with_wall else None, two_way=False)
        x = lattice((0.5, 0.5, 0.5), (0.58, 0.58, 0.58), D)  # a few fluid particles far away
        s = wa.ParticleSystem(x, mass=calibrated_mass(D, 2 * D, 1000.0), radius=D / 2, device="cpu")
        fluid = s.set_solver(DFSPHFluid(2 * D, D, DT, max_speed=2.0, boundary=rb.boundary))
        rb.attach(s, fluid)
        return s, bodies, rb, fluid

    s, bodies, rb, fluid = ball_fluid(True, 0.07, 2.0)  # its particles 0.056 m from its centre: 0.014 m off the wall
    near = fluid.psi.numpy()[rb.first :].copy()
    _, _, _, alone = ball_fluid(False, 0.07, 0.0)
    isolated = alone.psi.numpy().copy()
    assert near.min() < 0.9 * isolated.min()  # the wall covers part of the ball's support
    for _ in range(100):  # 0.2 s at 2 m/s: 0.4 m from the wall
        advance_together([s, bodies], DT, 1)
    np.testing.assert_allclose(fluid.psi.numpy()[rb.first :], isolated, rtol=1e-5)


def test_friction_against_the_floor_alone_slows_a_sliding_layer_and_the_frictionless_walls_do_not():
    # a thin layer sliding at 1 m/s along x over a floor, between side walls; per-particle nu_b:
    # floor rough, walls frictionless. All-zero friction equals the scalar default bit for bit.
    lo, hi = np.zeros(3), np.array([1.2, 0.24, 0.24])
    gap = boundary_gap(D, 2 * D, "cubic")
    walls, wlo, whi = fluid_box_boundary(lo, hi, D)
    x = lattice(lo, (0.4, 0.08, 0.24), D)  # 0.4 m long: it slides 0.12 m, clear of the far wall

    def run(nu_b, steps=60):
        v = np.tile([1.0, 0.0, 0.0], (len(x), 1))
        s = wa.ParticleSystem(x, v, mass=calibrated_mass(D, 2 * D, 1000.0), radius=D / 2, device="cpu")
        s.add_force(wa.Gravity())
        s.set_solver(DFSPHFluid(2 * D, D, DT, max_speed=2.0, boundary=walls, boundary_viscosity=nu_b))
        for _ in range(steps):
            s.step(DT)
        return s.velocities().astype(np.float64)

    floor = walls[:, 1] < wlo[1] + 1e-9
    assert gap > 0.0 and floor.sum() > 0
    free = run(0.0)
    np.testing.assert_array_equal(run(np.zeros(len(walls))), free)
    rough = run(np.where(floor, 0.01, 0.0))
    everywhere = run(0.01)
    # the floor brakes the layer; walls that are frictionless too leave everywhere-friction slower still
    assert (
        free[:, 0].mean() > 0.97
    )  # frictionless: it keeps its speed (measured 0.999; floor only 0.66, everywhere 0.52)
    assert rough[:, 0].mean() < free[:, 0].mean() - 0.05
    assert everywhere[:, 0].mean() < rough[:, 0].mean() - 0.02


def test_bad_per_particle_boundary_friction_is_refused():
    walls, _, _ = fluid_box_boundary(np.zeros(3), np.full(3, 0.2), D)
    for bad, what in ((np.zeros(len(walls) - 1), "shape"), (np.full(len(walls), -1.0), "negative")):
        with pytest.raises(ValidationError, match=what):
            DFSPHFluid(2 * D, D, DT, boundary=walls, boundary_viscosity=bad)
    nan = np.zeros(len(walls))
    nan[3] = np.nan
    with pytest.raises(ValidationError):
        DFSPHFluid(2 * D, D, DT, boundary=walls, boundary_viscosity=nan)
