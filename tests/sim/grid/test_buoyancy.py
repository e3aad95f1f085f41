"""Smoke buoyancy on the vertical faces against Fedkiw, Stam & Jensen 2001 eq. 8:
``f = -alpha rho + beta (T - T_amb)`` with rho and T averaged onto each y face."""

import numpy as np

from warpanim.sim.grid.forces import Buoyancy
from warpanim.sim.grid.model import build_grid


def test_buoyancy_is_minus_alpha_rho_plus_beta_t_minus_ambient_on_every_y_face():
    rng = np.random.default_rng(6)
    shape = (6, 5, 4)
    rho, T = rng.uniform(0, 2, shape), rng.uniform(-1, 3, shape)
    m, s = build_grid(shape, 0.1, density=rho, temperature=T, device="cpu")
    s.fv.zero_()
    alpha, beta, amb = 0.7, 0.4, 0.5
    Buoyancy(alpha, beta, amb).apply(m, s)
    got = s.fv.numpy().astype(np.float64)
    # y faces j = 0 .. ny: the mean of the cells below and above (the end cells at the walls)
    lo = np.clip(np.arange(shape[1] + 1) - 1, 0, shape[1] - 1)
    hi = np.clip(np.arange(shape[1] + 1), 0, shape[1] - 1)
    face = lambda a: 0.5 * (a[:, lo, :] + a[:, hi, :])  # noqa: E731
    want = -alpha * face(rho) + beta * (face(T) - amb)
    err = np.abs(got - want).max()
    # measured 1.7e-7 (float32 of values up to ~1.5); a sign slip on either term is off by ~1
    assert got.shape == want.shape and err < 5e-7, err
