"""Skinned meshes made of capsules around bones, with smooth weights by distance.

Each :class:`Capsule` is a segment ``a -> b`` in one joint's frame (bind pose)
with a radius; its surface is a cylinder with two hemispherical caps, meshed
as rings of ``segments`` vertices (the seam duplicated so texcoords wrap:
``u`` around, ``v`` along the profile from ``a``'s pole to ``b``'s).

Weights: for a vertex ``v`` and a joint ``c`` near its capsule's joint (the
joint itself, its parent and its children), ``s_c = min |v - seg| / r`` over
``c``'s capsules, and ``w_c = exp(-k max(s_c - 1, 0))``: 1 on or inside any of
``c``'s capsules, falling off smoothly outside. So a ring where two bones meet
gets half of each and the middle of a long bone only its own. Weights under
``min_weight`` are dropped, the largest ``width`` kept, and they are normalised
to sum to 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skin import Skin


@dataclass
class Capsule:
    """A capsule bound to ``joint`` (index): segment ``a -> b`` (m, joint frame at bind), ``radius`` (m)."""

    joint: int
    a: tuple
    b: tuple
    radius: float


def _frame(axis):
    axis = axis / np.linalg.norm(axis)
    ref = np.array([0.0, 1.0, 0.0]) if abs(axis[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(axis, ref)
    e1 /= np.linalg.norm(e1)
    return axis, e1, np.cross(axis, e1)


def capsule_mesh(a, b, radius, segments=16, cap_rings=4, body_rings=4):
    """``(points, normals, texcoords, triangles)`` of one capsule in world coordinates (outward normals)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    length = np.linalg.norm(d)
    axis, e1, e2 = _frame(d if length > 1e-9 else np.array([0.0, 0.0, 1.0]))
    # the profile: (center fraction along a->b, polar angle from the equator)
    prof = [(0.0, -np.pi / 2 + np.pi / 2 * i / cap_rings) for i in range(cap_rings + 1)]
    prof += [(f, 0.0) for f in np.linspace(0, 1, body_rings + 2)[1:-1]]
    prof += [(1.0, np.pi / 2 * i / cap_rings) for i in range(cap_rings + 1)]
    f = np.array([p[0] for p in prof])
    alpha = np.array([p[1] for p in prof])
    theta = np.linspace(0, 2 * np.pi, segments + 1)
    radial = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2  # [S+1, 3]
    n = np.cos(alpha)[:, None, None] * radial[None] + np.sin(alpha)[:, None, None] * axis  # [R, S+1, 3]
    centers = a + f[:, None] * d
    p = centers[:, None] + radius * n
    # texcoord v: arc length along the profile
    axial, rad = f * length + radius * np.sin(alpha), radius * np.cos(alpha)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(axial), np.diff(rad)))])
    v = arc / max(arc[-1], 1e-12)
    uv = np.stack(np.broadcast_arrays(theta[None] / (2 * np.pi), v[:, None]), -1)
    R, S = len(prof), segments + 1
    idx = np.arange(R * S).reshape(R, S)
    q0, q1, q2, q3 = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    tris = np.concatenate([np.stack([q0, q2, q1], -1).reshape(-1, 3), np.stack([q0, q3, q2], -1).reshape(-1, 3)])
    pts, nrm = p.reshape(-1, 3), n.reshape(-1, 3)
    e = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
    area = np.linalg.norm(e, axis=1)
    keep = area > 1e-12 * max(radius, 1e-3) ** 2
    tris, e = tris[keep], e[keep]
    if np.sum(e * nrm[tris].mean(1)) < 0:
        tris = tris[:, [0, 2, 1]]
    return pts, nrm, uv.reshape(-1, 2), tris


