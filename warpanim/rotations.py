"""Rotation arithmetic on the host, in float64 numpy: quaternions ``(i, j, k, real)``
(Warp's ``wp.quat`` layout, also USD's ``GfQuat`` memory order), matrices acting on
column vectors, and the course's XYZ Euler angles (``R = Rz(z) Ry(y) Rx(x)``).

One home for what the rigid bodies, the walker, the UsdSkel reader and writer all
need; nothing here imports pxr or Warp.
"""

from __future__ import annotations

import numpy as np


def matrix_to_quat(R, positive_real: bool = True) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` as ``(i, j, k, real)`` of rotations ``[..., 3, 3]``.

    Shepperd's method: branch on the largest of the trace and the diagonal. With
    ``positive_real`` (the default) the sign is chosen so that ``real >= 0``.
    """
    R = np.asarray(R, dtype=np.float64)
    shp = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    q = np.zeros((len(R), 4))
    tr = np.trace(R, axis1=1, axis2=2)
    d = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], 1)
    case = np.argmax(np.concatenate([tr[:, None], d], 1), 1)
    m = case == 0
    s = np.sqrt(1.0 + tr[m]) * 2
    q[m] = np.stack(
        [(R[m, 2, 1] - R[m, 1, 2]) / s, (R[m, 0, 2] - R[m, 2, 0]) / s, (R[m, 1, 0] - R[m, 0, 1]) / s, 0.25 * s], 1
    )
    for axis in range(3):
        m = case == axis + 1
        i, j, k = axis, (axis + 1) % 3, (axis + 2) % 3
        s = np.sqrt(1.0 + R[m, i, i] - R[m, j, j] - R[m, k, k]) * 2
        v = np.zeros((m.sum(), 4))
        v[:, i] = 0.25 * s
        v[:, j] = (R[m, j, i] + R[m, i, j]) / s
        v[:, k] = (R[m, k, i] + R[m, i, k]) / s
        v[:, 3] = (R[m, k, j] - R[m, j, k]) / s
        q[m] = v
    if positive_real:
        q = np.where(q[:, 3:] < 0, -q, q)
    return q.reshape(*shp, 4)


def quat_to_matrix(q) -> np.ndarray:
    """Rotations ``[..., 3, 3]`` of quaternions ``[..., 4]`` ``(i, j, k, real)`` (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


# -- joints --------------------------------------------------------------------------


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a b`` (``(i, j, k, real)``): rotate by ``b`` then by ``a``."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - (av * bv).sum(-1, keepdims=True)], -1)


def euler_xyz(R: np.ndarray) -> np.ndarray:
    """(x, y, z) with ``R = Rz(z) Ry(y) Rx(x)``; R is ``[T, 3, 3]``.

    Robust near ±90° pitch, not only at it: ``y`` comes from ``atan2`` (``asin``
    amplifies float32 noise by ``1/cos y`` there), ``z`` from the first column,
    and ``x`` from what is left, ``(Rz Ry)ᵀ R = Rx(x)``, so the three angles
    reproduce ``R`` together even where ``x`` and ``z`` are individually
    ill-conditioned (6e-8 against 2.4e-4 for float32 matrices within 1e-8..0.1
    rad of the lock). At the lock itself only ``z ∓ x`` is defined: ``x = 0``.
    """
    y = np.arctan2(-R[:, 2, 0], np.hypot(R[:, 0, 0], R[:, 1, 0]))
    lock = np.hypot(R[:, 0, 0], R[:, 1, 0]) < 1e-9
    z = np.where(lock, np.arctan2(-R[:, 0, 1], R[:, 1, 1]), np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    cz, sz, cy, sy = np.cos(z), np.sin(z), np.cos(y), np.sin(y)
    # rows 1 and 2 of (Rz Ry)^T = Ry^T Rz^T, applied to R's columns 1 and 2
    r1 = np.stack([-sz, cz, np.zeros_like(z)], axis=1)
    r2 = np.stack([cz * sy, sz * sy, cy], axis=1)
    m21 = np.einsum("ti,ti->t", r2, R[:, :, 1])
    m11 = np.einsum("ti,ti->t", r1, R[:, :, 1])
    x = np.arctan2(m21, m11)
    return np.stack([x, y, z], axis=1)


def euler_from_matrix(R: np.ndarray, axes) -> np.ndarray:
    """Angles ``[T, 3]`` with ``R = R_k(c) R_j(b) R_i(a)`` for distinct coordinate axes
    ``axes = (i, j, k)`` (0 x, 1 y, 2 z; ``i`` applied first, as a joint's DOFs apply).

    The Tait-Bryan angles of any order: with ``e = +1`` for a cyclic order
    (x y z, y z x, z x y) and -1 otherwise, ``b = atan2(-e R[k, i], hypot(R[i, i], R[j, i]))``,
    ``c`` from column ``i`` and ``a`` from what is left, ``(R_k R_j)ᵀ R = R_i(a)``
    (as :func:`euler_xyz`, which is the case ``(0, 1, 2)``). At the lock only one
    combination is defined and ``a = 0``. R is ``[T, 3, 3]``.
    """
    i, j, k = (int(x) for x in axes)
    if sorted((i, j, k)) != [0, 1, 2]:
        raise ValueError(f"axes {axes}: three distinct coordinate axes")
    R = np.asarray(R, dtype=np.float64)
    e = 1.0 if j == (i + 1) % 3 else -1.0
    cb = np.hypot(R[:, i, i], R[:, j, i])
    b = np.arctan2(-e * R[:, k, i], cb)
    lock = cb < 1e-9
    c = np.where(lock, np.arctan2(-e * R[:, i, j], R[:, j, j]), np.arctan2(e * R[:, j, i], R[:, i, i]))

    def about(axis, ang):
        m = np.zeros((len(ang), 3, 3))
        m[:, axis, axis] = 1.0
        p, q = (axis + 1) % 3, (axis + 2) % 3
        m[:, p, p] = m[:, q, q] = np.cos(ang)
        m[:, q, p] = np.sin(ang)
        m[:, p, q] = -np.sin(ang)
        return m

    rest = np.einsum("tba,tbc->tac", about(k, c) @ about(j, b), R)  # (R_k R_j)^T R = R_i(a)
    p, q = (i + 1) % 3, (i + 2) % 3
    a = np.arctan2(rest[:, q, p], rest[:, p, p])
    return np.stack([a, b, c], axis=1)
