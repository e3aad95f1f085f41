"""Rigid bodies that push SPH fluid and are pushed back: moving Akinci 2012 boundaries.

:class:`RigidBoundary` samples boundary particles on each body's shape in its body
frame (``spacing`` apart, as the walls: half the fluid's spacing), appends them to the
fluid's static boundary, and keeps them on the bodies:

- :attr:`RigidBoundary.on_fluid` (a Force of the fluid's system) places them each step
  from the bodies' pose, ``x_k = X + R r_k``, moving at ``v_k = V + w x R r_k`` (the
  boundary velocity enters DFSPH's sources and the boundary friction), writing the
  fluid's public boundary (``fluid.boundary.x`` and ``.v``, then
  :meth:`~warpanim.sim.sph.boundary.SPHBoundary.refresh`): one-way coupling, the fluid
  is pushed;
- with ``two_way=True`` the fluid solver sums, at the end of its step, the reaction of
  its boundary pressure force on those particles (Akinci 2012 eq. 11,
  ``F_b = m_i psi_b (p_i / rho_i^2) grad W_ib``, DFSPH's applied ``k = p / rho^2`` of
  both solves, PCISPH's final ``p / rho0^2`` at its predicted positions) into each
  body's force and torque about its centre of mass, and
  :attr:`RigidBoundary.on_bodies` (a Force of the body system) applies it.

The particles sit ``inset`` inside the body's surface (default ``boundary_gap - d/2``,
d the fluid's spacing, twice the boundary's): the fluid rests ``boundary_gap`` from
Akinci particles, so its volume ends ``boundary_gap - d/2`` from them, as for the walls
of :func:`~warpanim.sim.sph.fluid.fluid_box_boundary`; inset so, the water meets the body's
own surface and a body displaces its own volume (not one grown by 0.6 d on every side).

Step the two with :func:`~warpanim.sim.rigid.forces.advance_together`, the fluid first.
The pair exchanges exactly opposite impulses, so fluid + bodies keep their momentum.
Boundary volumes ``psi_b = rho0 / sum W`` of the bodies' particles are recomputed each
step where they stand (SPlisHSPlasH does the same for its dynamic bodies): a body
against a wall or another body shares the boundary's volume with it; the static walls
keep theirs from the fluid's construction. Two-way coupling works under WCSPH, PCISPH
and DFSPH; under PCISPH the reaction is taken where its final pressure force was, at
the predicted positions, with its ``p / rho0^2``.
"""

from __future__ import annotations

import numpy as np
import trimesh
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.coupling import sph_rigid as K
from ...kernels.sim.rigid import shapes as S
from ...rotations import quat_to_matrix
from ...validate import as_float_array, check_scalar
from ..core import Force
from ..sph.fluid import boundary_gap, box_boundary, mesh_boundary
from ..sph.model import BLOCK

__all__ = ["RigidBoundary", "body_surface_samples"]

# Measured single-core cost (ns) on the 2-core build machine; only whether parallel.launch
# splits a launch depends on them.
COST_PLACE_NS = 10.0  # place_body_particles, per boundary particle
COST_REACTION_NS = 300.0 * BLOCK  # body_reaction_blocks, per block (about a boundary-grid query a particle)


