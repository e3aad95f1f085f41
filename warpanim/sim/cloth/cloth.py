"""Cloth: a triangle mesh made of particles, spring-dampers and aerodynamic triangles.

(CSE169 review, "Cloth".) Not a separate engine: :func:`make_cloth` returns
a :class:`~warpanim.sim.particles.system.ParticleSystem` with one
:class:`~warpanim.sim.particles.forces.SpringDampers` force holding every spring class
(each class with its own ``k_s`` and ``k_d``), to which a scene adds
:class:`~warpanim.sim.cloth.aero.AeroTriangles`, gravity, colliders and pins.

Springs come from the topology: structural springs along edges, shear
springs across quad diagonals (grids), bending springs across each interior
edge's two opposite vertices (any triangle mesh). Rest lengths come from the
input shape. Degenerate (zero-area) triangles are skipped, with a warning
that counts them; an edge shared by more than two triangles (non-manifold)
gets one bending spring per pair of its opposite vertices.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ...errors import ValidationError
from ...validate import as_float_array, as_index_array, check_scalar
from ..particles.forces import SpringDampers
from ..particles.implicit import ImplicitEuler
from ..particles.system import ParticleSystem

STRUCTURAL, SHEAR, BEND = 0, 1, 2


@dataclass
class ClothMesh:
    """Rest shape: ``points [V, 3]`` (m), ``triangles [T, 3]``, optional ``texcoords [V, 2]``,
    and for grids the ``grid`` shape ``(nx, ny)`` (row-major vertices)."""

    points: np.ndarray
    triangles: np.ndarray
    texcoords: np.ndarray | None = None
    grid: tuple | None = None
    skipped_triangles: int = field(default=0)

    @classmethod
    def from_mesh(cls, points, triangles, texcoords=None) -> "ClothMesh":
        p = as_float_array("points", points, (None, 3))
        t = as_index_array("triangles", triangles, (None, 3), len(p))
        area2 = np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1)
        bad = (
            (area2 <= 1e-12 * max(1.0, float(np.abs(p).max()) ** 2))
            | (t[:, 0] == t[:, 1])
            | (t[:, 1] == t[:, 2])
            | (t[:, 0] == t[:, 2])
        )
        if bad.any():
            warnings.warn(f"cloth: skipped {int(bad.sum())} degenerate (zero-area) triangles", stacklevel=2)
        if bad.all():
            raise ValidationError("cloth: every triangle is degenerate")
        tc = None if texcoords is None else as_float_array("texcoords", texcoords, (len(p), 2))
        return cls(p, t[~bad], tc, skipped_triangles=int(bad.sum()))

    @classmethod
    def grid_mesh(cls, nx: int, ny: int, size=(1.0, 1.0), center=(0.0, 0.0, 0.0), axes="xz") -> "ClothMesh":
        """A rectangular ``nx`` x ``ny``-vertex grid of ``size`` metres in the plane of ``axes``
        (``"xz"`` horizontal, ``"xy"`` vertical), centred at ``center``."""
        nx, ny = int(nx), int(ny)
        if nx < 2 or ny < 2:
            raise ValidationError(f"grid: needs at least 2 x 2 vertices, got {nx} x {ny}")
        if len(axes) != 2 or any(a not in "xyz" for a in axes) or axes[0] == axes[1]:
            raise ValidationError(f"grid: axes must name two of x, y, z, got {axes!r}")
        u, v = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 1, ny))
        p = np.zeros((ny * nx, 3))
        p[:, "xyz".index(axes[0])] = (u.ravel() - 0.5) * size[0]
        p[:, "xyz".index(axes[1])] = (v.ravel() - 0.5) * size[1]
        p += np.asarray(center, dtype=np.float64)
        idx = np.arange(nx * ny).reshape(ny, nx)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
        tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        return cls(p, tris, np.stack([u.ravel(), v.ravel()], 1), grid=(nx, ny))

    @classmethod
    def from_file(cls, path) -> "ClothMesh":
        """An OBJ, PLY, STL ... through trimesh (merged into one triangle mesh)."""
        import trimesh

        m = trimesh.load(str(path), force="mesh", process=False)
        tc = getattr(m.visual, "uv", None)
        return cls.from_mesh(
            np.asarray(m.vertices), np.asarray(m.faces), None if tc is None or len(tc) != len(m.vertices) else tc
        )

    @classmethod
    def from_usd(cls, path, prim_path: str, time=None) -> "ClothMesh":
        """A USD ``Mesh`` (fan-triangulated), in world space at ``time``."""
        from ...io.usd_mesh import read_usd_mesh  # usd-core only where a file is read

        p, tris, tc = read_usd_mesh(path, prim_path, time)
        return cls.from_mesh(p, tris, tc)

    @property
    def num_vertices(self) -> int:
        return len(self.points)

    def edges(self) -> np.ndarray:
        e = np.sort(
            np.concatenate([self.triangles[:, [0, 1]], self.triangles[:, [1, 2]], self.triangles[:, [2, 0]]]), axis=1
        )
        return np.unique(e, axis=0)

    def springs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(pairs [S, 2], kind [S])`` with kind STRUCTURAL, SHEAR or BEND."""
        pairs, kinds = [], []
        if self.grid is not None:
            nx, ny = self.grid
            idx = np.arange(nx * ny).reshape(ny, nx)
            structural = np.concatenate(
                [
                    np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
                    np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1),
                ]
            )
            shear = np.concatenate(
                [
                    np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()], 1),
                    np.stack([idx[:-1, 1:].ravel(), idx[1:, :-1].ravel()], 1),
                ]
            )
            pairs += [structural, shear]
            kinds += [np.full(len(structural), STRUCTURAL), np.full(len(shear), SHEAR)]
        else:
            e = self.edges()
            pairs.append(e)
            kinds.append(np.full(len(e), STRUCTURAL))
        bend = self.bending_pairs()
        pairs.append(bend)
        kinds.append(np.full(len(bend), BEND))
        p = np.concatenate(pairs).astype(np.int64)
        return p, np.concatenate(kinds).astype(np.int32)

    def bending_pairs(self) -> np.ndarray:
        """For each interior edge, its two triangles' opposite vertices (every pair where
        more than two triangles share the edge)."""
        t = self.triangles
        half = []
        for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            e = np.sort(t[:, [a, b]], axis=1)
            half.append(np.concatenate([e, t[:, [c]]], 1))
        h = np.concatenate(half)
        order = np.lexsort((h[:, 1], h[:, 0]))
        h = h[order]
        key = h[:, 0] * (self.num_vertices + 1) + h[:, 1]
        starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
        ends = np.concatenate([starts[1:], [len(h)]])
        out = []
        multi = np.flatnonzero(ends - starts >= 2)
        for s in multi:  # edges with two (or, non-manifold, more) triangles
            opp = h[starts[s] : ends[s], 2]
            for i in range(len(opp)):
                for j in range(i + 1, len(opp)):
                    if opp[i] != opp[j]:
                        out.append((opp[i], opp[j]))
        return np.array(out, dtype=np.int64).reshape(-1, 2)


