"""Grid finite-difference operators: second order on analytic fields (halving dx
quarters the error, boundaries included), and the identities div curl = 0,
curl grad = 0 to round-off."""

import numpy as np
import pytest

from warpanim.sim.grid import ops


def _grid(n, dim=3):
    dx = 1.0 / n
    c = (np.arange(n) + 0.5) * dx
    return dx, np.meshgrid(*([c] * dim), indexing="ij")


def _order(errs):
    return [np.log2(a / b) for a, b in zip(errs, errs[1:])]


def _s(x, y, z):
    return np.sin(2 * x + 0.3) * np.cos(3 * y) * np.exp(z)


def test_gradient_is_second_order_including_boundaries():
    errs = []
    for n in (8, 16, 32):
        dx, (x, y, z) = _grid(n)
        g = ops.gradient(_s(x, y, z), dx, device="cpu")
        exact = [
            2 * np.cos(2 * x + 0.3) * np.cos(3 * y) * np.exp(z),
            -3 * np.sin(2 * x + 0.3) * np.sin(3 * y) * np.exp(z),
            _s(x, y, z),
        ]
        errs.append(max(np.abs(a - b).max() for a, b in zip(g, exact)))
    assert all(1.8 < p < 2.3 for p in _order(errs)), (errs, _order(errs))


def test_laplacian_is_second_order_including_boundaries():
    errs = []
    for n in (8, 16, 32):
        dx, (x, y, z) = _grid(n)
        lap = ops.laplacian(_s(x, y, z), dx, device="cpu")
        errs.append(np.abs(lap - (-4 - 9 + 1) * _s(x, y, z)).max())
    assert all(1.7 < p < 2.4 for p in _order(errs)), (errs, _order(errs))


def test_divergence_and_curl_are_second_order():
    derr, cerr = [], []
    for n in (8, 16, 32):
        dx, (x, y, z) = _grid(n)
        v = [np.sin(y) * z, np.cos(x) * x * z, np.sin(x + y + z)]
        div = ops.divergence(v, dx, device="cpu")
        derr.append(np.abs(div - np.cos(x + y + z)).max())
        c = ops.curl(v, dx, device="cpu")
        exact = [
            np.cos(x + y + z) - np.cos(x) * x,
            np.sin(y) - np.cos(x + y + z),
            (-np.sin(x) * x + np.cos(x)) * z - np.cos(y) * z,
        ]
        cerr.append(max(np.abs(a - b).max() for a, b in zip(c, exact)))
    assert all(1.8 < p < 2.3 for p in _order(derr)), derr
    assert all(1.8 < p < 2.3 for p in _order(cerr)), cerr


def test_div_curl_and_curl_grad_vanish_to_round_off():
    dx, (x, y, z) = _grid(20)
    rng = np.random.default_rng(1)
    v = [rng.standard_normal(x.shape) for _ in range(3)]  # even a rough field
    assert (
        np.abs(ops.divergence(ops.curl(v, dx, device="cpu"), dx, device="cpu")).max()
        < 1e-6 * np.abs(v[0]).max() / dx**2 * 10
    )
    s = rng.standard_normal(x.shape)
    cg = ops.curl(ops.gradient(s, dx, device="cpu"), dx, device="cpu")
    assert max(np.abs(c).max() for c in cg) < 1e-6 * np.abs(s).max() / dx**2 * 10


def test_mac_divergence_and_face_gradient_are_second_order_at_their_points():
    derr, gerr = [], []
    for n in (8, 16, 32):
        dx = 1.0 / n
        c = (np.arange(n) + 0.5) * dx
        f = np.arange(n + 1) * dx
        xu, yu = np.meshgrid(f, c, indexing="ij")
        xv, yv = np.meshgrid(c, f, indexing="ij")
        xc, yc = np.meshgrid(c, c, indexing="ij")
        div = ops.mac_divergence(np.sin(3 * xu) * yu, np.cos(2 * yv) * xv, dx=dx, device="cpu")
        derr.append(np.abs(div - (3 * np.cos(3 * xc) * yc - 2 * np.sin(2 * yc) * xc)).max())
        g = ops.mac_gradient_x(np.sin(3 * xc + yc), dx, device="cpu")
        gerr.append(np.abs(g - 3 * np.cos(3 * xu[1:-1] + yu[1:-1])).max())
    assert all(1.8 < p < 2.3 for p in _order(derr)), derr
    assert all(1.8 < p < 2.3 for p in _order(gerr)), gerr


def test_operators_refuse_nan_and_bad_shapes():
    from warpanim.errors import ValidationError

    a = np.zeros((4, 4, 4))
    a[1, 2, 3] = np.nan
    with pytest.raises(ValidationError, match="not finite"):
        ops.laplacian(a, 0.1, device="cpu")
    with pytest.raises(ValidationError, match="dx"):
        ops.gradient(np.zeros((4, 4)), 0.0, device="cpu")
    with pytest.raises(ValidationError, match="v: expected shape"):
        ops.mac_divergence(np.zeros((5, 4)), np.zeros((4, 4)), dx=0.1, device="cpu")
