"""positions()/velocities() mean the same in every system: a host copy, in the dtype
the state stores (float32), that later steps leave alone and that writing into leaves
the state alone too. Particles, cloth, hair and SPH fluids share ParticleSystem's;
rigid bodies have their own."""

import numpy as np
import pytest

import warpanim as wa
from warpanim.sim.cloth.cloth import ClothMesh, make_cloth
from warpanim.sim.cloth.hair import make_hair
from warpanim.sim.particles.system import ParticleSystem
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.sph.fluid import lattice, make_fluid


def _particles():
    s = ParticleSystem(np.array([[0.0, 1.0, 0.0], [1.0, 2.0, 0.0], [2.0, 3.0, 0.5]]), device="cpu")
    s.add_force(wa.Gravity())
    return s


def _cloth():
    s, _ = make_cloth(ClothMesh.grid_mesh(3, 3), pinned=[0], device="cpu")
    s.add_force(wa.Gravity())
    return s


def _hair():
    s, _, _ = make_hair([[0.0, 1.6, 0.0], [0.1, 1.6, 0.0]], [[1.0, 0.0, 0.0]] * 2, 0.2, segments=4, device="cpu")
    s.add_force(wa.Gravity())
    return s


def _fluid():
    s, _ = make_fluid(lattice((0, 0, 0), (0.2, 0.2, 0.2), 0.05), 0.05, device="cpu")
    s.add_force(wa.Gravity())
    return s


def _bodies():
    b = RigidBodyBuilder()
    b.add_box((0.2, 0.3, 0.4), x=(0.0, 2.0, 0.0), w=(1.0, 2.0, 0.5))
    b.add_sphere(0.3, x=(1.0, 2.0, 0.0), v=(1.0, 0.0, 0.0))
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    return s


PARTICLE_KINDS = {"particles": _particles, "cloth": _cloth, "hair": _hair, "sph": _fluid}


@pytest.mark.parametrize("kind", list(PARTICLE_KINDS))
def test_particle_positions_and_velocities_are_float32_copies_that_a_step_leaves_alone(kind):
    s = PARTICLE_KINDS[kind]()
    s.step(1e-3)
    got = {"positions": s.positions(), "velocities": s.velocities(), "ids": s.ids()}
    kept = {k: v.copy() for k, v in got.items()}
    n = s.count
    assert got["positions"].dtype == np.float32 and got["positions"].shape == (n, 3)
    assert got["velocities"].dtype == np.float32 and got["velocities"].shape == (n, 3)
    assert got["ids"].dtype == np.int64 and got["ids"].shape == (n,)
    s.step(1e-3)
    for k in got:
        assert np.array_equal(got[k], kept[k]), k  # the step did not reach the returned arrays
    assert not np.array_equal(s.positions(), kept["positions"])  # but the state moved on
    got["positions"][:] = np.nan  # and writing into a copy leaves the state alone
    assert np.all(np.isfinite(s.state.x.numpy()))


def test_the_live_view_is_still_the_state_array():
    s = _particles()
    live = s.state.x.numpy()
    s.step(1e-2)
    assert np.array_equal(live, s.positions())


def test_body_positions_velocities_orientations_are_float32_copies_that_a_step_leaves_alone():
    s = _bodies()
    s.advance(1 / 60, 2)
    got = {
        "positions": s.positions(),
        "velocities": s.velocities(),
        "angular_velocities": s.angular_velocities(),
        "orientations": s.orientations(),
    }
    kept = {k: v.copy() for k, v in got.items()}
    for k, width in (("positions", 3), ("velocities", 3), ("angular_velocities", 3), ("orientations", 4)):
        assert got[k].dtype == np.float32 and got[k].shape == (s.count, width), k
    s.advance(1 / 60, 2)
    for k in got:
        assert np.array_equal(got[k], kept[k]), k
    assert not np.array_equal(s.positions(), kept["positions"])
    assert np.array_equal(s.velocities(), s.state.body_v.numpy())  # the centre-of-mass velocity, world frame
    assert s.rotations().dtype == np.float64 and s.rotations().shape == (s.count, 3, 3)


def test_body_velocities_are_the_centre_of_mass_rate_of_change():
    s = _bodies()
    dt = 1 / 600
    x0 = s.positions().astype(np.float64)
    s.step(dt)
    v1 = s.velocities().astype(np.float64)  # symplectic Euler: x1 = x0 + v1 dt
    np.testing.assert_allclose((s.positions() - x0) / dt, v1, atol=1e-3)
