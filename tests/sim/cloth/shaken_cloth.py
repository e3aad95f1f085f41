"""A 12x12 cloth with jittered positions and random velocities, and its energy
(kinetic plus spring potential, float64): the set-up of the energy-bound tests."""

import numpy as np

import warpanim as wa


def shaken_cloth(kd, **cloth):
    """``(system, springs, energy)`` where ``energy()`` is the current total energy (J)."""
    mesh = wa.ClothMesh.grid_mesh(12, 12)
    rng = np.random.default_rng(0)
    s, springs = wa.make_cloth(mesh, ks=(500.0, 100.0, 10.0), kd=kd, device="cpu", **cloth)
    s.state.x.assign((mesh.points + rng.normal(0, 0.01, mesh.points.shape)).astype(np.float32))
    s.state.v.assign(rng.normal(0, 0.5, mesh.points.shape).astype(np.float32))
    pairs = springs.pairs.numpy()
    ks, rest = springs.ks.numpy().astype(np.float64), springs.rest_length.numpy().astype(np.float64)
    m = s.model.mass_host

    def energy():
        x, v = s.positions().astype(np.float64), s.velocities().astype(np.float64)
        ln = np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)
        return 0.5 * (m[:, None] * v * v).sum() + 0.5 * (ks * (ln - rest) ** 2).sum()

    return s, springs, energy
