"""Forces on particles; each is one kernel launch per step (CSE169 review, "Forces").

A force is bound to a :class:`~warpanim.sim.particles.ParticleModel` when it
is added to a system (that is where its arrays are checked) and then only
launches. Scalar parameters are fixed once bound; the wind of :class:`Drag`
lives on the device so it can change every frame under a captured graph.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels import forces as K
from ..validate import as_float_array, as_index_array, check_positive, check_scalar, check_vec3
from .core import Force

__all__ = ["Drag", "Force", "Gravity", "NBodyGravity", "SpringCSR", "SpringDampers", "group_by_owner"]


class Gravity(Force):
    """Uniform gravity ``f = m g`` with ``g`` in m/s^2 (default ``(0, -9.81, 0)``).

    Declares ``fuse_into_clear``: as the first force, a particle solver folds it
    into its clear pass (one pass fewer per step)."""

    kernel = K.uniform_gravity
    fuse_into_clear = True

    def __init__(self, g=(0.0, -9.81, 0.0)):
        self.g = wp.vec3(*check_vec3("g", g))

    def fused_value(self):
        return tuple(self.g)

    def apply(self, model, state) -> None:
        wp.launch(self.kernel, model.count, inputs=[model.mass, state.alive, self.g, state.f], device=model.device)


class NBodyGravity(Force):
    """Newtonian gravity between all pairs, ``f = G m1 m2 / d^2 e``.

    Args:
        G: gravitational constant (SI: 6.674e-11 m^3 kg^-1 s^-2; scenes often use 1).
        softening: length eps; the force becomes ``G m1 m2 d / (d^2 + eps^2)^(3/2)``
            (Plummer softening), which stays finite at close approach.
    """

    kernel = K.nbody_gravity

    def __init__(self, G: float = 6.674e-11, softening: float = 0.0):
        self.G = check_scalar("G", G, nonnegative=True)
        self.eps2 = check_scalar("softening", softening, nonnegative=True) ** 2

    def apply(self, model, state) -> None:
        wp.launch(
            self.kernel,
            model.count,
            inputs=[state.x, model.mass, state.alive, self.G, self.eps2, state.f],
            device=model.device,
        )


class Drag(Force):
    """Aerodynamic drag ``f = -1/2 rho |u|^2 c_d a e``, ``u = v - wind``, ``e = u/|u|``.

    Args:
        density: air density rho, kg/m^3 (1.225 at sea level).
        cd: drag coefficient (0.47 for a sphere).
        area: cross-section a in m^2, scalar or per particle; default ``pi r^2``.
        wind: air velocity in m/s; change it any time with :meth:`set_wind`.
    """

    kernel = K.aerodynamic_drag

    def __init__(self, density: float = 1.225, cd: float = 0.47, area=None, wind=(0.0, 0.0, 0.0)):
        self.density = check_scalar("density", density, nonnegative=True)
        self.cd = check_scalar("cd", cd, nonnegative=True)
        self._area = area
        self._wind0 = check_vec3("wind", wind)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        if self._area is None:
            a = math.pi * model.radius_host**2
        else:
            a = as_float_array("area", self._area, (model.count,), broadcast=True)
            check_positive("area", a, allow_zero=True)
        self.area = wp.array(a, dtype=float, device=model.device)
        self.wind = wp.array([self._wind0], dtype=wp.vec3, device=model.device)

    def set_wind(self, wind) -> None:
        """Set the air velocity (m/s); safe between captured-graph replays."""
        self.wind.assign(np.asarray([check_vec3("wind", wind)], dtype=np.float32))

    def apply(self, model, state) -> None:
        wp.launch(
            self.kernel,
            model.count,
            inputs=[state.v, self.area, state.alive, self.wind, 0.5 * self.density * self.cd, state.f],
            device=model.device,
        )


def group_by_owner(owner: np.ndarray, device):
    """CSR grouping of elements by an owning particle: ``(order, owners, start)`` with
    ``order`` the host permutation that sorts the elements by owner (stable),
    ``owners[o]`` the o-th distinct owner and ``start[o] .. start[o+1]`` its run in
    sorted order (device arrays, int32)."""
    order = np.argsort(owner, kind="stable")
    owners, counts = np.unique(owner[order], return_counts=True)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    return (
        order,
        wp.array(owners.astype(np.int32), dtype=wp.int32, device=device),
        wp.array(start, dtype=wp.int32, device=device),
    )


class SpringCSR(NamedTuple):
    """Springs grouped by their lower-index end, as the spring kernels read them:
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
    """

    kernel = K.spring_dampers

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
        self.pairs = wp.array(pairs, dtype=wp.vec2i, device=model.device)
        self.ks = wp.array(ks, dtype=float, device=model.device)
        self.kd = wp.array(kd, dtype=float, device=model.device)
        if self._rest is None:
            x = state.x.numpy().astype(np.float64)
            rest = np.linalg.norm(x[pairs[:, 1]] - x[pairs[:, 0]], axis=1)
        else:
            rest = as_float_array("rest_length", self._rest, (m,), broadcast=True)
            check_positive("rest_length", rest, allow_zero=True)
        self.rest_length = wp.array(rest, dtype=float, device=model.device)
        self._pack(pairs, rest, ks, kd, model.device)

    def _pack(self, pairs, rest, ks, kd, device) -> None:
        """Group the springs by their lower-index end for the kernel (CSR, see
        :func:`warpanim.kernels.forces.spring_dampers`). ``pairs``, ``ks``,
        ``kd`` and ``rest_length`` keep the caller's order for queries."""
        lo, hi = pairs.min(axis=1), pairs.max(axis=1)
        order, owner, start = group_by_owner(lo, device)
        other = wp.array(hi[order].astype(np.int32), dtype=wp.int32, device=device)
        params = np.stack([rest, ks, kd], axis=1)[order]
        self.csr = SpringCSR(
            owner, start, other, wp.array(params.astype(np.float32), dtype=wp.vec3, device=device), int(owner.shape[0])
        )

    def apply(self, model, state) -> None:
        c = self.csr
        if c.owners == 0:
            return
        wp.launch(
            self.kernel,
            c.owners,
            inputs=[state.x, state.v, c.owner, c.start, c.other, c.params, state.f],
            device=model.device,
        )
