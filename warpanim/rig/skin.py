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

from .. import parallel
from ..device import active_tape
from ..errors import GradientError, ValidationError
from ..kernels.rig import skin as K
from ..validate import as_float_array, as_index_array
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


# Cost per launched element on one core of the build machine (ns), for warpanim.parallel.launch:
# W B^-1 per (character, joint); a block of BLOCK vertices, per vertex and live influence, about
# 3 ns (points) + 6 ns (normals) + 5 ns fixed (measured: 100k vertices x 4 influences, 1.5 ms
# points / 2.4 ms both); dual quaternions per (character, joint).
MATS_NS = 12.0
DQ_NS = 25.0
BLOCK = 32


def _skin_block_ns(width: int, normals: bool, dq: bool) -> float:
    per_vertex = 5.0 + width * (3.0 + (6.0 if normals else 0.0)) * (2.0 if dq else 1.0)
    return BLOCK * per_vertex


def _width(kmax: int) -> int:
    return 4 if kmax <= 4 else 8 if kmax <= 8 else kmax


def pack_influences(rows, num_joints: int, width: int | None = None):
    """Pack per-vertex ``[(joint, weight), ...]`` rows to ``[V, K]`` indices and weights.

    K is 4 if every vertex fits, else 8, else the largest count (or ``width``).
    Weights are normalised to sum to 1; a zero sum is an error naming the vertex.
    """
    counts = np.fromiter((len(r) for r in rows), dtype=np.int64, count=len(rows))
    flat = np.array([p for r in rows for p in r], dtype=np.float64).reshape(-1, 2)
    V, kmax = len(rows), int(counts.max())
    slot = np.arange(len(flat)) - np.repeat(np.cumsum(counts) - counts, counts)
    vert = np.repeat(np.arange(V), counts)
    idx = np.zeros((V, kmax), np.int64)
    w = np.zeros((V, kmax))
    idx[vert, slot] = flat[:, 0].astype(np.int64)
    w[vert, slot] = flat[:, 1]
    return pack_arrays(idx, w, num_joints, width)