def make_cloth(
    mesh: ClothMesh,
    mass: float | None = None,
    density: float = 0.2,
    ks=(2000.0, 500.0, 50.0),
    kd=(0.05, 0.02, 0.005),
    pinned=None,
    radius: float = 0.005,
    integrator: str = "symplectic",
    cg_iterations: int = 20,
    device=None,
    requires_grad: bool = False,
):
    """A particle system for ``mesh`` plus its springs.

    Args:
        mass: total kg (default: ``density`` kg/m^2 times the area), spread by vertex area.
        ks, kd: ``(structural, shear, bend)`` stiffness N/m and damping N s/m, each >= 0.
        pinned: vertex indices (or a bool mask) held fixed (kinematic).
        radius: particle radius m (collision thickness).
        integrator: ``"symplectic"`` (explicit, substep within :func:`stability_limit`)
            or ``"implicit"`` (:class:`~warpanim.sim.particles.implicit.ImplicitEuler` on the
            springs with ``cg_iterations`` CG iterations: large steps for stiff cloth).
        requires_grad: state and spring parameters with gradients, for
            :meth:`~warpanim.sim.core.System.rollout` under a ``wp.Tape`` (symplectic only:
            the implicit solver has no differentiable form and a rollout refuses it).

    Returns ``(system, springs)``.
    """
    p, t = mesh.points, mesh.triangles
    area = 0.5 * np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1)
    total = check_scalar("mass", mass if mass is not None else density * area.sum(), positive=True)
    va = np.zeros(len(p))
    for c in range(3):
        np.add.at(va, t[:, c], area / 3)
    va = np.where(va > 0, va, va[va > 0].min() if (va > 0).any() else 1.0)  # isolated vertices get the smallest share
    m = total * va / va.sum()
    pin = np.zeros(len(p), dtype=bool)
    if pinned is not None:
        pa = np.asarray(pinned)
        if pa.dtype == bool:
            if pa.shape != (len(p),):
                raise ValidationError(f"pinned: mask of shape {pa.shape} for {len(p)} vertices")
            pin = pa.copy()
        else:
            pin[as_index_array("pinned", pa, (None,), len(p))] = True
    ks, kd = np.asarray(ks, dtype=np.float64), np.asarray(kd, dtype=np.float64)
    if ks.shape != (3,) or kd.shape != (3,):
        raise ValidationError("ks, kd: give (structural, shear, bend) values")
    for name, arr in (("ks", ks), ("kd", kd)):
        if np.any(~np.isfinite(arr)) or np.any(arr < 0):
            raise ValidationError(f"{name}: {arr.tolist()} must be finite and >= 0")
    if integrator not in ("symplectic", "implicit"):
        raise ValidationError(f"make_cloth: integrator must be 'symplectic' or 'implicit', got {integrator!r}")
    system = ParticleSystem(p, mass=m, radius=radius, pinned=pin, device=device, mesh=mesh, requires_grad=requires_grad)
    pairs, kind = mesh.springs()
    springs = system.add_force(SpringDampers(pairs, ks=ks[kind], kd=kd[kind], kind=kind))
    if integrator == "implicit":
        system.set_solver(ImplicitEuler(springs, iterations=cg_iterations))
    return system, springs


