"""Primitive tests against float64 numpy references on 10k random cases, plus the
degenerate ones (parallel, on an edge or a vertex, zero length)."""

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.sim.geometry.primitives import closest_point_triangle, closest_points_segments, ray_box, segment_triangle

N = 10_000


# -- float64 references (independent formulations) ------------------------------------
def ref_segment_triangle(a, b, v0, v1, v2):
    """Solve a + t (b - a) = v0 + u e1 + v e2 as a 3x3 system (Cramer-free, np.linalg.solve)."""
    e1, e2, d = v1 - v0, v2 - v0, b - a
    M = np.stack([d, -e1, -e2], axis=-1)  # columns
    rhs = v0 - a
    sol = np.linalg.solve(M, rhs[..., None])[..., 0]
    t, u, v = sol[:, 0], sol[:, 1], sol[:, 2]
    margin = np.minimum.reduce([t, 1 - t, u, v, 1 - u - v])
    return margin >= 0, t, margin


def ref_ray_box(o, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - o) / d
        t1 = (hi - o) / d
    tn = np.maximum(np.minimum(t0, t1).max(axis=1), 0.0)
    tf = np.maximum(t0, t1).min(axis=1)
    return tn <= tf, tn, tf


def ref_closest_segment(p, a, b):
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
    return a + t[:, None] * ab