def pack_arrays(idx, w, num_joints: int, width: int | None = None):
    """Pad ``[V, k]`` index/weight arrays to width 4, 8 or k, check them and normalise."""
    idx = np.asarray(idx, dtype=np.int64)
    w = np.asarray(w, dtype=np.float64)
    V, k = idx.shape
    width = _width(k) if width is None else int(width)
    if width < k:
        raise ValidationError(f"influence width {width} is below the largest count {k}")
    bad = ((idx < 0) | (idx >= num_joints)) & (w != 0)
    if bad.any():
        v, c = np.argwhere(bad)[0]
        raise ValidationError(f"vertex {v}: joint index {idx[v, c]} but the skeleton has {num_joints} joints")
    neg = ~np.isfinite(w) | (w < 0)
    if neg.any():
        v, c = np.argwhere(neg)[0]
        raise ValidationError(f"vertex {v}: weight {w[v, c]} must be finite and >= 0")
    s = w.sum(1)
    if np.any(s <= 0):
        raise ValidationError(f"vertex {int(np.flatnonzero(s <= 0)[0])}: weights sum to 0")
    out_i = np.zeros((V, width), np.int32)
    out_w = np.zeros((V, width))
    out_i[:, :k] = np.where(w != 0, idx, 0)
    out_w[:, :k] = w / s[:, None]
    return out_i, out_w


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
        skinning_method: ``"classicLinear"`` (the blend above) or
            ``"dualQuaternion"`` (:mod:`warpanim.kernels.rig.skin_dq`, UsdSkel's
            dual-quaternion blend; rigid joint transforms).
    """

    def __init__(
        self,
        skeleton,
        points,
        influences,
        triangles,
        bind_matrices,
        normals=None,
        texcoords=None,
        materials=None,
        source=None,
        width=None,
        skinning_method: str = "classicLinear",
    ):
        if skinning_method not in ("classicLinear", "dualQuaternion"):
            raise ValidationError(
                f"skinning_method: expected 'classicLinear' or 'dualQuaternion', got {skinning_method!r}"
            )
        self.skinning_method = skinning_method
        self.skeleton = skeleton
        self.device = skeleton.device
        self.source = source
        J = skeleton.num_joints
        self.rest_points = as_float_array("points", points, (None, 3))
        V = self.rest_points.shape[0]
        self.triangles = as_index_array("triangles", triangles, (None, 3), V)
        self.rest_normals = (
            vertex_normals(self.rest_points, self.triangles)
            if normals is None
            else as_float_array("normals", normals, (V, 3))
        )
        self.texcoords = None if texcoords is None else as_float_array("texcoords", texcoords, (V, 2))
        self.materials = list(materials or [])
        if isinstance(influences, tuple):
            ji = np.asarray(influences[0])
            jw = np.asarray(influences[1], dtype=np.float64)
            if ji.ndim != 2 or ji.shape[0] != V or jw.shape != ji.shape:
                raise ValidationError(f"influences: expected two ({V}, K) arrays, got {ji.shape} and {jw.shape}")
            self.joint_indices, self.joint_weights = pack_arrays(ji, jw, J, width)
        else:
            if len(influences) != V:
                raise ValidationError(f"influences: {len(influences)} rows but {V} points")
            self.joint_indices, self.joint_weights = pack_influences(influences, J, width)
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

    @property
    def live_width(self) -> int:
        """Influence columns the kernels read: the stored width less trailing all-zero columns
        (the wasp's skin is packed to 4 but no vertex has more than 2 influences)."""
        if getattr(self, "_live", None) is None:
            nz = np.flatnonzero((self.joint_weights != 0).any(axis=0))
            self._live = int(nz[-1]) + 1 if len(nz) else 1
        return self._live

    def add_morph(self, morph: Morph) -> int:
        """Attach a blend shape; returns its index in ``morph_weights`` columns."""
        if morph.num_vertices != self.num_vertices:
            raise ValidationError(
                f"morph {morph.name}: made for {morph.num_vertices} vertices, skin has {self.num_vertices}"
            )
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
        """``W B^-1`` per instance and joint, ``[N, J]`` (3x4 rows)."""
        if world.requires_grad and active_tape() is not None:
            raise GradientError(
                "skinning_matrices: its kernel has no adjoint; under a wp.Tape use deform_tape(world, ...)"
            )
        n, J = world.shape
        if out is None:
            out = wp.empty((n, J), dtype=K.mat34, device=self.device)
        parallel.launch(
            K.skinning_matrices, (n, J), [world, self._d["bind_inverse"], out], device=self.device, cost_ns=MATS_NS
        )
        return out

    def deform_device(
        self, mats: wp.array, morph_weights: wp.array, points: wp.array, normals: wp.array | None = None
    ) -> None:
        """Blend shapes + skinning into ``points`` (and ``normals``) ``[N, V]`` vec3; one launch.

        With ``normals=None`` only the points are computed (about 40% less work).
        """
        if (mats.requires_grad or morph_weights.requires_grad) and active_tape() is not None:
            raise GradientError("deform_device: its kernel has no adjoint; under a wp.Tape use deform_tape(world, ...)")
        d = self._d
        n, J = mats.shape
        block = 1 if self.device.is_cuda else BLOCK
        blocks = (self.num_vertices + block - 1) // block
        width = self.live_width
        joint_index, joint_weight = self._influences(width)
        dq = self.skinning_method == "dualQuaternion"
        if dq:
            from ..kernels.rig import skin_dq as KD

            real = wp.empty((n, J), dtype=wp.quat, device=self.device)
            dual = wp.empty((n, J), dtype=wp.quat, device=self.device)
            parallel.launch(KD.dual_quaternions, (n, J), [mats, real, dual], device=self.device, cost_ns=DQ_NS)
            kernel = KD.skin_dq_kernel(width, normals is not None, self.num_morphs > 0)
            head = [real.flatten(), dual.flatten()]
        else:
            kernel = K.skin_kernel(width, normals is not None, self.num_morphs > 0)
            head = [mats.flatten()]
        if points.shape != (n, self.num_vertices) or (normals is not None and normals.shape != points.shape):
            raise ValidationError(
                f"deform_device: points and normals must be ({n}, {self.num_vertices}) vec3 arrays, got"
                f" {points.shape} and {None if normals is None else normals.shape}"
            )
        flat_points = points.flatten()
        morphs = [d["morph_start"], d["morph_target"], d["morph_dpos"], d["morph_dnrm"], morph_weights]
        if not dq and self.num_morphs == 0:
            morphs = []  # the LBS kernel without blend shapes takes no morph arrays
        parallel.launch(
            kernel,
            n * blocks,
            [
                *head,
                J,
                d["points"],
                d["normals"],
                joint_index,
                joint_weight,
                *morphs,
                block,
                blocks,
                flat_points,
                flat_points if normals is None else normals.flatten(),
            ],
            device=self.device,
            cost_ns=_skin_block_ns(width, normals is not None, dq),
        )

    def deform_tape(self, world: wp.array, morph_weights: wp.array | None = None, column: int = 0):
        """``(points, normals, mats)`` ``[N, V]`` for world matrices ``world`` ``[N, J]``, blend-shape
        weights ``morph_weights[:, column:column + M]`` (``[N, >= column + M]``; needed when the skin
        has blend shapes) by the differentiable kernels of :mod:`warpanim.kernels.rig.grad`, in
        fresh arrays with gradients (a ``wp.Tape`` carries them back to ``world`` and the
        weights). Linear blend skinning only: dual quaternions raise
        :class:`~warpanim.errors.GradientError` (no differentiable form yet)."""
        from ..kernels.rig import grad as KG

        if self.skinning_method != "classicLinear":
            raise GradientError(f"deform_tape: {self.skinning_method} skinning has no differentiable form")
        n, J = world.shape
        V, dev, d = self.num_vertices, self.device, self._d
        mats = wp.empty((n, J), dtype=K.mat34, device=dev, requires_grad=True)
        wp.launch(KG.skinning_matrices, (n, J), inputs=[world, d["bind_inverse"]], outputs=[mats], device=dev)
        morphs = self.num_morphs > 0
        if morphs and (morph_weights is None or morph_weights.shape[1] < column + self.num_morphs):
            raise ValidationError(f"deform_tape: morph_weights must have {column + self.num_morphs} columns")
        base = wp.empty((n, V), dtype=wp.vec3, device=dev, requires_grad=morphs)
        base_n = wp.empty((n, V), dtype=wp.vec3, device=dev, requires_grad=morphs)
        wp.launch(KG.rest_shape, (n, V), inputs=[d["points"], d["normals"]], outputs=[base, base_n], device=dev)
        if morphs:
            start = d["morph_start"].numpy()
            vertex = wp.array(np.repeat(np.arange(V), np.diff(start)).astype(np.int32), dtype=wp.int32, device=dev)
            wp.launch(
                KG.morph_points,
                (n, int(start[-1])),
                inputs=[vertex, d["morph_target"], d["morph_dpos"], d["morph_dnrm"], morph_weights, int(column)],
                outputs=[base, base_n],
                device=dev,
            )
        width = self.live_width
        index, weight = self._influences(width)
        points = wp.empty((n, V), dtype=wp.vec3, device=dev, requires_grad=True)
        normals = wp.empty((n, V), dtype=wp.vec3, device=dev, requires_grad=True)
        wp.launch(
            KG.skin_kernel(width),
            (n, V),
            inputs=[mats, base, base_n, index, weight],
            outputs=[points, normals],
            device=dev,
        )
        return points, normals, mats

    def _influences(self, width: int):
        """The first ``width`` influence columns as one index and one weight vector per vertex."""
        cache = self.__dict__.setdefault("_infl", {})
        if width not in cache:
            vec_i, vec_w = K.influence_types(width)
            cache.clear()
            cache[width] = (
                wp.array(np.ascontiguousarray(self.joint_indices[:, :width]), dtype=vec_i, device=self.device),
                wp.array(np.ascontiguousarray(self.joint_weights[:, :width]), dtype=vec_w, device=self.device),
            )
        return cache[width]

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
        """Skinned ``(points [N, V, 3], normals [N, V, 3])`` numpy for world matrices ``[N, J, 4, 4]``.

        Host matrices are checked (a non-finite one, or one beyond float32, is a
        :class:`ValidationError` naming it); a Warp array is the unchecked device path.
        """
        if not isinstance(world, wp.array):
            w = np.asarray(world, dtype=np.float64)
            if w.ndim == 3:
                w = w[None]
            if w.shape[1:] != (self.skeleton.num_joints, 4, 4):
                raise ValidationError(f"world: expected shape (N, {self.skeleton.num_joints}, 4, 4), got {w.shape}")
            ok = (np.isfinite(w) & (np.abs(w) <= np.finfo(np.float32).max)).all(axis=(2, 3))
            if not ok.all():
                n, j = np.argwhere(~ok)[0]
                raise ValidationError(f"world[{n}, {j}]: matrix of joint {j} is not finite in float32")
            world = wp.array(w.astype(np.float32), dtype=wp.mat44, device=self.device)
        n = world.shape[0]
        mats = self.skinning_matrices(world)
        pts = wp.empty((n, self.num_vertices), dtype=wp.vec3, device=self.device)
        nrm = wp.empty((n, self.num_vertices), dtype=wp.vec3, device=self.device)
        self.deform_device(mats, self.morph_weight_array(morph_weights, n), pts, nrm)
        return pts.numpy(), nrm.numpy()
