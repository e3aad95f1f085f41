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

from ..rotations import euler_xyz, matrix_to_quat, quat_to_matrix  # noqa: F401  (re-exported)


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


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` as ``(i, j, k, real)`` of rotations ``[..., 3, 3]`` (Shepperd's
    method; the sign Shepperd's branch gives, not forced to ``real >= 0``)."""
    return matrix_to_quat(R, positive_real=False)


def rotation_matrices(q: np.ndarray) -> np.ndarray:
    """Rotations ``[..., 3, 3]`` of quaternions ``[..., 4]`` ``(i, j, k, real)`` (normalised first)."""
    return quat_to_matrix(q)
