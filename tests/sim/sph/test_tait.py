"""WCSPH's equation of state: p = B ((rho / rho0)^7 - 1), B = rho0 c^2 / 7, clamped at 0."""

import numpy as np
import pytest

from warpanim.sim.sph.fluid import box_boundary, lattice, make_fluid


def _check(fluid):
    rho = fluid.rho.numpy().astype(np.float64)
    p = fluid.p.numpy().astype(np.float64)
    assert fluid.B == pytest.approx(fluid.rho0 * fluid.c**2 / 7.0, rel=1e-12)
    want = np.maximum(fluid.B * ((rho / fluid.rho0) ** 7 - 1.0), 0.0)
    compressed = rho > 1.01 * fluid.rho0
    assert compressed.sum() > 50, compressed.sum()
    err = np.abs(p - want).max() / want.max()
    np.testing.assert_allclose(fluid.p_over_rho2.numpy(), p / rho**2, rtol=1e-5)
    return err


def test_tait_pressure_of_a_squeezed_block_follows_the_seventh_power():
    d = 0.05
    x = lattice((0, 0, 0), (0.5, 0.5, 0.5), d) * 0.96  # squeezed 4%: rho up to ~1.13 rho0
    s, fluid = make_fluid(x, d, device="cpu")
    fluid.update_density(s.model, s.state)
    err = _check(fluid)
    # measured 8.1e-7 relative (float32 powers of rho); the exponent 6 is off by ~11%
    assert err < 2.4e-6, err


def test_tait_pressure_beside_a_boundary_follows_the_seventh_power():
    d = 0.05
    x = lattice((0.05, 0.0, 0.05), (0.45, 0.4, 0.45), d) * 0.96 + [0.0, 0.03, 0.0]
    wall = box_boundary((0, 0, 0), (0.5, 0.6, 0.5), d / 2)
    s, fluid = make_fluid(x, d, boundary=wall, boundary_spacing=d / 2, device="cpu")
    fluid.update_density(s.model, s.state)
    err = _check(fluid)
    assert err < 2.4e-6, err  # measured 8.2e-7