def segment_distance(p, a, b):
    """Distance from points ``p [V, 3]`` to the segment ``a -> b``."""
    d = b - a
    dd = float(d @ d)
    t = np.zeros(len(p)) if dd < 1e-18 else np.clip((p - a) @ d / dd, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


def capsule_weights(points, owner, capsules_world, parents, falloff=5.0, min_weight=0.02, width=4):
    """Influences ``(indices [V, width], weights [V, width])`` by distance (see the module docstring).

    ``owner [V]`` is the joint of each vertex's capsule; ``capsules_world`` a list of
    ``(joint, a, b, radius)`` in bind-pose world coordinates.
    """
    J = len(parents)
    by_joint = [[] for _ in range(J)]
    for j, a, b, r in capsules_world:
        by_joint[j].append((a, b, r))
    V = len(points)
    s = np.full((V, J), np.inf)
    near = np.zeros((V, J), bool)
    for j in range(J):
        own = owner == j
        if not own.any():
            continue
        near[own, j] = True
        if parents[j] >= 0:
            near[own, parents[j]] = True
        near[np.ix_(own, np.flatnonzero(parents == j))] = True
    for j in range(J):
        rows = np.flatnonzero(near[:, j])
        if not rows.size or not by_joint[j]:
            continue
        s[rows, j] = np.min([segment_distance(points[rows], a, b) / r for a, b, r in by_joint[j]], axis=0)
    w = np.where(np.isfinite(s), np.exp(-falloff * np.maximum(s - 1.0, 0.0)), 0.0)
    w[w < min_weight] = 0.0
    order = np.argsort(-w, axis=1)[:, :width]
    ws = np.take_along_axis(w, order, 1)
    ws /= ws.sum(1, keepdims=True)
    return order.astype(np.int32), ws


def capsule_skin(skeleton, capsules, dofs=None, segments=16, cap_rings=4, body_rings=4) -> Skin:
    """A :class:`~warpanim.rig.skin.Skin` of ``capsules`` bound to ``skeleton`` at ``dofs``
    (default: its pose), with texcoords and analytic normals."""
    bind = skeleton.fk(skeleton.pose_dofs() if dofs is None else dofs)[0].astype(np.float64)
    pts, nrm, uv, tris, owner, world_caps = [], [], [], [], [], []
    base = 0
    for c in capsules:
        w = bind[c.joint]
        a = w[:3, :3] @ np.asarray(c.a, float) + w[:3, 3]
        b = w[:3, :3] @ np.asarray(c.b, float) + w[:3, 3]
        p, n, t, tr = capsule_mesh(a, b, c.radius, segments, cap_rings, body_rings)
        pts.append(p)
        nrm.append(n)
        uv.append(t)
        tris.append(tr + base)
        owner.append(np.full(len(p), c.joint))
        world_caps.append((c.joint, a, b, c.radius))
        base += len(p)
    pts = np.concatenate(pts)
    owner = np.concatenate(owner)
    idx, wts = capsule_weights(pts, owner, world_caps, skeleton.parents)
    skin = Skin(
        skeleton, pts, (idx, wts), np.concatenate(tris), bind, normals=np.concatenate(nrm), texcoords=np.concatenate(uv)
    )
    skin.capsules = list(capsules)
    skin.capsule_owner = owner
    return skin


def bone_capsules(skeleton, radius_ratio: float = 0.12, dofs=None) -> list[Capsule]:
    """One capsule per bone: from each joint to each child's pivot, in the joint's frame at
    ``dofs`` (default the skeleton's pose), radius ``radius_ratio`` times the bone length
    (for skeletons without a skin, such as a BVH file's). Zero-length bones are skipped."""
    local = skeleton.fk_local(skeleton.pose_dofs() if dofs is None else dofs)[0].astype(np.float64)
    caps = []
    for j, p in enumerate(skeleton.parents):
        if p < 0:
            continue
        b = local[j, :3, 3]
        length = float(np.linalg.norm(b))
        if length > 1e-6:
            caps.append(Capsule(int(p), (0.0, 0.0, 0.0), tuple(b), radius_ratio * length))
    return caps
