"""Host entry points for the grid finite-difference operators
(:mod:`warpanim.kernels.sim.grid.ops`): gradient, divergence, curl, Laplacian on
cell-centred fields, and the MAC divergence/gradient, each a single launch.

Arrays are ``[nx, ny, nz]`` (scalars) or three such arrays (vectors), spacing
``dx`` m; results come back as float64 numpy arrays in 1/m (or 1/m^2).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...device import resolve_device
from ...errors import ValidationError
from ...kernels.sim.grid import ops as K
from ...validate import as_float_array, check_scalar


def _scalar(name, s, device):
    a = np.asarray(s, dtype=np.float64)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3:
        raise ValidationError(f"{name}: expected a 2D or 3D grid, got shape {a.shape}")
    a = as_float_array(name, a, a.shape)
    return wp.array(a.astype(np.float32), dtype=float, device=device)


def _vector(name, v, device):
    if len(v) not in (2, 3):
        raise ValidationError(f"{name}: expected 2 or 3 component grids")
    comps = [_scalar(f"{name}[{i}]", c, device) for i, c in enumerate(v)]
    if len(comps) == 2:
        comps.append(wp.zeros_like(comps[0]))
    if len({c.shape for c in comps}) != 1:
        raise ValidationError(f"{name}: components have different shapes {[c.shape for c in comps]}")
    return comps


def _out(like, k=1):
    return [wp.zeros_like(like) for _ in range(k)]


def _np(a, squeeze):
    r = a.numpy().astype(np.float64)
    return r[:, :, 0] if squeeze else r


def gradient(s, dx: float, device=None) -> list[np.ndarray]:
    """``[ds/dx, ds/dy, ds/dz]`` at cell centres (2D input gives 2 components)."""
    dev = resolve_device(device)
    a = _scalar("s", s, dev)
    out = _out(a, 3)
    wp.launch(K.gradient, dim=a.shape, inputs=[a, 1.0 / check_scalar("dx", dx, positive=True)], outputs=out, device=dev)
    sq = np.ndim(s) == 2
    return [_np(o, sq) for o in out[: 2 if sq else 3]]


def divergence(v, dx: float, device=None) -> np.ndarray:
    dev = resolve_device(device)
    c = _vector("v", v, dev)
    (out,) = _out(c[0])
    wp.launch(
        K.divergence,
        dim=c[0].shape,
        inputs=[*c, 1.0 / check_scalar("dx", dx, positive=True)],
        outputs=[out],
        device=dev,
    )
    return _np(out, np.ndim(v[0]) == 2)


def curl(v, dx: float, device=None) -> list[np.ndarray]:
    """``curl v``; a 2D field's curl is its z component only (a list of one array)."""
    dev = resolve_device(device)
    c = _vector("v", v, dev)
    out = _out(c[0], 3)
    wp.launch(K.curl, dim=c[0].shape, inputs=[*c, 1.0 / check_scalar("dx", dx, positive=True)], outputs=out, device=dev)
    if np.ndim(v[0]) == 2:
        return [_np(out[2], True)]
    return [_np(o, False) for o in out]


def laplacian(s, dx: float, device=None) -> np.ndarray:
    dev = resolve_device(device)
    a = _scalar("s", s, dev)
    (out,) = _out(a)
    wp.launch(
        K.laplacian,
        dim=a.shape,
        inputs=[a, 1.0 / check_scalar("dx", dx, positive=True) ** 2],
        outputs=[out],
        device=dev,
    )
    return _np(out, np.ndim(s) == 2)


def mac_divergence(u, v, w=None, dx: float = 1.0, device=None) -> np.ndarray:
    """Divergence at cell centres of a MAC field ``u [nx+1, ny, nz]``, ``v [nx, ny+1, nz]``, ``w``."""
    dev = resolve_device(device)
    ua, va = _scalar("u", u, dev), _scalar("v", v, dev)
    n = (ua.shape[0] - 1, ua.shape[1], ua.shape[2])
    if va.shape != (n[0], n[1] + 1, n[2]):
        raise ValidationError(f"v: expected shape {(n[0], n[1] + 1, n[2])} for u {ua.shape}, got {va.shape}")
    wa = _scalar("w", w, dev) if w is not None else wp.zeros((*n[:2], 1), dtype=float, device=dev)
    out = wp.zeros(n, dtype=float, device=dev)
    wp.launch(K.mac_divergence, dim=n, inputs=[ua, va, wa, 1.0 / dx], outputs=[out], device=dev)
    return _np(out, np.ndim(u) == 2)


def mac_gradient_x(s, dx: float, device=None) -> np.ndarray:
    """``ds/dx`` on the interior x faces ``1..nx-1`` (shape ``[nx-1, ny(, nz)]``)."""
    dev = resolve_device(device)
    a = _scalar("s", s, dev)
    out = wp.zeros((a.shape[0] + 1, a.shape[1], a.shape[2]), dtype=float, device=dev)
    wp.launch(
        K.mac_gradient_x, dim=(a.shape[0] - 1, a.shape[1], a.shape[2]), inputs=[a, 1.0 / dx], outputs=[out], device=dev
    )
    r = out.numpy()[1:-1].astype(np.float64)
    return r[:, :, 0] if np.ndim(s) == 2 else r
