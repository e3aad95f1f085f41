"""Renamed calls keep working for one release, with a DeprecationWarning naming the new form."""

from __future__ import annotations

import numpy as np
import pytest

import warpanim as wa


def _sphere_field(n=12):
    x = np.linspace(-1.0, 1.0, n)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    return (np.sqrt(X * X + Y * Y + Z * Z) - 0.6).astype(np.float32), x


def test_marching_cubes_old_argument_order_warns_and_extracts_the_same_surface():
    f, x = _sphere_field()
    new = wa.MarchingCubes((x[0],) * 3, x[1] - x[0], f.shape, device="cpu").extract(f, 0.0)
    with pytest.warns(DeprecationWarning, match=r"MarchingCubes\(origin, spacing, shape\)"):
        old = wa.MarchingCubes(f.shape, x[1] - x[0], (float(x[0]),) * 3, device="cpu").extract(f, 0.0)
    assert len(new[0]) > 100
    for a, b in zip(new, old):
        assert np.array_equal(a, b)


def test_grid_fluid_is_now_make_grid_fluid_and_unpacking_the_system_still_gives_model_and_state():
    s = wa.make_grid_fluid((8, 8), 0.1, device="cpu")
    assert isinstance(s, wa.GridSystem)
    with pytest.warns(DeprecationWarning, match="grid_fluid is now make_grid_fluid"):
        old = wa.grid_fluid((8, 8), 0.1, device="cpu")
    assert type(old) is type(s) and old.model.shape == s.model.shape
    with pytest.warns(DeprecationWarning, match="build_grid"):
        m, st = wa.make_grid_fluid((8, 8), 0.1, device="cpu")
    m2, st2 = wa.build_grid((8, 8), 0.1, device="cpu")
    assert m.shape == m2.shape and np.array_equal(st.u.numpy(), st2.u.numpy())