def stability_limit(system, springs) -> tuple[float, int]:
    """The largest stable explicit step (s) and the stiffest spring at the particle that limits it.

    One damped spring ``k, c`` on a mass ``m`` is stable under symplectic
    Euler while ``k h^2 + 2 c h <= 4 m`` (trace and determinant of the
    amplification matrix), i.e. ``h <= (sqrt(c^2 + 4 k m) - c) / k``, which is
    ``2 sqrt(m / k)`` without damping. A particle joined by several springs
    is bounded with Gershgorin's theorem: the stiffness row of particle i sums
    to at most ``2 sum_s k_s``, so ``k = 2 sum k_s`` and ``c = 2 sum c_s``
    there. Pinned (kinematic) particles do not limit the step.
    """
    inv = system.model.inv_mass.numpy().astype(np.float64)
    pairs = springs.pairs.numpy()
    k = springs.ks.numpy().astype(np.float64)
    c = springs.kd.numpy().astype(np.float64)
    n = system.count
    ksum = np.bincount(pairs[:, 0], k, n) + np.bincount(pairs[:, 1], k, n)
    csum = np.bincount(pairs[:, 0], c, n) + np.bincount(pairs[:, 1], c, n)
    kk, cc = 2 * ksum, 2 * csum
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        m = np.where(inv > 0, 1.0 / np.where(inv > 0, inv, 1.0), np.inf)
        h = np.where(
            kk > 0,
            (np.sqrt(cc * cc + 4 * kk * m) - cc) / np.where(kk > 0, kk, 1.0),
            np.where(cc > 0, 2 * m / np.where(cc > 0, cc, 1.0), np.inf),
        )
    h = np.where(np.isfinite(m), h, np.inf)
    i = int(np.argmin(h))
    at = np.flatnonzero((pairs[:, 0] == i) | (pairs[:, 1] == i))
    s = int(at[np.argmax(k[at])]) if len(at) else 0
    return float(h[i]), s


def stable_substeps(system, springs, frame_dt: float, safety: float = 0.8, budget: int | None = None) -> int:
    """Substeps per frame that keep each step within ``safety`` of :func:`stability_limit`.

    With ``budget``, more than ``budget`` substeps is a :class:`~warpanim.errors.ConfigError`
    naming the stiffest spring (a run that would crawl is stopped before it starts).
    """
    limit, s = stability_limit(system, springs)
    n = max(1, int(math.ceil(frame_dt / (safety * limit)))) if math.isfinite(limit) else 1
    if budget is not None and n > budget:
        from ...errors import ConfigError

        a, b = springs.pairs.numpy()[s]
        raise ConfigError(
            f"cloth: the explicit stability limit {limit:.3g} s (set by spring {s}, {a}-{b}, k_s {springs.ks.numpy()[s]:g} N/m) "
            f"asks for {n} substeps a frame, over the budget max_substeps={budget}; use softer springs, "
            "the implicit integrator, or --set max_substeps=N"
        )
    return n


def check_step(system, springs, dt: float) -> bool:
    """Warn (naming the stiffest spring) when ``dt`` exceeds the explicit limit; returns True if stable."""
    limit, s = stability_limit(system, springs)
    if dt > limit:
        a, b = springs.pairs.numpy()[s]
        warnings.warn(
            f"cloth: step {dt:.3g} s exceeds the explicit stability limit {limit:.3g} s set by spring {s} ({a}-{b}, k_s {springs.ks.numpy()[s]:g} N/m, k_d {springs.kd.numpy()[s]:g} N s/m); use more substeps",
            stacklevel=2,
        )
        return False
    return True


def cloth_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals ``[V, 3]`` of a cloth's current shape (host)."""
    p = np.asarray(points, dtype=np.float64)
    fn = np.cross(p[triangles[:, 1]] - p[triangles[:, 0]], p[triangles[:, 2]] - p[triangles[:, 0]])
    n = np.zeros_like(p)
    for c in range(3):
        np.add.at(n, triangles[:, c], fn)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(ln > 0, ln, 1.0)
