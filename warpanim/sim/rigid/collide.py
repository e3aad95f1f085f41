"""Collision detection for rigid bodies: broad phase (bounding spheres and a
``wp.HashGrid`` over the centres, CSE169 review "Pair reduction") and the narrow
phase of :mod:`warpanim.kernels.sim.rigid.collide` (which shape pairs are exact and which
approximate is listed there).

:class:`Collider` turns a body model and state into a deterministic contact
list (same order on every run and device: per-body slots, scan, compact; no atomics
decide an order). Arrays grow when a step finds more pairs or contacts than
fit, so nothing is dropped. Ground planes are ``(n, d)`` with ``n . x = d`` on
the plane and bodies kept on the ``+n`` side; the default is the ground y = 0.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.rigid import arrays as KA
from ...kernels.sim.rigid import broad as KB
from ...kernels.sim.rigid import collide as KN

MAX_PAIR_CONTACTS = int(KN.MAX_PAIR_CONTACTS)
GROUND = ((0.0, 1.0, 0.0), 0.0)

# measured cost per element on one core of the build machine (ns): only whether
# warpanim.parallel.launch splits a launch depends on them, never the results
COST_QUERY_NS = 400.0  # hash-grid query per body
COST_COMPACT_NS = 20.0
COST_NARROW_NS = 250.0  # per candidate pair


def as_planes(planes, device) -> wp.array:
    """``[(normal, offset), ...]`` -> vec4 array of unit normals and offsets (m)."""
    rows = []
    for k, pl in enumerate(planes):
        try:
            n, d = pl
            n = np.asarray(n, dtype=np.float64).reshape(3)
            d = float(d)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"plane {k}: expected (normal (3,), offset), got {pl!r}") from exc
        ln = np.linalg.norm(n)
        if not np.isfinite(ln) or ln == 0.0 or not np.isfinite(d):
            raise ValidationError(f"plane {k}: normal must be finite and non-zero, offset finite")
        rows.append([*(n / ln), d])
    arr = np.asarray(rows, dtype=np.float32).reshape(-1, 4)
    if arr.shape[0] == 0:
        arr = np.zeros((0, 4), np.float32)
    return wp.array(arr, dtype=wp.vec4, device=device)


def bundle(cls, arrays: dict):
    """A ``wp.struct`` instance of ``cls`` with its fields set from ``arrays`` (by name): the
    rigid kernels' array bundles (:mod:`warpanim.kernels.sim.rigid.arrays`) hold references,
    so a bundle stays valid until an array behind it is replaced."""
    out = cls()
    for k, v in arrays.items():
        setattr(out, k, v)
    return out


class Collider:
    """Broad + narrow phase over one body model.

    ``detect(model, state)`` fills :attr:`count` contacts in the arrays
    ``body_a, body_b`` (``b < 0``: plane ``-1 - b``), ``point`` (world, m),
    ``normal`` (unit, from b to a), ``sep`` (m, negative = penetration) and
    ``feature`` (warm-start key within the pair). ``margin`` (m) makes contacts
    before touching (speculative), which keeps fast bodies from tunnelling
    through thin shapes in one step. ``broad="grid"`` (default) or ``"brute"``
    (O(N^2), the reference). The grid's cell and every query's reach follow the
    largest bounding sphere, so one body far larger than the rest (a floor made of
    a box) slows every query: make grounds planes.
    """

    def __init__(self, planes=(GROUND,), margin: float = 0.01, broad: str = "grid", cell: float | None = None):
        if broad not in ("grid", "brute"):
            raise ValidationError(f"Collider: broad must be 'grid' or 'brute', got {broad!r}")
        if not (np.isfinite(margin) and margin >= 0.0):
            raise ValidationError(f"Collider: margin must be >= 0, got {margin}")
        self.plane_list = list(planes)
        self.margin = float(margin)
        self.broad = broad
        self.cell = cell
        self.device = None
        self.count = 0
        self.pair_count = 0

    def bind(self, model) -> None:
        d = self.device = model.device
        n = self.n = int(model.body_count)
        self.planes = as_planes(self.plane_list, d)
        radius = model.shape_radius.numpy()
        self.max_radius = float(radius.max()) if n else 0.0
        cell = self.cell or max(2.0 * self.max_radius + self.margin, 1e-3)
        dim = int(np.clip(round(np.cbrt(max(n, 1)) * 2), 8, 128))
        self.grid = wp.HashGrid(dim, dim, dim, device=d)
        self._cell = cell
        self.pair_counts = wp.zeros(max(n, 1), dtype=wp.int32, device=d)
        self.pair_offsets = wp.zeros(max(n, 1), dtype=wp.int32, device=d)
        self.total = wp.zeros(2, dtype=wp.int32, device=d)
        self._slots = 16
        self._slot_b = wp.zeros(max(n, 1) * self._slots, dtype=wp.int32, device=d)
        self.exclude = wp.zeros(0, dtype=wp.int64, device=d)
        self._state_key = None
        self._alloc_pairs(max(4 * n, 64))
        self._alloc_contacts(max(4 * n, 64))

    def set_excluded(self, keys) -> None:
        """Body pairs that never collide: sorted int64 keys ``min * N + max`` (jointed bodies)."""
        self.exclude = wp.array(np.unique(np.asarray(keys, dtype=np.int64)), dtype=wp.int64, device=self.device)

    def _alloc_pairs(self, cap: int) -> None:
        d = self.device
        self.pair_capacity = cap
        self.pair_a = wp.zeros(cap, dtype=wp.int32, device=d)
        self.pair_b = wp.zeros(cap, dtype=wp.int32, device=d)
        self.pair_ncon = wp.zeros(cap, dtype=wp.int32, device=d)
        self.con_offsets = wp.zeros(cap, dtype=wp.int32, device=d)
        s = cap * MAX_PAIR_CONTACTS
        self.s_point = wp.zeros(s, dtype=wp.vec3, device=d)
        self.s_normal = wp.zeros(s, dtype=wp.vec3, device=d)
        self.s_sep = wp.zeros(s, dtype=float, device=d)
        self.s_feat = wp.zeros(s, dtype=wp.int32, device=d)
        self._pairs = bundle(KA.PairList, {"a": self.pair_a, "b": self.pair_b})
        self._pair_slots = bundle(
            KN.PairSlots,
            {"ncon": self.pair_ncon, "point": self.s_point, "normal": self.s_normal, "sep": self.s_sep,
             "feature": self.s_feat},
        )  # fmt: skip

    def _alloc_contacts(self, cap: int) -> None:
        d = self.device
        self.capacity = cap
        self.body_a = wp.zeros(cap, dtype=wp.int32, device=d)
        self.body_b = wp.zeros(cap, dtype=wp.int32, device=d)
        self.point = wp.zeros(cap, dtype=wp.vec3, device=d)
        self.normal = wp.zeros(cap, dtype=wp.vec3, device=d)
        self.sep = wp.zeros(cap, dtype=float, device=d)
        self.feature = wp.zeros(cap, dtype=wp.int32, device=d)
        self.contact_list = bundle(
            KA.ContactList, {k: getattr(self, k) for k in ("body_a", "body_b", "point", "normal", "sep", "feature")}
        )

    def _shapes(self, model, state):
        """The narrow phase's shape bundle over this state's poses (rebuilt when the state or
        its layout changed; the state itself is kept, so a new one never passes for it)."""
        if self._state_key != state.layout or self._bundle_state is not state:
            self._body_shapes = bundle(
                KN.BodyShapes,
                {"type": model.shape_type, "size": model.shape_size, "mesh": model.shape_mesh, "x": state.body_x,
                 "q": state.body_q},
            )  # fmt: skip
            self._state_key, self._bundle_state = state.layout, state
        return self._body_shapes

    def kernels(self) -> list:
        return [
            KB.slot_pairs_grid,
            KB.slot_stats,
            KB.compact_slots,
            KB.count_pairs_brute,
            KB.write_pairs_brute,
            KB.pair_total,
            KN.narrow_phase,
            KN.compact_contacts,
        ]

    # -- broad phase --------------------------------------------------------------------
    def find_pairs(self, model, state) -> int:
        """Candidate pairs (bounding spheres within ``margin``) into ``pair_a/pair_b``; returns the count.
        Body pairs ``i < j`` come grouped by ``i``, each body's plane pairs first."""
        d, n = self.device, self.n
        if n == 0:
            self.pair_count = 0
            return 0
        x, r, im = state.body_x, model.shape_radius, model.body_inv_mass
        if self.broad == "grid":
            self.grid.build(x, self._cell)
            while True:  # one query pass into per-body slots; more slots if a body overflowed
                parallel.launch(
                    KB.slot_pairs_grid,
                    n,
                    [self.grid.id, x, r, im, self.planes, self.max_radius, self.margin, self._slots, self._slot_b,
                     self.pair_counts],
                    device=d,
                    cost_ns=COST_QUERY_NS,
                )  # fmt: skip
                wp.launch(KB.slot_stats, dim=1, inputs=[self.pair_counts, self.total], device=d)
                total, most = (int(v) for v in self.total.numpy()[:2])
                if most <= self._slots:
                    break
                self._slots = int(most * 1.25) + 2
                self._slot_b = wp.zeros(n * self._slots, dtype=wp.int32, device=d)
            wp.utils.array_scan(self.pair_counts, self.pair_offsets, inclusive=False)
            if total > self.pair_capacity:
                self._alloc_pairs(int(total * 1.5) + 16)
            parallel.launch(
                KB.compact_slots,
                n,
                [self._slot_b, self.pair_counts, self.pair_offsets, self._slots, self._pairs],
                device=d,
                cost_ns=COST_COMPACT_NS,
            )
        else:
            args = [x, r, im, self.planes, self.margin]
            wp.launch(KB.count_pairs_brute, dim=n, inputs=[*args, self.pair_counts], device=d)
            wp.utils.array_scan(self.pair_counts, self.pair_offsets, inclusive=False)
            wp.launch(KB.pair_total, dim=1, inputs=[self.pair_counts, self.pair_offsets, self.total], device=d)
            total = int(self.total.numpy()[0])
            if total > self.pair_capacity:
                self._alloc_pairs(int(total * 1.5) + 16)
            wp.launch(
                KB.write_pairs_brute,
                dim=n,
                inputs=[*args, self.pair_offsets, self.pair_capacity, self._pairs],
                device=d,
            )
        self.pair_count = total
        return total

    def pairs(self) -> np.ndarray:
        """The last broad phase's pairs as an ``(P, 2)`` int array (host copy)."""
        p = self.pair_count
        return np.stack([self.pair_a.numpy()[:p], self.pair_b.numpy()[:p]], axis=1)

    # -- narrow phase ---------------------------------------------------------------------
    def detect(self, model, state) -> int:
        """Broad then narrow phase; returns the number of contacts (also :attr:`count`)."""
        d = self.device
        p = self.find_pairs(model, state)
        if p == 0:
            self.count = 0
            return 0
        parallel.launch(
            KN.narrow_phase,
            p,
            [self._pairs, self._shapes(model, state), self.planes, self.margin, self.exclude, self._pair_slots],
            device=d,
            cost_ns=COST_NARROW_NS,
        )
        ncon = self.pair_ncon[:p]
        offs = self.con_offsets[:p]
        wp.utils.array_scan(ncon, offs, inclusive=False)
        wp.launch(KB.pair_total, dim=1, inputs=[ncon, offs, self.total], device=d)
        total = int(self.total.numpy()[0])
        if total > self.capacity:
            self._alloc_contacts(int(total * 1.5) + 16)
        parallel.launch(
            KN.compact_contacts,
            p,
            [self._pairs, self._pair_slots, self.con_offsets, self.capacity, self.contact_list],
            device=d,
            cost_ns=COST_COMPACT_NS,
        )
        self.count = total
        return total

    def contacts(self) -> dict:
        """The last contacts as numpy arrays (host copies), keyed by field name."""
        c = self.count
        return {
            "body_a": self.body_a.numpy()[:c],
            "body_b": self.body_b.numpy()[:c],
            "point": self.point.numpy()[:c],
            "normal": self.normal.numpy()[:c],
            "sep": self.sep.numpy()[:c],
            "feature": self.feature.numpy()[:c],
        }
