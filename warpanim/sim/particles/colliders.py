"""Colliders for cloth, hair and particles: spheres, capsules, static triangle meshes,
and opt-in self-collision (CSE169 review, "Collisions").

Each resolves penetration with position correction and an impulse
(restitution, Coulomb friction) on the velocity relative to the collider,
like :mod:`warpanim.sim.particles.constraints`. Moving spheres and capsules take a pose
and a velocity each frame (:meth:`Sphere.move`) and move on through the
frame's substeps (a device clock counts the steps), so fast colliders don't
lag behind the particles. A moving collider's pose, velocity and clock are
fields of the system's state, so they rewind with it.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.particles import colliders as K
from ...validate import as_float_array, as_index_array, check_scalar, check_vec3
from ..core import Force
from .constraints import ContactConstraint

# Measured single-core cost per particle (ns) on the 2-core build machine; it only
# decides whether warpanim.parallel.launch splits a launch over CPU threads.
COST_SPHERE_NS = 2.8
COST_CAPSULE_NS = 10.8
COST_MESH_NS = 10.0  # wp.Mesh closest-point query, most particles out of reach (1M)
COST_REPULSION_NS = 100.0  # HashGrid query; grows with the neighbours in reach


def _register_pose(state, stem: str, points, n: int, device) -> tuple[str, str, str]:
    """Register a moving collider's points, velocities and clock (the step of its last
    :meth:`move`) in ``state``; returns the three field names."""
    name = state.unique_name(stem)
    state.add(name + "pose", wp.array(points, dtype=wp.vec3, device=device))
    state.add(name + "velocity", wp.zeros(n, dtype=wp.vec3, device=device))
    state.add(name + "clock", wp.zeros(1, dtype=wp.int32, device=device))
    return name + "pose", name + "velocity", name + "clock"


def _move(state, fields, points, velocities) -> None:
    pose, vel, clock = (getattr(state, n) for n in fields)
    pose.assign(np.asarray(points, dtype=np.float32))
    vel.assign(np.asarray(velocities, dtype=np.float32))
    wp.copy(clock, state.status, count=1)


class Sphere(ContactConstraint):
    """A sphere of ``radius`` m at ``center``; call :meth:`move` to animate it."""

    kernel = K.sphere_contact

    def __init__(self, center, radius: float, **contact):
        contact.setdefault("restitution", 0.0)
        super().__init__(**contact)
        self._center = check_vec3("center", center)
        self.radius = check_scalar("radius", radius, positive=True)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        self._fields = _register_pose(state, "sphere", [self._center], 1, model.device)
        self._state = state

    @property
    def center(self) -> wp.array:
        return getattr(self._state, self._fields[0])

    def move(self, center, velocity=(0.0, 0.0, 0.0)) -> None:
        """Put the sphere at ``center`` now, moving at ``velocity`` (m/s) through the next steps."""
        _move(self._state, self._fields, [check_vec3("center", center)], [check_vec3("velocity", velocity)])

    def apply(self, model, state, dt: float) -> None:
        c, vel, clock = (getattr(state, n) for n in self._fields)
        parallel.launch(
            self.kernel,
            model.count,
            [
                state.x,
                state.v,
                model.radius,
                state.alive,
                model.inv_mass,
                c,
                vel,
                self.radius,
                *self._params()[:3],
                dt,
                state.status,
                clock,
            ],
            device=model.device,
            cost_ns=COST_SPHERE_NS,
        )


class Capsule(ContactConstraint):
    """A capsule: segment ``a``-``b`` swept by ``radius`` m; :meth:`move` animates it."""

    kernel = K.capsule_contact

    def __init__(self, a, b, radius: float, **contact):
        contact.setdefault("restitution", 0.0)
        super().__init__(**contact)
        self._ends = [check_vec3("a", a), check_vec3("b", b)]
        self.radius = check_scalar("radius", radius, positive=True)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        self._fields = _register_pose(state, "capsule", self._ends, 2, model.device)
        self._state = state

    @property
    def ends(self) -> wp.array:
        return getattr(self._state, self._fields[0])

    def move(self, a, b, velocity=(0.0, 0.0, 0.0), velocity_b=None) -> None:
        """Put the capsule's segment at ``a``-``b`` now; its ends move at ``velocity``
        (and ``velocity_b`` for ``b``, default the same) through the next steps."""
        va = check_vec3("velocity", velocity)
        vb = va if velocity_b is None else check_vec3("velocity_b", velocity_b)
        _move(self._state, self._fields, [check_vec3("a", a), check_vec3("b", b)], [va, vb])

    def apply(self, model, state, dt: float) -> None:
        ends, vel, clock = (getattr(state, n) for n in self._fields)
        parallel.launch(
            self.kernel,
            model.count,
            [
                state.x,
                state.v,
                model.radius,
                state.alive,
                model.inv_mass,
                ends,
                vel,
                self.radius,
                *self._params()[:3],
                dt,
                state.status,
                clock,
            ],
            device=model.device,
            cost_ns=COST_CAPSULE_NS,
        )


class MeshCollider(ContactConstraint):
    """A static triangle mesh (``wp.Mesh`` closest-point queries) with a ``thickness`` (m);
    particles are kept that far from either side."""

    kernel = K.mesh_contact

    def __init__(self, points, triangles, thickness: float = 0.01, **contact):
        contact.setdefault("restitution", 0.0)
        super().__init__(**contact)
        self._points = as_float_array("points", points, (None, 3))
        self._tris = as_index_array("triangles", triangles, (None, 3), len(self._points))
        self.thickness = check_scalar("thickness", thickness, nonnegative=True)

    def bind(self, model, state) -> None:
        super().bind(model, state)
        dev = model.device
        self.mesh = wp.Mesh(
            points=wp.array(self._points, dtype=wp.vec3, device=dev),
            indices=wp.array(self._tris.reshape(-1), dtype=wp.int32, device=dev),
        )

    def apply(self, model, state, dt: float) -> None:
        parallel.launch(
            self.kernel,
            model.count,
            [
                state.x,
                state.v,
                model.radius,
                state.alive,
                model.inv_mass,
                self.mesh.id,
                self.thickness,
                *self._params()[:3],
                dt,
            ],
            device=model.device,
            cost_ns=COST_MESH_NS,
        )


class SelfCollision(Force):
    """Opt-in particle-particle repulsion within ``thickness`` m, found with ``wp.HashGrid``.

    A penalty ``k (h - d)`` plus damping of approach. Keep ``thickness`` below
    the rest spring length so neighbours along the cloth don't repel. The grid
    is rebuilt every step; that rebuild is not captured in graphs, so a system
    with self-collision steps without graph replay.
    """

    graph_safe = False

    def __init__(self, thickness: float, stiffness: float = 1000.0, damping: float = 1.0):
        self.thickness = check_scalar("thickness", thickness, positive=True)
        self.stiffness = check_scalar("stiffness", stiffness, nonnegative=True)
        self.damping = check_scalar("damping", damping, nonnegative=True)
        self.kernel = K.self_repulsion

    def bind(self, model, state) -> None:
        super().bind(model, state)
        dim = max(8, int(round(model.count ** (1 / 3) * 2)))
        self.grid = wp.HashGrid(dim, dim, dim, device=model.device)

    def apply(self, model, state) -> None:
        self.grid.build(state.x, self.thickness)
        parallel.launch(
            self.kernel,
            model.count,
            [self.grid.id, state.x, state.v, self.thickness, self.stiffness, self.damping, state.f],
            device=model.device,
            cost_ns=COST_REPULSION_NS,
        )


class PinTargets:
    """Pinned (kinematic) particles that follow moving targets (a flagpole, a joint).

    The particles must be pinned in the system (``inv_mass = 0``). Before each
    frame, :meth:`set` puts them on this frame's targets with the velocity that
    carries them to the next frame's targets, so they track exactly at frame
    boundaries and the springs see the motion's velocity.
    """

    def __init__(self, system, indices):
        idx = as_index_array("pin indices", indices, (None,), system.count)
        inv = system.model.inv_mass.numpy()[idx]
        if np.any(inv != 0):
            raise ValidationError(
                f"pin indices: particle {int(idx[np.flatnonzero(inv != 0)[0]])} is not pinned in the system"
            )
        self.system = system
        self.indices = idx
        dev = system.device
        self._idx = wp.array(idx, dtype=wp.int32, device=dev)
        self._now = wp.zeros(len(idx), dtype=wp.vec3, device=dev)
        self._next = wp.zeros(len(idx), dtype=wp.vec3, device=dev)

    def set(self, now, next_, frame_dt: float) -> None:
        now = as_float_array("targets", now, (len(self.indices), 3))
        nxt = as_float_array("next targets", next_, (len(self.indices), 3))
        frame_dt = check_scalar("frame_dt", frame_dt, positive=True)
        self._now.assign(now.astype(np.float32))
        self._next.assign(nxt.astype(np.float32))
        s = self.system
        wp.launch(
            K.set_pins,
            len(self.indices),
            inputs=[self._idx, self._now, self._next, 1.0 / frame_dt],
            outputs=[s.state.x, s.state.v],
            device=s.device,
        )
