"""The USD boundary's arithmetic: matrices, quaternions, joint paths, extents.

warpanim's matrices follow Warp (column vectors, ``v' = M v``); USD's are
row-vector (``v' = v M``), so a matrix is transposed when it crosses into or
out of USD, here and nowhere else. Quaternions are stored ``(i, j, k,
real)``, which is both Warp's ``wp.quat`` layout and the memory order of
USD's ``GfQuatf`` arrays. Nothing here imports the rest of ``warpanim.io``.
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Vt


# -- matrices ------------------------------------------------------------------------
def to_usd_matrix(m) -> Gf.Matrix4d:
    """A column-vector ``[4, 4]`` matrix as USD's row-vector ``GfMatrix4d`` (transposed)."""
    return Gf.Matrix4d(np.asarray(m, dtype=np.float64).T.tolist())


def to_usd_matrices(ms) -> Vt.Matrix4dArray:
    """``[K, 4, 4]`` column-vector matrices as a ``VtMatrix4dArray`` (each transposed)."""
    a = np.ascontiguousarray(np.swapaxes(np.asarray(ms, dtype=np.float64).reshape(-1, 4, 4), 1, 2))
    return Vt.Matrix4dArray.FromNumpy(a)


def from_usd_matrix(m) -> np.ndarray:
    """A USD ``GfMatrix4d`` (row-vector) as a column-vector ``[4, 4]`` float64 array."""
    return np.array(m, dtype=np.float64).T


def from_usd_matrices(ms) -> np.ndarray:
    """A ``VtMatrix4dArray`` (or a list of ``GfMatrix4d``) as column-vector ``[K, 4, 4]`` float64."""
    a = np.array(ms, dtype=np.float64).reshape(-1, 4, 4)
    return np.ascontiguousarray(np.swapaxes(a, 1, 2))


def transform_points(m: np.ndarray, points) -> np.ndarray:
    """``m p`` for column-vector ``m [4, 4]`` and points ``[K, 3]`` (affine; float64)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ m[:3, :3].T + m[:3, 3]


def transform_vectors(m: np.ndarray, vectors) -> np.ndarray:
    """The linear part of column-vector ``m`` applied to vectors ``[K, 3]`` (velocities)."""
    return np.asarray(vectors, dtype=np.float64).reshape(-1, 3) @ m[:3, :3].T


# -- rotations -----------------------------------------------------------------------
def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` as ``(i, j, k, real)`` of rotations ``[..., 3, 3]``.

    Shepperd's method: branch on the largest of the trace and the diagonal.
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
    return q.reshape(*shp, 4)


def rotation_matrices(q: np.ndarray) -> np.ndarray:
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
def joint_paths(skeleton) -> list[str]:
    """USD joint paths (``root/abdomen/tail_01``) from a skeleton's unique names and parents."""
    paths: list[str] = []
    for j, p in enumerate(skeleton.parents):
        name = skeleton.joint_names[j]
        paths.append(name if p < 0 else f"{paths[p]}/{name}")
    return paths


def parent_of_path(path: str, index: dict) -> int:
    """Index of a joint path's parent in ``index`` (path -> joint), -1 for a root."""
    return index.get(path.rsplit("/", 1)[0], -1) if "/" in path else -1


# -- bounds --------------------------------------------------------------------------
def extent(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo [3], hi [3])`` of ``[K, 3]`` points; zeros when empty.

    Column by column: numpy's ``min(axis=0)`` over a long ``[K, 3]`` array is
    about ten times slower. NaN propagates, so a finite extent means finite points.
    """
    p = points.reshape(-1, 3)
    if not len(p):
        return np.zeros(3), np.zeros(3)
    return np.array([p[:, k].min() for k in range(3)], dtype=np.float64), np.array(
        [p[:, k].max() for k in range(3)], dtype=np.float64
    )


def extent_value(lo, hi, pad: float = 0.0) -> Vt.Vec3fArray:
    """A USD ``extent`` attribute value ``[lo - pad, hi + pad]``."""
    return Vt.Vec3fArray([Gf.Vec3f(*(float(c) - pad for c in lo)), Gf.Vec3f(*(float(c) + pad for c in hi))])


def sample_clip(clip, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Times and ``[T, C]`` values of ``clip`` at ``fps`` over its range (both ends included)."""
    t0, t1 = clip.range
    n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
    times = t0 + np.arange(n) / fps
    return times, clip.evaluate(times)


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
