"""Particles against rigid bodies: one-way body colliders and pins that follow a body."""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.coupling import body_colliders as KR
from ...validate import as_float_array, as_index_array, check_scalar
from ..particles.colliders import PinTargets
from ..particles.constraints import ContactConstraint
from ..rigid.bodies import quat_to_matrix

# measured cost per particle on one core of the build machine (ns): only whether
# warpanim.parallel.launch splits a launch depends on them, never the results
COST_GRID_NS = 150.0
COST_BRUTE_NS = 4.0  # per listed body


class BodyCollider(ContactConstraint):
    """Rigid bodies as moving colliders for the particles of this system (cloth, hair,
    particles): each particle stays ``radius + thickness`` outside every selected body's
    shape (sphere, box, capsule, cylinder, mesh), its velocity resolved relative to the
    body's surface velocity ``v + w x r`` (restitution, Coulomb friction).

    Coupling goes through the body system's named state fields (``body_x, body_q,
    body_v, body_w``), read every substep, so the collider follows the bodies wherever
    they move; step the two systems with
    :func:`~warpanim.sim.coupling.body_springs.advance_together`. One-way: the bodies feel no
    reaction (use :class:`~warpanim.sim.coupling.body_springs.BodyParticleSprings` for two-way ties).

    ``broad="grid"`` (default) finds each particle's bodies through a ``wp.HashGrid`` over
    the body centres, rebuilt every substep, instead of testing every particle against
    every listed body (``"brute"``); both take the bodies in list order, so they give the
    same bits. A body listed twice is taken once by the grid.
    """

    def __init__(self, bodies, indices=None, thickness: float = 0.0, broad: str = "grid", **contact):
        if broad not in ("grid", "brute"):
            raise ValidationError(f"BodyCollider: broad must be 'grid' or 'brute', got {broad!r}")
        self.broad = broad
        contact.setdefault("restitution", 0.0)
        super().__init__(**contact)
        self.kernel = KR.particle_body_contact
        self.bodies = bodies
        n = bodies.model.body_count
        self.indices = np.arange(n) if indices is None else as_index_array("body indices", indices, (None,), n)
        self.thickness = check_scalar("thickness", thickness, nonnegative=True)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        if self.bodies.device != model.device:
            raise ValidationError(f"BodyCollider: bodies on {self.bodies.device}, particles on {model.device}")
        self._ids = wp.array(self.indices.astype(np.int32), dtype=wp.int32, device=model.device)
        n = self.bodies.model.body_count
        rank = np.full(n, -1, dtype=np.int32)
        rank[self.indices] = np.arange(len(self.indices), dtype=np.int32)
        self._rank = wp.array(rank, dtype=wp.int32, device=model.device)
        r = self.bodies.model.shape_radius.numpy()
        self._max_r = float(r[self.indices].max()) if len(self.indices) else 0.0
        pr = float(model.radius.numpy().max()) if model.count else 0.0
        self._cell = max(self._max_r + pr + self.thickness, 1e-3)
        dim = int(np.clip(round(np.cbrt(max(n, 1)) * 2), 8, 128))
        self._grid = wp.HashGrid(dim, dim, dim, device=model.device)

    def apply(self, model, state, dt: float) -> None:
        bm, bs = self.bodies.model, self.bodies.state
        shapes = [bm.shape_type, bm.shape_size, bm.shape_mesh, bm.shape_radius, bs.body_x, bs.body_q, bs.body_v,
                  bs.body_w, self.thickness, *self._params()[:3], dt]  # fmt: skip
        particles = [state.x, state.v, model.radius, state.alive, model.inv_mass]
        if self.broad == "grid":
            self._grid.build(bs.body_x, self._cell)
            parallel.launch(
                KR.particle_body_contact_grid, model.count,
                [*particles, self._grid.id, self._rank, self._max_r, *shapes], device=model.device,
                cost_ns=COST_GRID_NS,
            )  # fmt: skip
        else:
            parallel.launch(
                self.kernel, model.count, [*particles, self._ids, *shapes], device=model.device,
                cost_ns=COST_BRUTE_NS * len(self.indices),
            )  # fmt: skip


class BodyPinTargets:
    """Pinned particles carried by points fixed on a rigid body (a flag on a pole body).

    Before each frame :meth:`set` puts particle ``indices[k]`` on the body point
    ``x_b + R_b points[k]`` and gives it the point's velocity ``v_b + w_b x r`` for the
    frame, so the pinned edge moves with the body through the substeps (the particles
    must be pinned in their system, as for :class:`PinTargets`).
    """

    def __init__(self, system, indices, bodies, body: int, points):
        self.pins = PinTargets(system, indices)
        self.bodies = bodies
        self.body = int(as_index_array("body", [body], (1,), bodies.model.body_count)[0])
        self.points = as_float_array("points", points, (len(self.pins.indices), 3))

    def targets(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions and velocities of the body points now."""
        s = self.bodies.state
        x = s.body_x.numpy()[self.body].astype(np.float64)
        R = quat_to_matrix(s.body_q.numpy()[self.body])
        r = self.points @ R.T
        v = s.body_v.numpy()[self.body].astype(np.float64) + np.cross(s.body_w.numpy()[self.body], r)
        return x + r, v

    def set(self, frame_dt: float) -> None:
        """Pin the particles to the body points for the next frame of ``frame_dt`` s."""
        p, v = self.targets()
        self.pins.set(p, p + v * frame_dt, frame_dt)