def body_surface_samples(bodies, body: int, spacing: float, inset: float = 0.0) -> np.ndarray:
    """Boundary particle offsets (m, body frame) about ``spacing`` apart on body ``body``'s
    shape, shrunk by ``inset`` m (a mesh: its vertices moved ``inset`` along their normals)."""
    m = bodies.model
    code, size = int(m.shape_type_host[body]), m.shape_size_host[body].copy()
    if code in (S.BOX, S.SPHERE, S.CAPSULE, S.CYLINDER):
        dims = {S.BOX: size, S.SPHERE: size[:1], S.CAPSULE: size[:2], S.CYLINDER: size[:2]}[code]
        if np.any(dims <= inset + 0.25 * spacing):
            raise ValidationError(
                f"RigidBoundary: body {body}'s {S.NAMES[code]} {dims.tolist()} m is too small for the fluid's "
                f"spacing (its boundary particles sit {inset:.4g} m inside its surface)"
            )
        size = size - inset
    if code == S.BOX:
        return box_boundary(-size, size, spacing, open_top=False)
    if code == S.SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=float(size[0]))
    elif code in (S.CAPSULE, S.CYLINDER):
        r, hh = float(size[0]), float(size[1])
        mesh = (
            trimesh.creation.capsule(height=2 * hh, radius=r, count=[32, 32])
            if code == S.CAPSULE
            else trimesh.creation.cylinder(radius=r, height=2 * hh, sections=48)
        )
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))  # trimesh z -> body +y
    elif code == S.MESH:
        v, f = m.meshes[body]
        mesh = trimesh.Trimesh(np.asarray(v, float), np.asarray(f), process=False)
        mesh = trimesh.Trimesh(mesh.vertices - inset * mesh.vertex_normals, mesh.faces, process=False)
    else:
        raise ValidationError(f"RigidBoundary: body {body} has an unknown shape type {code}")
    return mesh_boundary(mesh.vertices, mesh.faces, spacing)


class _OnFluid(Force):
    graph_safe = False  # rebuilds the fluid's boundary grid

    def __init__(self, owner):
        self.owner = owner

    def kernels(self) -> list:
        return [K.place_body_particles]

    def apply(self, model, state) -> None:
        o = self.owner
        bnd, b = o.fluid.boundary, o.bodies.state
        parallel.launch(
            K.place_body_particles,
            o.count,
            [o.owner, o.r_body, b.body_x, b.body_q, b.body_v, b.body_w, o.first, bnd.x, bnd.v],
            model.device,
            cost_ns=COST_PLACE_NS,
        )
        bnd.refresh(o.first, o.count)  # the grid, and the bodies' volumes where they stand now


class _OnBodies(Force):
    def __init__(self, owner):
        self.owner = owner

    def kernels(self) -> list:
        return [K.add_body_wrench]

    def apply(self, model, state) -> None:
        o = self.owner
        wp.launch(
            K.add_body_wrench,
            model.body_count,
            inputs=[o.force, o.torque, state.body_f, state.body_t],
            device=model.device,
        )


