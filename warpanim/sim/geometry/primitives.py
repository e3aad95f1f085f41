"""Public primitive tests over arrays (CSE169 review, "Collisions"): segment vs.
triangle, ray vs. box, closest point on a triangle, closest points of two segments.

Each takes ``(N, 3)`` array-likes (metres), runs one batched Warp kernel
(:mod:`warpanim.kernels.sim.geometry.primitives`, where the ``@wp.func`` versions the narrow
phase uses live) and returns numpy arrays. Degenerate cases (parallel, on an
edge or a vertex, zero length) have the defined answers listed in the kernels'
docstrings.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.geometry import primitives as K


def _vec3s(name: str, value, n: int | None = None) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValidationError(f"{name}: expected shape (N, 3), got {np.shape(value)}")
    if n is not None and a.shape[0] != n:
        if a.shape[0] == 1:
            a = np.repeat(a, n, axis=0)
        else:
            raise ValidationError(f"{name}: expected {n} rows, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValidationError(f"{name}: contains NaN or infinite values")
    return a.astype(np.float32)


def _inputs(names_values, device):
    n = max(np.atleast_2d(np.asarray(v)).shape[0] for _, v in names_values)
    return n, [wp.array(_vec3s(k, v, n), dtype=wp.vec3, device=device) for k, v in names_values]


def segment_triangle(a, b, v0, v1, v2, device="cpu"):
    """Segment ``ab`` against triangle ``v0 v1 v2``: returns ``(hit bool[N], t float[N], x (N,3))``;
    ``x = a + t (b - a)`` is the first point of contact (``t = -1`` on a miss)."""
    n, arr = _inputs([("a", a), ("b", b), ("v0", v0), ("v1", v1), ("v2", v2)], device)
    hit = wp.zeros(n, dtype=wp.int32, device=device)
    t = wp.zeros(n, dtype=float, device=device)
    x = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(K.segment_triangle_batch, dim=n, inputs=[*arr, hit, t, x], device=device)
    return hit.numpy().astype(bool), t.numpy(), x.numpy()


def ray_box(origin, direction, lo, hi, device="cpu"):
    """Ray ``origin + t direction`` (t >= 0) against axis-aligned boxes ``[lo, hi]``:
    returns ``(hit bool[N], t_enter float[N], t_exit float[N])`` (``-1`` on a miss)."""
    n, arr = _inputs([("origin", origin), ("direction", direction), ("lo", lo), ("hi", hi)], device)
    if np.any(arr[2].numpy() > arr[3].numpy()):
        raise ValidationError("ray_box: lo must be <= hi on every axis")
    hit = wp.zeros(n, dtype=wp.int32, device=device)
    t0 = wp.zeros(n, dtype=float, device=device)
    t1 = wp.zeros(n, dtype=float, device=device)
    wp.launch(K.ray_box_batch, dim=n, inputs=[*arr, hit, t0, t1], device=device)
    return hit.numpy().astype(bool), t0.numpy(), t1.numpy()


def closest_point_triangle(p, a, b, c, device="cpu"):
    """Closest point to ``p`` on the closed triangle ``abc``: returns ``(N, 3)``."""
    n, arr = _inputs([("p", p), ("a", a), ("b", b), ("c", c)], device)
    q = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(K.closest_point_triangle_batch, dim=n, inputs=[*arr, q], device=device)
    return q.numpy()


def closest_points_segments(p1, q1, p2, q2, device="cpu"):
    """Closest points of segments ``p1 q1`` and ``p2 q2``: returns ``(c1 (N,3), c2 (N,3))``."""
    n, arr = _inputs([("p1", p1), ("q1", q1), ("p2", p2), ("q2", q2)], device)
    c1 = wp.zeros(n, dtype=wp.vec3, device=device)
    c2 = wp.zeros(n, dtype=wp.vec3, device=device)
    wp.launch(K.closest_points_segments_batch, dim=n, inputs=[*arr, c1, c2], device=device)
    return c1.numpy(), c2.numpy()
