"""Forces on particles; each is one kernel launch per step (CSE169 review, "Forces").

A force is bound to a :class:`~warpanim.sim.particles.system.ParticleModel` when it
is added to a system (that is where its arrays are checked) and then only
launches. Scalar parameters are fixed once bound; the wind of :class:`Drag`
lives on the device so it can change every frame under a captured graph.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.particles import forces as K
from ...kernels.sim.particles import grad as G
from ...validate import as_float_array, as_index_array, check_positive, check_scalar, check_vec3
from ..core import Force

__all__ = [
    "Drag",
    "Force",
    "Gravity",
    "NBodyGravity",
    "ScatterPlan",
    "SpringCSR",
    "SpringDampers",
    "banded_rank",
    "colour_runs",
    "group_by_owner",
]

# Single-core cost per launched element (ns), measured on the 2-core build machine
# (1M particles, or a 128x128 cloth's 97k springs, in a captured graph, divided by
# the count); they only decide whether warpanim.parallel.launch splits a launch.
COST_GRAVITY_NS = 0.8
COST_DRAG_NS = 2.1
COST_NBODY_PAIR_NS = 1.5  # per pair (a body's cost is this times the body count)
COST_SPRING_NS = 4.7  # per spring (a run's cost is its springs times this)


class Gravity(Force):
    """Uniform gravity ``f = m g`` with ``g`` in m/s^2 (default ``(0, -9.81, 0)``).

    Declares ``fuse_into_clear``: as the first force, a particle solver folds it
    into its clear pass (one pass fewer per step)."""

    kernel = K.uniform_gravity
    fuse_into_clear = True
    differentiable = True
    acts_on = ("particles",)
    shared = "gravity"  # on rigid bodies it runs as BodyGravity(g)

    def __init__(self, g=(0.0, -9.81, 0.0)):
        self.g = wp.vec3(*check_vec3("g", g))

    def shared_params(self) -> dict:
        return {"g": tuple(self.g)}

    def fused_value(self):
        return tuple(self.g)

    def apply_rollout(self, model, state_in, state_out) -> None:
        wp.launch(
            G.gravity,
            model.count,
            inputs=[model.mass, state_in.alive, self.g],
            outputs=[state_out.f],
            device=model.device,
        )

    def apply(self, model, state) -> None:
        parallel.launch(
            self.kernel,
            model.count,
            [model.mass, state.alive, self.g, state.f],
            device=model.device,
            cost_ns=COST_GRAVITY_NS,
        )


class NBodyGravity(Force):
    """Newtonian gravity between all pairs, ``f = G m1 m2 / d^2 e``.

    Args:
        G: gravitational constant (SI: 6.674e-11 m^3 kg^-1 s^-2; scenes often use 1).
        softening: length eps; the force becomes ``G m1 m2 d / (d^2 + eps^2)^(3/2)``
            (Plummer softening), which stays finite at close approach.
    """

    kernel = K.nbody_gravity
    acts_on = ("particles",)

    def __init__(self, G: float = 6.674e-11, softening: float = 0.0):
        self.G = check_scalar("G", G, nonnegative=True)
        self.eps2 = check_scalar("softening", softening, nonnegative=True) ** 2

    def apply(self, model, state) -> None:
        parallel.launch(
            self.kernel,
            model.count,
            [state.x, model.mass, state.alive, self.G, self.eps2, state.f],
            device=model.device,
            cost_ns=COST_NBODY_PAIR_NS * model.count,
        )


class Drag(Force):
    """Aerodynamic drag ``f = -1/2 rho |u|^2 c_d a e``, ``u = v - wind``, ``e = u/|u|``.

    Args:
        density: air density rho, kg/m^3 (1.225 at sea level).
        cd: drag coefficient (0.47 for a sphere).
        area: cross-section a in m^2, scalar or per particle; default ``pi r^2``.
        wind: air velocity in m/s; change it any time with :meth:`set_wind`.

    On a system built with ``requires_grad`` the ``wind`` array (``[1]`` vec3) and
    ``cd_array`` (``[1]``, the coefficient :meth:`~warpanim.sim.core.System.rollout` reads)
    carry gradients: after ``tape.backward`` their ``.grad`` holds d loss / d wind, d c_d.
    """

    kernel = K.aerodynamic_drag
    differentiable = True
    acts_on = ("particles",)
    shared = "drag"  # on rigid bodies it runs as BodyDrag (area default: each body's bounding sphere)

    def __init__(self, density: float = 1.225, cd: float = 0.47, area=None, wind=(0.0, 0.0, 0.0)):
        self.density = check_scalar("density", density, nonnegative=True)
        self.cd = check_scalar("cd", cd, nonnegative=True)
        self._area = area
        self._wind0 = check_vec3("wind", wind)

    def shared_params(self) -> dict:
        return {"density": self.density, "cd": self.cd, "area": self._area, "wind": tuple(self._wind0)}

    def bind(self, model, state) -> None:
        super().bind(model, state)
        if self._area is None:
            a = math.pi * model.radius_host**2
        else:
            a = as_float_array("area", self._area, (model.count,), broadcast=True)
            check_positive("area", a, allow_zero=True)
        g = bool(getattr(model, "requires_grad", False))
        self.area = wp.array(a, dtype=float, device=model.device)
        self.wind = wp.array([self._wind0], dtype=wp.vec3, device=model.device, requires_grad=g)
        self.cd_array = wp.array([self.cd], dtype=float, device=model.device, requires_grad=g)

    def apply_rollout(self, model, state_in, state_out) -> None:
        wp.launch(
            G.drag,
            model.count,
            inputs=[state_in.v, self.area, state_in.alive, self.wind, 0.5 * self.density, self.cd_array],
            outputs=[state_out.f],
            device=model.device,
        )

    def set_wind(self, wind) -> None:
        """Set the air velocity (m/s); safe between captured-graph replays."""
        if self.bound is not None and self.bound is not self:  # running as another model's drag
            return self.bound.set_wind(wind)
        self.wind.assign(np.asarray([check_vec3("wind", wind)], dtype=np.float32))

    def apply(self, model, state) -> None:
        parallel.launch(
            self.kernel,
            model.count,
            [state.v, self.area, state.alive, self.wind, 0.5 * self.density * self.cd, state.f],
            device=model.device,
            cost_ns=COST_DRAG_NS,
        )


def group_by_owner(owner: np.ndarray, device, rank: np.ndarray | None = None):
    """CSR grouping of elements by an owning particle: ``(order, owners, start)`` with
    ``order`` the host permutation that sorts the elements by owner (stable; by the
    owner's ``rank`` when given, see :func:`banded_rank`), ``owners[o]`` the o-th distinct
    owner and ``start[o] .. start[o+1]`` its run in sorted order (device arrays, int32)."""
    owner = np.asarray(owner)
    key = owner if rank is None else np.asarray(rank)[owner]
    order = np.argsort(key, kind="stable")
    k = key[order]
    first = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]])) if len(k) else np.zeros(0, dtype=np.int64)
    owners = owner[order][first]
    start = np.concatenate([first, [len(k)]]).astype(np.int32)
    return (
        order,
        wp.array(owners.astype(np.int32), dtype=wp.int32, device=device),
        wp.array(start, dtype=wp.int32, device=device),
    )


def banded_rank(points: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """A rank for each particle under which the ``pairs`` (particles an element joins)
    span few ranks, for :func:`colour_runs`' blocks: the index order when it already does
    (grids, hair: reach at most an eighth of the particles) or when there are under 2048
    particles (too few to split), else the particles sorted
    along the axis of the rest shape ``points`` that spans least (a mesh whose vertex
    order is scattered, e.g. a subdivided sphere, still gets many blocks)."""
    n = len(points)
    ident = np.arange(n)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)

    def reach(rank):
        r = rank[pairs]
        return int(np.abs(r[:, 0] - r[:, 1]).max()) if len(r) else 0

    best, best_reach = ident, reach(ident)
    if best_reach * 8 <= n or n < 2048:  # banded already, or too small to split at all
        return ident
    p = np.asarray(points, dtype=np.float64)
    for ax in range(p.shape[1]):
        rank = np.empty(n, dtype=np.int64)
        rank[np.argsort(p[:, ax], kind="stable")] = ident
        r = reach(rank)
        if r < best_reach:
            best, best_reach = rank, r
    return best


class ScatterPlan(NamedTuple):
    """The launches of a CSR scatter kernel (:func:`colour_runs`): ``runs[c]`` (vec2i
    owner ranges, one thread each) and ``cost_ns[c]`` (per run) for each launch c."""

    runs: list
    cost_ns: list

    def launch(self, kernel, inputs, device) -> None:
        """Launch ``kernel(first, runs, *inputs)`` once per colour, in order."""
        for runs, cost in zip(self.runs, self.cost_ns):
            parallel.launch(kernel, runs.shape[0], [runs, *inputs], device=device, cost_ns=cost)


def colour_runs(owner: np.ndarray, start: np.ndarray, far: np.ndarray, cost_ns: float, device, block_min: int = 16):
    """Plan the launches of a kernel that scatters from owners to higher-ranked particles.

    ``owner`` (ascending, distinct) are the ranks (:func:`banded_rank`; the indices for a
    grid) of the CSR owners, ``start`` their runs of elements and ``far[e] >= owner`` the
    highest rank of a particle element e writes. On CUDA every owner
    is one thread (atomic scatter). On the CPU, where Warp's atomics are plain
    read-modify-writes, the particles are cut into blocks of ``S >= max(far - owner)``
    ranks, so an owner in block b writes only blocks b and b+1; the even blocks go in
    one launch and the odd blocks in a second, one thread per block. No two threads of
    a launch then write the same particle (``warpanim.parallel`` may split each launch
    over CPU threads), and each particle's additions come in an order fixed by the
    blocks, not by the thread count: the result is bit-identical at any thread count.
    A large reach ``far - owner`` means few blocks and so little parallelism (a grid's
    is two rows, hair's two particles, a sorted sphere's a band of latitude).

    Returns a :class:`ScatterPlan` (``cost_ns`` per element, e.g. per spring).
    """
    owner = np.asarray(owner, dtype=np.int64)
    start = np.asarray(start, dtype=np.int64)
    n = len(owner)
    counts = np.diff(start)
    if n == 0:
        return ScatterPlan([], [])
    if not wp.get_device(device).is_cpu:
        runs = np.stack([np.arange(n), np.arange(1, n + 1)], 1)
        return ScatterPlan([wp.array(runs.astype(np.int32), dtype=wp.vec2i, device=device)], [cost_ns * counts.mean()])
    run_of = np.repeat(np.arange(n), counts)
    reach = int((np.asarray(far, dtype=np.int64) - owner[run_of]).max()) if len(run_of) else 0
    size = max(reach, int(block_min), 1)
    edges = np.searchsorted(owner, np.arange(0, int(owner[-1]) + size + 1, size))
    lo, hi = edges[:-1], edges[1:]
    plan_runs, plan_cost = [], []
    for colour in (0, 1):
        sel = np.arange(colour, len(lo), 2)
        sel = sel[hi[sel] > lo[sel]]
        if len(sel) == 0:
            continue
        work = (start[hi[sel]] - start[lo[sel]]).sum()
        runs = np.stack([lo[sel], hi[sel]], 1).astype(np.int32)
        plan_runs.append(wp.array(runs, dtype=wp.vec2i, device=device))
        plan_cost.append(cost_ns * work / len(sel))
    return ScatterPlan(plan_runs, plan_cost)


class SpringCSR(NamedTuple):
    """Springs grouped by their lower-ranked end (:func:`banded_rank`: the lower index for
    grids and hair), as the spring kernels read them:
    thread o takes particle ``owner[o]`` and springs ``start[o] .. start[o+1]``,
    whose other ends are ``other[s]`` and parameters ``params[s] = (l0, k_s, k_d)``.
    ``owners`` is the number of groups (the launch size)."""

    owner: wp.array
    start: wp.array
    other: wp.array
    params: wp.array
    owners: int


class SpringDampers(Force):
    """Spring-dampers between particle pairs (CSE169 review, "Spring-dampers").

    ``f1 = (-k_s (l0 - l) - k_d (v1 - v2).e) e``, ``f2 = -f1``, ``e = (x2 - x1)/l``.

    Args:
        pairs: int ``[M, 2]`` particle indices, the two ends distinct.
        ks: spring constant N/m, scalar or ``[M]``, >= 0.
        kd: damping constant N s/m, scalar or ``[M]``, >= 0.
        rest_length: l0 in m, scalar or ``[M]``; default: the lengths when bound.
        kind: optional int ``[M]`` labels kept for queries (a cloth's structural,
            shear and bend classes).

    After binding, :attr:`csr` is the grouped layout (:class:`SpringCSR`) that
    solvers treating the springs implicitly read.

    On the CPU the springs run in two launches over two-coloured particle blocks
    (:func:`colour_runs`), which split over CPU threads with bit-identical results.

    On a system built with ``requires_grad`` the arrays ``ks``, ``kd`` and ``rest_length``
    (caller's order) carry gradients, which :meth:`~warpanim.sim.core.System.rollout`
    (one thread per spring, atomic adds) fills under a tape.
    """

    kernel = K.spring_dampers
    differentiable = True
    acts_on = ("particles",)

    def __init__(self, pairs, ks, kd=0.0, rest_length=None, kind=None):
        self._pairs, self._ks, self._kd, self._rest = pairs, ks, kd, rest_length
        self.kind = None if kind is None else np.asarray(kind, dtype=np.int32)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        pairs = as_index_array("pairs", self._pairs, (None, 2), model.count)
        same = pairs[:, 0] == pairs[:, 1]
        if same.any():
            i = int(np.flatnonzero(same)[0])
            raise ValidationError(f"pairs[{i}]: both ends are particle {pairs[i, 0]}")
        m = pairs.shape[0]
        ks = as_float_array("ks", self._ks, (m,), broadcast=True)
        kd = as_float_array("kd", self._kd, (m,), broadcast=True)
        check_positive("ks", ks, allow_zero=True)
        check_positive("kd", kd, allow_zero=True)
        self.count = m
        if self.kind is not None and self.kind.shape != (m,):
            raise ValidationError(f"kind: expected shape ({m},), got {self.kind.shape}")
        g = bool(getattr(model, "requires_grad", False))
        self.pairs = wp.array(pairs, dtype=wp.vec2i, device=model.device)
        self.ks = wp.array(ks, dtype=float, device=model.device, requires_grad=g)
        self.kd = wp.array(kd, dtype=float, device=model.device, requires_grad=g)
        if self._rest is None:
            x = state.x.numpy().astype(np.float64)
            rest = np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)
        else:
            rest = as_float_array("rest_length", self._rest, (m,), broadcast=True)
            check_positive("rest_length", rest, allow_zero=True)
        self.rest_length = wp.array(rest, dtype=float, device=model.device, requires_grad=g)
        self._rest_points = state.x.numpy()
        self._pack(pairs, rest, ks, kd, model.device)

    def _pack(self, pairs, rest, ks, kd, device) -> None:
        """Group the springs by their lower-ranked end for the kernel (CSR, see
        :func:`warpanim.kernels.sim.particles.forces.spring_dampers`). ``pairs``, ``ks``,
        ``kd`` and ``rest_length`` keep the caller's order for queries."""
        rank = banded_rank(self._rest_points, pairs)
        swap = rank[pairs[:, 0]] > rank[pairs[:, 1]]
        lo = np.where(swap, pairs[:, 1], pairs[:, 0])
        hi = np.where(swap, pairs[:, 0], pairs[:, 1])
        order, owner, start = group_by_owner(lo, device, rank)
        other = wp.array(hi[order].astype(np.int32), dtype=wp.int32, device=device)
        params = np.stack([rest, ks, kd], axis=1)[order]
        self.plan = colour_runs(rank[owner.numpy()], start.numpy(), rank[hi[order]], COST_SPRING_NS, device)
        self.csr = SpringCSR(
            owner, start, other, wp.array(params.astype(np.float32), dtype=wp.vec3, device=device), int(owner.shape[0])
        )

    def apply_rollout(self, model, state_in, state_out) -> None:
        if self.count:
            wp.launch(
                G.springs,
                self.count,
                inputs=[state_in.x, state_in.v, self.pairs, self.rest_length, self.ks, self.kd],
                outputs=[state_out.f],
                device=model.device,
            )

    def apply(self, model, state) -> None:
        c = self.csr
        self.plan.launch(self.kernel, [state.x, state.v, c.owner, c.start, c.other, c.params, state.f], model.device)
