"""Blend shapes (morph targets) as sparse per-vertex deltas (CSE169 review, "Shape interpolation").

``v' = v_base + sum_i phi_i (v_i - v_base)`` for positions and normals; the
normals are renormalised after skinning.
"""

from __future__ import annotations

import numpy as np

from ..errors import ValidationError
from ..validate import as_float_array, as_index_array


class Morph:
    """One target: vertex ``indices [K]`` with position and normal deltas ``[K, 3]``."""

    def __init__(self, name: str, num_vertices: int, indices, dpos, dnrm=None):
        self.name = name
        self.num_vertices = int(num_vertices)
        idx = as_index_array(f"{name}.indices", indices, (None,), self.num_vertices)
        k = idx.shape[0]
        if len(np.unique(idx)) != k:
            dup = int(np.flatnonzero(np.bincount(idx) > 1)[0])
            raise ValidationError(f"{name}: vertex {dup} is listed twice")
        self.indices = idx.astype(np.int32)
        self.dpos = as_float_array(f"{name}.dpos", dpos, (k, 3))
        self.dnrm = np.zeros((k, 3)) if dnrm is None else as_float_array(f"{name}.dnrm", dnrm, (k, 3))

    @classmethod
    def from_targets(cls, skin, indices, positions, normals=None, name: str = "morph") -> "Morph":
        """Build from absolute target positions (and optional ``(indices, normals)``)."""
        idx = np.asarray(indices, dtype=np.int64)
        dpos = np.asarray(positions, dtype=np.float64) - skin.rest_points[idx]
        dnrm = np.zeros_like(dpos)
        if normals is not None:
            nidx, nval = normals
            pos_of = {int(v): k for k, v in enumerate(idx)}
            for v, nv in zip(nidx, nval):
                if int(v) not in pos_of:  # a normal-only entry still changes that vertex
                    pos_of[int(v)] = len(idx)
                    idx = np.append(idx, v)
                    dpos = np.vstack([dpos, np.zeros(3)])
                    dnrm = np.vstack([dnrm, np.zeros(3)])
                dnrm[pos_of[int(v)]] = nv - skin.rest_normals[int(v)]
        return cls(name, skin.num_vertices, idx, dpos, dnrm)

    @property
    def num_entries(self) -> int:
        return len(self.indices)

    def apply(self, points, normals, weight: float):
        """float64 reference: the base shape with this target at ``weight``."""
        p, n = np.array(points, dtype=np.float64), np.array(normals, dtype=np.float64)
        p[self.indices] += weight * self.dpos
        n[self.indices] += weight * self.dnrm
        return p, n


def pack_morphs(morphs, num_vertices: int):
    """CSR by vertex: ``start [V+1]``, ``target [E]``, ``dpos [E, 3]``, ``dnrm [E, 3]``."""
    if not morphs:
        return np.zeros(num_vertices + 1, np.int32), np.zeros(1, np.int32), np.zeros((1, 3)), np.zeros((1, 3))
    vert = np.concatenate([m.indices for m in morphs])
    target = np.concatenate([np.full(m.num_entries, t, np.int32) for t, m in enumerate(morphs)])
    dpos = np.concatenate([m.dpos for m in morphs])
    dnrm = np.concatenate([m.dnrm for m in morphs])
    order = np.argsort(vert, kind="stable")
    start = np.concatenate([[0], np.cumsum(np.bincount(vert, minlength=num_vertices))]).astype(np.int32)
    return start, target[order], dpos[order], dnrm[order]
