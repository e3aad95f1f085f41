"""Smooth skinning (linear blend skinning) of a mesh bound to a skeleton.

``v'' = sum_i w_i W_i B_i^-1 v'`` (CSE169 review, "Smooth skin"); normals use
the inverse transpose of the same blend and are renormalised. ``B^-1`` is
computed once here; ``W B^-1`` once per joint per frame; then one kernel
does blend shapes and skinning for every vertex of every instance.

Influences are packed to a fixed width (4, or 8, or the largest count) with
zero-weight padding; weights are normalised to sum to 1 (see
:func:`warpanim.io.cse169.read_skin` for the warning it gives).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..validate import as_float_array, as_index_array
from ..kernels import skin as K
from .morph import Morph, pack_morphs


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit), for skins that give none."""
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles)
    fn = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    n = np.zeros_like(p)
    for c in range(3):
        np.add.at(n, t[:, c], fn)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(ln > 0, n / np.where(ln > 0, ln, 1), [0.0, 1.0, 0.0])


def pack_influences(rows, num_joints: int, width: int | None = None):
    """Pack per-vertex ``[(joint, weight), ...]`` rows to ``[V, K]`` indices and weights.

    K is 4 if every vertex fits, else 8, else the largest count (or ``width``).
    Weights are normalised to sum to 1; a zero sum is an error naming the vertex.
    """
    kmax = max(len(r) for r in rows)
    if width is None:
        width = 4 if kmax <= 4 else 8 if kmax <= 8 else kmax
    if width < kmax:
        raise ValidationError(f"influence width {width} is below the largest count {kmax}")
    V = len(rows)
    idx = np.zeros((V, width), np.int32)
    w = np.zeros((V, width), np.float64)
    for v, r in enumerate(rows):
        for k, (j, wt) in enumerate(r):
            if not 0 <= j < num_joints:
                raise ValidationError(f"vertex {v}: joint index {j} but the skeleton has {num_joints} joints")
            idx[v, k], w[v, k] = j, wt
    s = w.sum(1)
    if np.any(s <= 0):
        raise ValidationError(f"vertex {int(np.flatnonzero(s <= 0)[0])}: weights sum to 0")
    return idx, w / s[:, None]