class RigidBoundary:
    """Bodies of a :class:`~warpanim.sim.rigid.bodies.RigidBodySystem` as moving boundaries of an SPH fluid.

    Args:
        bodies: the rigid-body system.
        spacing: boundary particle spacing (m), half the fluid's (as the walls).
        body_ids: the bodies that touch the fluid (default all).
        static: the fluid's other boundary particles (walls), ``[N, 3]`` m, or None.
        two_way: the fluid's pressure pushes the bodies back.
        inset: how far inside each body's surface its particles sit (m; default
            ``boundary_gap(2 spacing, 4 spacing, kernel) - spacing``, see the module docstring).
        kernel: the fluid's kernel name (for the default inset).

    Build the fluid with ``boundary=rb.boundary``, then :meth:`attach`.
    """

    def __init__(
        self, bodies, spacing: float, body_ids=None, static=None, two_way: bool = True, inset=None, kernel="cubic"
    ):
        self.bodies = bodies
        self.spacing = check_scalar("spacing", spacing, positive=True)
        n = bodies.model.body_count
        ids = list(range(n)) if body_ids is None else [int(i) for i in np.atleast_1d(body_ids)]
        if not ids or min(ids) < 0 or max(ids) >= n or len(set(ids)) != len(ids):
            raise ValidationError(f"RigidBoundary: body_ids {ids} must be distinct bodies in 0..{n - 1}")
        self.body_ids, self.two_way = ids, bool(two_way)
        self.static = np.zeros((0, 3)) if static is None else as_float_array("static", static, (None, 3))
        d = 2.0 * self.spacing  # the fluid's spacing
        self.inset = (
            boundary_gap(d, 2 * d, kernel) - 0.5 * d
            if inset is None
            else check_scalar("inset", inset, nonnegative=True)
        )
        samples = [body_surface_samples(bodies, i, self.spacing, self.inset) for i in ids]
        self.r_body_host = np.concatenate(samples)
        self.owner_host = np.concatenate([np.full(len(s), i, np.int32) for i, s in zip(ids, samples)])
        self.first, self.count = len(self.static), len(self.r_body_host)
        dev = bodies.device
        self.owner = wp.array(self.owner_host, dtype=wp.int32, device=dev)
        self.r_body = wp.array(self.r_body_host.astype(np.float32), dtype=wp.vec3, device=dev)
        self.force = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.torque = wp.zeros(n, dtype=wp.vec3, device=dev)
        self.fluid = None
        self._part_f = self._part_t = None  # the reaction's per-block partial sums
        self.on_fluid, self.on_bodies = _OnFluid(self), _OnBodies(self)

    @property
    def boundary(self) -> np.ndarray:
        """The static boundary then every body's particles at the bodies' current pose (m)."""
        st = self.bodies.state
        x, q = st.body_x.numpy().astype(float), st.body_q.numpy().astype(float)
        R = quat_to_matrix(q[self.owner_host])
        return np.vstack([self.static, x[self.owner_host] + np.einsum("nij,nj->ni", R, self.r_body_host)])

    def attach(self, fluid_system, fluid) -> None:
        """Couple: :attr:`on_fluid` joins ``fluid_system``'s forces, and (two-way) the fluid
        reports its boundary reaction, which :attr:`on_bodies` (added to the body system)
        applies. ``fluid`` must have been built with ``boundary=self.boundary``."""
        from ..sph.dfsph import DFSPH

        if fluid.boundary is None or fluid.boundary.count != self.first + self.count:
            raise ValidationError("RigidBoundary.attach: build the fluid with boundary=rigid_boundary.boundary")
        if fluid_system.device != self.bodies.device:
            raise ValidationError(f"RigidBoundary: fluid on {fluid_system.device}, bodies on {self.bodies.device}")
        self.fluid = fluid
        fluid.boundary.moving = True  # every particle queries the boundary grid each step
        fluid_system.add_force(self.on_fluid)
        if self.two_way:
            fluid.reactions.append(self._react)
            self.bodies.add_force(self.on_bodies)
        self._dfsph = isinstance(fluid, DFSPH)

    def _react(self, model, state, k1, k2, w2: float, x) -> None:
        """The fluid's boundary reaction of this step on the bodies (the solver calls it
        before integrating), the fluid at ``x`` (where its boundary force was evaluated)."""
        fl, dev, n = self.fluid, model.device, model.count
        bnd = fl.boundary
        args = [bnd.grid.id, bnd.x, bnd.psi, self.first, self.owner, self.bodies.state.body_x, x, model.mass,
                state.alive, k1, k2, w2, fl.h, fl.kind]  # fmt: skip
        if wp.get_device(dev).is_cpu:
            # per-block partial sums (fixed blocks of fluid particles, each its own row), then the
            # rows in order: bit-identical for any number of host threads (a shared atomic is not)
            blocks = (n + BLOCK - 1) // BLOCK
            if self._part_f is None or self._part_f.shape[0] != blocks:
                nb = self.force.shape[0]
                self._part_f = wp.zeros((blocks, nb), dtype=wp.vec3, device=dev)
                self._part_t = wp.zeros((blocks, nb), dtype=wp.vec3, device=dev)
            parallel.launch(
                K.body_reaction_blocks,
                blocks,
                [BLOCK, *args, self._part_f, self._part_t],
                dev,
                cost_ns=fl.live_fraction * COST_REACTION_NS,
            )
        else:
            if self._part_f is None or self._part_f.shape[0] != 1:
                nb = self.force.shape[0]
                self._part_f = wp.zeros((1, nb), dtype=wp.vec3, device=dev)
                self._part_t = wp.zeros((1, nb), dtype=wp.vec3, device=dev)
            self._part_f.zero_()
            self._part_t.zero_()
            wp.launch(K.body_reaction, n, inputs=[*args, self._part_f, self._part_t], device=dev)
        wp.launch(
            K.sum_body_blocks,
            self.force.shape[0],
            inputs=[self._part_f, self._part_t, self.force, self.torque],
            device=dev,
        )

    def wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """The fluid's last force (N) and torque (N m, about each centre of mass) on every body."""
        return self.force.numpy().astype(float), self.torque.numpy().astype(float)
