"""A moving body's boundary particles carry its rigid velocity field ``V + w x (x_b - X)`` (what
the fluid's boundary viscosity and friction see), checked in float64 against their positions."""

import numpy as np

import warpanim as wa
from warpanim.sim.coupling.sph_rigid import RigidBoundary
from warpanim.sim.rigid.bodies import RigidBodyBuilder
from warpanim.sim.sph.dfsph import DFSPHFluid
from warpanim.sim.sph.fluid import calibrated_mass, lattice

D, DT = 0.04, 2e-3


def test_a_spinning_translating_box_gives_its_boundary_particles_v_plus_w_cross_r():
    bb = RigidBodyBuilder()
    q = np.array([0.2, -0.3, 0.1, 0.9])
    bb.add_box((0.1, 0.05, 0.03), density=800.0, x=(0.16, 0.5, -0.16), q=q / np.linalg.norm(q),
               v=(0.3, -0.2, 1.0), w=(4.0, -7.0, 20.0))  # fmt: skip
    bodies = bb.build(device="cpu")
    rb = RigidBoundary(bodies, D / 2)
    s = wa.ParticleSystem(lattice((0, 0, 0), (0.16, 0.16, 0.16), D), mass=calibrated_mass(D, 2 * D, 1000.0),
                          radius=D / 2, device="cpu")  # fmt: skip
    fluid = s.set_solver(DFSPHFluid(2 * D, D, DT, max_speed=3.0, boundary=rb.boundary))
    rb.attach(s, fluid)
    s.step(DT)
    st = bodies.state
    X, V, W = (getattr(st, k).numpy()[0].astype(np.float64) for k in ("body_x", "body_v", "body_w"))
    xb = fluid.boundary.x.numpy()[rb.first :].astype(np.float64)
    vb = fluid.boundary.v.numpy()[rb.first :].astype(np.float64)
    want = V + np.cross(W, xb - X)
    err = np.abs(vb - want).max() / np.abs(want).max()
    assert len(vb) == rb.count > 50
    assert err < 1.1e-6, err  # measured 3.7e-7 (float32); without w x r the error is ~100%