class Skin:
    """A triangle mesh bound to a :class:`Skeleton`, with optional blend shapes.

    Args:
        skeleton: the skeleton whose joint indices the influences use.
        points: ``[V, 3]`` bind-pose positions (m).
        influences: list of ``[(joint, weight), ...]`` per vertex, or a pair of
            arrays ``(indices [V, K], weights [V, K])``.
        triangles: ``[T, 3]`` vertex indices.
        bind_matrices: ``[J, 4, 4]`` world matrices at bind time (column vectors).
        normals: ``[V, 3]`` (default: area-weighted from the triangles).
        texcoords: ``[V, 2]``; materials: ``[{name, texture, first_triangle}]``.
    """

    def __init__(self, skeleton, points, influences, triangles, bind_matrices, normals=None, texcoords=None, materials=None, source=None, width=None):
        self.skeleton = skeleton
        self.device = skeleton.device
        self.source = source
        J = skeleton.num_joints
        self.rest_points = as_float_array("points", points, (None, 3))
        V = self.rest_points.shape[0]
        self.triangles = as_index_array("triangles", triangles, (None, 3), V)
        self.rest_normals = vertex_normals(self.rest_points, self.triangles) if normals is None else as_float_array("normals", normals, (V, 3))
        self.texcoords = None if texcoords is None else as_float_array("texcoords", texcoords, (V, 2))
        self.materials = list(materials or [])
        if isinstance(influences, tuple):
            ji = as_index_array("joint_indices", influences[0], (V, None), J)
            jw = as_float_array("joint_weights", influences[1], ji.shape)
            rows = [[(int(a), float(b)) for a, b in zip(ji[v], jw[v]) if b != 0.0] or [(0, 0.0)] for v in range(V)]
        else:
            if len(influences) != V:
                raise ValidationError(f"influences: {len(influences)} rows but {V} points")
            rows = influences
        self.joint_indices, self.joint_weights = pack_influences(rows, J, width)
        b = as_float_array("bind_matrices", bind_matrices, (J, 4, 4))
        det = np.linalg.det(b[:, :3, :3])
        if np.any(np.abs(det) < 1e-12):
            raise ValidationError(f"bind_matrices[{int(np.flatnonzero(np.abs(det) < 1e-12)[0])}]: singular")
        self.bind_matrices = b
        self.bind_inverse = np.linalg.inv(b)
        self.morphs: list[Morph] = []
        dev = self.device
        self._d = dict(
            bind_inverse=wp.array(self.bind_inverse.astype(np.float32), dtype=wp.mat44, device=dev),
            points=wp.array(self.rest_points, dtype=wp.vec3, device=dev),
            normals=wp.array(self.rest_normals, dtype=wp.vec3, device=dev),
            joint_index=wp.array(self.joint_indices, dtype=wp.int32, device=dev),
            joint_weight=wp.array(self.joint_weights, dtype=float, device=dev),
        )
        self._pack_morphs()

    @property
    def num_vertices(self) -> int:
        return self.rest_points.shape[0]

    @property
    def num_morphs(self) -> int:
        return len(self.morphs)

    @property
    def influence_width(self) -> int:
        return self.joint_indices.shape[1]

    def add_morph(self, morph: Morph) -> int:
        """Attach a blend shape; returns its index in ``morph_weights`` columns."""
        if morph.num_vertices != self.num_vertices:
            raise ValidationError(f"morph {morph.name}: made for {morph.num_vertices} vertices, skin has {self.num_vertices}")
        self.morphs.append(morph)
        self._pack_morphs()
        return len(self.morphs) - 1

    def _pack_morphs(self) -> None:
        start, target, dpos, dnrm = pack_morphs(self.morphs, self.num_vertices)
        dev = self.device
        self._d.update(
            morph_start=wp.array(start, dtype=wp.int32, device=dev),
            morph_target=wp.array(target, dtype=wp.int32, device=dev),
            morph_dpos=wp.array(dpos, dtype=wp.vec3, device=dev),
            morph_dnrm=wp.array(dnrm, dtype=wp.vec3, device=dev),
        )

    # -- device path -------------------------------------------------------------
    def skinning_matrices(self, world: wp.array, out: wp.array | None = None) -> wp.array:
        """``W B^-1`` per instance and joint, ``[N, J]`` mat44."""
        n, J = world.shape
        if out is None:
            out = wp.empty((n, J), dtype=wp.mat44, device=self.device)
        wp.launch(K.skinning_matrices, (n, J), inputs=[world, self._d["bind_inverse"]], outputs=[out], device=self.device)
        return out

    def deform_device(self, mats: wp.array, morph_weights: wp.array, points: wp.array, normals: wp.array) -> None:
        """Blend shapes + skinning into ``points``/``normals`` ``[N, V]`` (vec3); one launch."""
        d = self._d
        n = mats.shape[0]
        wp.launch(
            K.skin_vertices,
            (n, self.num_vertices),
            inputs=[mats, d["points"], d["normals"], d["joint_index"], d["joint_weight"], d["morph_start"], d["morph_target"], d["morph_dpos"], d["morph_dnrm"], morph_weights],
            outputs=[points, normals],
            device=self.device,
        )

    def morph_weight_array(self, morph_weights, n: int) -> wp.array:
        """``[N, max(1, M)]`` float32 device array of blend-shape weights (zeros if None)."""
        m = max(1, self.num_morphs)
        if morph_weights is None:
            return wp.zeros((n, m), dtype=float, device=self.device)
        if isinstance(morph_weights, wp.array):
            return morph_weights
        a = np.asarray(morph_weights, dtype=np.float64)
        if a.ndim == 1:
            a = np.broadcast_to(a, (n, a.shape[0]))
        if a.shape != (n, self.num_morphs):
            raise ValidationError(f"morph_weights: expected shape ({n}, {self.num_morphs}), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValidationError("morph_weights: not finite")
        return wp.array(a if self.num_morphs else np.zeros((n, 1)), dtype=float, device=self.device)

    def deform(self, world, morph_weights=None):
        """Skinned ``(points [N, V, 3], normals [N, V, 3])`` numpy for world matrices ``[N, J, 4, 4]``."""
        if not isinstance(world, wp.array):
            w = np.asarray(world, dtype=np.float32)
            if w.ndim == 3:
                w = w[None]
            if w.shape[1:] != (self.skeleton.num_joints, 4, 4):
                raise ValidationError(f"world: expected shape (N, {self.skeleton.num_joints}, 4, 4), got {w.shape}")
            world = wp.array(w, dtype=wp.mat44, device=self.device)
        n = world.shape[0]
        mats = self.skinning_matrices(world)
        pts = wp.empty((n, self.num_vertices), dtype=wp.vec3, device=self.device)
        nrm = wp.empty((n, self.num_vertices), dtype=wp.vec3, device=self.device)
        self.deform_device(mats, self.morph_weight_array(morph_weights, n), pts, nrm)
        return pts.numpy(), nrm.numpy()