def ref_closest_triangle(p, a, b, c):
    """Project onto the plane; inside by barycentrics, else the nearest of the three edges."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    q = p - np.einsum("ij,ij->i", p - a, n)[:, None] * n
    M = np.stack([b - a, c - a, n], axis=-1)
    uv = np.linalg.solve(M, (q - a)[..., None])[..., 0]
    inside = (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] + uv[:, 1] <= 1)
    cands = [ref_closest_segment(p, a, b), ref_closest_segment(p, b, c), ref_closest_segment(p, c, a)]
    dist = np.stack([np.linalg.norm(p - x, axis=1) for x in cands], axis=1)
    edge = np.stack(cands, axis=1)[np.arange(len(p)), dist.argmin(axis=1)]
    return np.where(inside[:, None], q, edge)


def ref_segment_distance(p1, q1, p2, q2):
    """min over the interior stationary point and the four endpoint-to-segment distances."""
    d = [np.linalg.norm(p1 - ref_closest_segment(p1, p2, q2), axis=1)]
    d.append(np.linalg.norm(q1 - ref_closest_segment(q1, p2, q2), axis=1))
    d.append(np.linalg.norm(p2 - ref_closest_segment(p2, p1, q1), axis=1))
    d.append(np.linalg.norm(q2 - ref_closest_segment(q2, p1, q1), axis=1))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, b = (d1 * d1).sum(1), (d2 * d2).sum(1), (d1 * d2).sum(1)
    c, f = (d1 * r).sum(1), (d2 * r).sum(1)
    den = a * e - b * b
    s = (b * f - c * e) / den
    t = (a * f - b * c) / den
    ok = (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    di = np.linalg.norm(p1 + s[:, None] * d1 - p2 - t[:, None] * d2, axis=1)
    d.append(np.where(ok, di, np.inf))
    return np.min(np.stack(d, axis=1), axis=1)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(12)


# -- segment vs triangle --------------------------------------------------------------
def test_segment_triangle_matches_float64_on_10k_random_cases(rng):
    v0, v1, v2 = (rng.uniform(-1, 1, (N, 3)) for _ in range(3))
    a, b = rng.uniform(-1.5, 1.5, (N, 3)), rng.uniform(-1.5, 1.5, (N, 3))
    hit, t, x = segment_triangle(a, b, v0, v1, v2)
    rhit, rt, margin = ref_segment_triangle(a, b, v0, v1, v2)
    clear = np.abs(margin) > 1e-4  # away from a boundary the float32 answer must agree
    assert np.array_equal(hit[clear], rhit[clear])
    assert rhit.sum() > 500  # the random set really exercises hits
    both = hit & rhit
    assert np.max(np.abs(t[both] - rt[both])) < 2e-4
    xr = a + rt[:, None] * (b - a)
    assert np.max(np.linalg.norm(x[both] - xr[both], axis=1)) < 2e-4
    assert np.all(t[~hit] == -1.0)


def test_segment_triangle_degenerate_cases():
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    cases = [
        # (a, b, expected hit, expected t)
        ([0.25, 0.25, 1], [0.25, 0.25, -1], True, 0.5),  # through the face
        ([0.5, 0.0, 1], [0.5, 0.0, -1], True, 0.5),  # through an edge
        ([0.0, 0.0, 1], [0.0, 0.0, -1], True, 0.5),  # through a vertex
        ([1.0, 0.0, 2], [1.0, 0.0, 0], True, 1.0),  # ending on a vertex
        ([0.6, 0.6, 1], [0.6, 0.6, -1], False, -1),  # just outside the hypotenuse
        ([0.2, 0.2, 1], [0.2, 0.2, 0.5], False, -1),  # both endpoints above
        ([-1, 0.25, 0], [2, 0.25, 0], True, 1 / 3),  # coplanar, crossing the triangle: first contact
        ([0.1, 0.1, 0], [0.2, 0.1, 0], True, 0.0),  # coplanar, inside
        ([2, 2, 0], [3, 2, 0], False, -1),  # coplanar, outside
        ([-1, 0, 0], [2, 0, 0], True, 1 / 3),  # coplanar along an edge (collinear overlap)
        ([0.25, 0.25, 0], [0.25, 0.25, 0], True, 0.0),  # zero length, on the face
        ([0.25, 0.25, 0.1], [0.25, 0.25, 0.1], False, -1),  # zero length, off the face
        ([5, 5, 1], [5, 5, -1], False, -1),  # crosses the plane far away
    ]
    a = np.array([c[0] for c in cases], float)
    b = np.array([c[1] for c in cases], float)
    hit, t, _ = segment_triangle(a, b, *tri)
    for k, (ca, cb, eh, et) in enumerate(cases):
        assert hit[k] == eh, (k, ca, cb)
        assert t[k] == pytest.approx(et, abs=1e-6), (k, ca, cb)
    # zero-area triangles never hit
    flat = np.array([[0, 0, 0], [1, 1, 0], [2, 2, 0]], float)
    hit, _, _ = segment_triangle([1, 1, 1], [1, 1, -1], *flat)
    assert not hit[0]
    hit, _, _ = segment_triangle([0, 0, 1], [0, 0, -1], [0, 0, 0], [0, 0, 0], [1, 0, 0])
    assert not hit[0]


# -- ray vs box -----------------------------------------------------------------------
def test_ray_box_matches_float64_on_10k_random_cases(rng):
    lo = rng.uniform(-1, 0, (N, 3))
    hi = lo + rng.uniform(0.1, 1.5, (N, 3))
    o = rng.uniform(-3, 3, (N, 3))
    d = rng.uniform(-1.2, 1.2, (N, 3)) - o  # aimed near the boxes: about half hit
    hit, t0, t1 = ray_box(o, d, lo, hi)
    rhit, rt0, rt1 = ref_ray_box(o, d, lo, hi)
    clear = np.abs(rt1 - rt0) > 1e-4
    assert np.array_equal(hit[clear], rhit[clear])
    assert 1000 < rhit.sum() < N - 1000
    both = hit & rhit
    assert np.max(np.abs(t0[both] - rt0[both])) < 1e-4
    assert np.max(np.abs(t1[both] - rt1[both])) < 1e-4


def test_ray_box_degenerate_cases():
    lo, hi = np.zeros(3), np.ones(3)
    cases = [
        ([-1, 0.5, 0.5], [1, 0, 0], True, 1.0, 2.0),  # axis-parallel through the box
        ([-1, 1.5, 0.5], [1, 0, 0], False, -1, -1),  # parallel, outside the y slab
        ([-1, 1.0, 0.5], [1, 0, 0], True, 1.0, 2.0),  # parallel, along a face
        ([-1, 1.0, 1.0], [1, 0, 0], True, 1.0, 2.0),  # along an edge
        ([-1, 1, 0.5], [1, -1, 0], True, 1.0, 1.0),  # grazing the edge x=0,y=0: enter = exit
        ([0.5, 0.5, 0.5], [0, 0, 1], True, 0.0, 0.5),  # starting inside
        ([0.5, 0.5, 2], [0, 0, 1], False, -1, -1),  # pointing away
        ([0.5, 0.5, 0.5], [0, 0, 0], True, 0.0, 1e30),  # zero direction, inside
        ([2, 0.5, 0.5], [0, 0, 0], False, -1, -1),  # zero direction, outside
    ]
    hit, t0, t1 = ray_box([c[0] for c in cases], [c[1] for c in cases], lo, hi)
    for k, (_, _, eh, e0, e1) in enumerate(cases):
        assert hit[k] == eh, k
        assert t0[k] == pytest.approx(e0, rel=1e-6), k
        assert t1[k] == pytest.approx(e1, rel=1e-6), k
    with pytest.raises(ValidationError, match="lo must be"):
        ray_box([0, 0, 0], [1, 0, 0], [1, 1, 1], [0, 0, 0])


# -- closest point on a triangle -------------------------------------------------------
def test_closest_point_triangle_matches_float64_on_10k_random_cases(rng):
    a, b, c = (rng.uniform(-1, 1, (N, 3)) for _ in range(3))
    p = rng.uniform(-2, 2, (N, 3))
    q = closest_point_triangle(p, a, b, c)
    qr = ref_closest_triangle(p, a, b, c)
    err = np.linalg.norm(q - qr, axis=1)
    assert np.max(err) < 1e-4
    assert np.percentile(err, 99) < 1e-5


def test_closest_point_triangle_degenerate_cases():
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    pts = np.array([[0.2, 0.2, 3], [-1, -1, 0], [2, -1, 0], [0.5, -1, 1], [1, 1, 0], [0, 0, 0], [0.5, 0.5, 0]])
    want = np.array([[0.2, 0.2, 0], [0, 0, 0], [1, 0, 0], [0.5, 0, 0], [0.5, 0.5, 0], [0, 0, 0], [0.5, 0.5, 0]])
    np.testing.assert_allclose(closest_point_triangle(pts, *tri), want, atol=1e-6)
    # collinear and repeated-vertex triangles: the nearest point of their edges
    np.testing.assert_allclose(
        closest_point_triangle([1, 1, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0]), [[1, 0, 0]], atol=1e-6
    )
    np.testing.assert_allclose(
        closest_point_triangle([3, 1, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]), [[0, 0, 0]], atol=1e-6
    )


# -- closest points of two segments ----------------------------------------------------
def test_closest_points_segments_match_float64_distance_on_10k_random_cases(rng):
    p1, q1, p2, q2 = (rng.uniform(-1, 1, (N, 3)) for _ in range(4))
    c1, c2 = closest_points_segments(p1, q1, p2, q2)
    dist = np.linalg.norm(c1 - c2, axis=1)
    ref = ref_segment_distance(p1, q1, p2, q2)
    assert np.max(np.abs(dist - ref)) < 1e-5
    # the points lie on their segments
    assert np.max(np.linalg.norm(c1 - ref_closest_segment(c1, p1, q1), axis=1)) < 1e-5
    assert np.max(np.linalg.norm(c2 - ref_closest_segment(c2, p2, q2), axis=1)) < 1e-5


def test_closest_points_segments_parallel_and_zero_length():
    c1, c2 = closest_points_segments(
        [[0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 1, 1]],
        [[2, 0, 0], [2, 0, 0], [0, 0, 0], [1, 1, 1]],
        [[1, 1, 0], [3, 1, 0], [-1, 1, 0], [1, 1, 1]],
        [[3, 1, 0], [4, 1, 0], [1, 1, 0], [1, 1, 1]],
    )
    d = np.linalg.norm(c1 - c2, axis=1)
    np.testing.assert_allclose(d, [1.0, np.sqrt(2.0), 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(c1[0], [1.5, 0, 0], atol=1e-6)  # parallel overlap: its midpoint


def test_primitive_inputs_are_checked():
    with pytest.raises(ValidationError, match="a: expected shape"):
        segment_triangle(np.zeros((3, 2)), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ValidationError, match="NaN"):
        closest_point_triangle([np.nan, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0])
