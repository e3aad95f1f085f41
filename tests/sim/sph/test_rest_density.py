"""Interior density of a lattice with the physical mass ``rho0 d^3`` (not the calibrated one):
the kernel sum over the lattice, against each kernel's closed form summed in float64."""

import numpy as np
import pytest

import warpanim as wa
from warpanim.sim.sph.fluid import SPHFluid, lattice

D, RHO0 = 0.05, 1000.0


def _w(kernel, r, h):
    """The density kernels' closed forms (the docstring of kernels/sim/sph/common.py)."""
    q = r / h
    if kernel == "cubic":
        w = np.where(q <= 0.5, 6 * q**3 - 6 * q**2 + 1, 2 * (1 - q) ** 3)
        return np.where(q <= 1, 8 / (np.pi * h**3) * w, 0.0)
    if kernel == "wendland":
        return np.where(q <= 1, 21 / (2 * np.pi * h**3) * (1 - q) ** 4 * (1 + 4 * q), 0.0)
    return np.where(q <= 1, 315 / (64 * np.pi * h**9) * (h * h - r * r) ** 3, 0.0)  # Müller's poly6


@pytest.mark.parametrize("kernel", ["cubic", "wendland", "muller"])
def test_interior_density_of_a_lattice_of_mass_rho0_d3_is_the_float64_kernel_sum(kernel):
    h = 2 * D
    x = lattice((0, 0, 0), (0.6, 0.6, 0.6), D)
    s = wa.ParticleSystem(x, mass=RHO0 * D**3, radius=D / 2, device="cpu")
    fluid = s.set_solver(SPHFluid(h, spacing=D, kernel=kernel))
    fluid.update_density(s.model, s.state)
    interior = np.all(np.abs(x - 0.3) < 0.3 - h, axis=1)
    g = np.arange(-2, 3) * D
    offsets = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    want = RHO0 * D**3 * _w(kernel, np.linalg.norm(offsets, axis=1), h).sum()
    rho = fluid.rho.numpy()[interior].astype(np.float64)
    err = np.abs(rho / want - 1).max()
    assert interior.sum() > 20
    # measured 9.7e-7 .. 1.1e-6 (float32 sums); the sums themselves are 1 - 2.8e-5 (cubic),
    # 1 + 3.4% (Wendland), 1 + 0.98% (Müller) of rho0: what calibrated_mass corrects
    assert err < 3.2e-6, err
