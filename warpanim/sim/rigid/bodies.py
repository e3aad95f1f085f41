"""Rigid bodies on the simulation core: :class:`RigidBodyModel` (mass, inertia, shapes),
:class:`RigidBodyState` (``body_x, body_q, body_P, body_L, body_v, body_w, body_f,
body_t``), :class:`RigidBodySolver` with its :class:`VelocityStage` slots, the
:class:`RigidBodyBuilder` and :class:`RigidBodySystem`.

The step is the course's (CSE169 review, "Rigid body dynamics")::

    begin_step: f = m g (a leading BodyGravity fused) or 0, tau = 0
    forces:     atomic adds into body_f, body_t (tau about the centre of mass)
    step:       P += f dt, L += tau dt;  v = P/m,  w = I^-1 L with I = R I0 R^T
                each velocity stage (contacts, joints) corrects v, w
                P = m v, L = I w;  x += v dt;  q advanced by w dt

**Orientation is a unit quaternion**, renormalised each step: four numbers
instead of nine, and normalising a quaternion keeps it an exact rotation,
while a re-orthonormalised matrix (Gram-Schmidt) skews towards whichever axis
is kept first; quaternions also compose and interpolate (USD's ``orient``) directly.

Two orientation updates (``RigidBodySolver(variant=...)``):

- ``"explicit"``: the course's, ``q' = exp(w dt / 2) q`` with ``w = I^-1 L`` from
  the step's start. World ``L`` is conserved exactly without torque (it is only
  changed by ``tau dt``), but the energy ``1/2 L.w`` is not: it grows
  monotonically, first order in dt. For the Dzhanibekov body (I = 1, 2, 3;
  w0 = (0.01, 1, 0.01)) the relative drift is +5.8e-2 dt per second
  (+1.1e-3 after 20 s at dt = 1 ms); for w0 = (1, 2, 3) about +2.5 dt per second
  and accelerating (+4.8e-2 after 20 s at 1 ms, +1.2 at 10 ms).
- ``"split"`` (default): the free-body flow split into exact rotations about the
  three principal axes, Strang-composed (McLachlan 1993; a symplectic Lie-group
  update) and composed in float64 inside the step. World ``L`` is conserved
  exactly; the energy error is bounded, O(dt^2), and oscillates without drift:
  below 4e-6 relative over 20 s for dt from 1 to 10 ms on both bodies above
  (float32 round-off dominates the O(dt^2) term there). It reproduces the
  intermediate-axis flip times (10.92 s to the first, 19.55 s between) within
  0.3% at dt = 5 and 10 ms; the explicit variant's drift moves the body off the
  separatrix (its energy is only 5e-5 relative from it) and so it cannot.

The measured drifts are asserted in ``tests/sim/rigid/test_rigid_integration.py``.
Why a Lie-group update rather than an implicit gyroscopic step (Catto 2015): that
step belongs to integrators whose state is ``w``; here the state is ``L`` (the
course's), and the gyroscopic term ``w x I w`` is already carried by
``w = (R I0 R^T)^-1 L`` changing with ``R``. Adding the step on top counts it twice
(tried: energy then grows, +2e-2 in 20 s at 1 ms on the Dzhanibekov body).

After the stages the momenta take the stages' velocity change,
``P += m (v - v_pre)``, ``L += I (w - w_pre)`` (equal to ``P = m v, L = I w``),
so where no stage acted ``L`` never passes through ``I^-1`` and back in float32:
torque-free ``L`` is conserved bit for bit. Static bodies (``static=True``:
``inv_mass = 0``, zero inverse inertia) never move and keep zero velocity.
"""

from __future__ import annotations

import abc

import numpy as np
import warp as wp

from ... import parallel
from ...device import resolve_device
from ...errors import ValidationError
from ...kernels.sim.rigid import bodies as K
from ...kernels.sim.rigid import shapes as S
from ...rotations import matrix_to_quat, quat_multiply, quat_to_matrix  # noqa: F401  (public here too)
from ...validate import as_float_array, check_scalar
from ..core import Component, Model, Solver, State, System, host_copy
from . import mass as M

__all__ = [
    "RigidBodyBuilder",
    "RigidBodyModel",
    "RigidBodySolver",
    "RigidBodyState",
    "RigidBodySystem",
    "VelocityStage",
    "inv_mass_matrix",
    "point_acceleration",
    "point_velocity",
]

SHAPES = {"sphere": S.SPHERE, "box": S.BOX, "capsule": S.CAPSULE, "cylinder": S.CYLINDER, "mesh": S.MESH}
VARIANTS = {"explicit": K.EXPLICIT, "split": K.SPLIT}


# -- host math (float64, for tests and host tools) ------------------------------
# quaternion <-> matrix and the Hamilton product live in warpanim.rotations (shared with the
# walker and the UsdSkel reader); they stay importable from here.
def point_velocity(v, w, r) -> np.ndarray:
    """Velocity of the point at world offset ``r`` (m) from the centre of mass:
    ``v + w x r`` (m/s); broadcasts over leading axes."""
    return np.asarray(v, float) + np.cross(w, r)


def point_acceleration(a, w, wdot, r) -> np.ndarray:
    """Acceleration of the point at world offset ``r``: ``a + wdot x r + w x (w x r)`` (m/s^2)."""
    w = np.asarray(w, float)
    return np.asarray(a, float) + np.cross(wdot, r) + np.cross(w, np.cross(w, r))


def _skew(r) -> np.ndarray:
    r = np.asarray(r, float)
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def inv_mass_matrix(inv_mass1, inv_inertia1, r1, inv_mass2=0.0, inv_inertia2=None, r2=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The course's ``K(r1, r2) = (1/m1 + 1/m2) 1 - [r1]x I1^-1 [r1]x - [r2]x I2^-1 [r2]x``
    (world inverse inertias, world offsets); an impulse ``j`` at the contact changes the
    two points' relative velocity by ``K j``. Body 2 defaults to the static world."""
    K1 = inv_mass1 * np.eye(3) - _skew(r1) @ np.asarray(inv_inertia1, float) @ _skew(r1)
    if inv_inertia2 is None:
        return K1 + inv_mass2 * np.eye(3)
    return K1 + inv_mass2 * np.eye(3) - _skew(r2) @ np.asarray(inv_inertia2, float) @ _skew(r2)


# measured cost per body on one core of the build machine (ns): only whether
# warpanim.parallel.launch splits a launch depends on them, never the results
COST_CLEAR_NS = 4.0
COST_VELOCITIES_NS = 20.0
COST_ADVANCE_NS = 45.0
COST_STEP_NS = 55.0


# -- model, state, stages, solver -----------------------------------------------
class RigidBodyModel(Model):
    """Static per-body data.

    Warp arrays of length ``body_count``: ``body_mass`` (kg), ``body_inv_mass`` (0 for
    static bodies), ``body_inertia`` / ``body_inv_inertia`` (mat33, body frame = centre
    of mass with principal axes, so diagonal; inverse zero for static bodies),
    ``shape_type`` (see :mod:`warpanim.kernels.sim.rigid.shapes`), ``shape_size`` (vec3),
    ``shape_mesh`` (uint64 ``wp.Mesh`` id, body-frame vertices), ``shape_radius``
    (bounding-sphere radius about the centre of mass, m), ``body_restitution``,
    ``body_friction``. Host copies: ``mass_host``, ``inertia_host`` (diagonals, [N,3]),
    ``shape_type_host``, ``shape_size_host``, ``static_host``, ``names``, and
    ``meshes`` (``{body: (vertices, faces)}`` in the body frame).
    """

    kind = "bodies"

    def shared_components(self) -> dict:
        """Gravity and drag written for particles (:class:`~warpanim.sim.particles.forces.Gravity`,
        ``Drag``) run as :class:`~warpanim.sim.rigid.forces.BodyGravity` / ``BodyDrag`` of the
        same parameters (drag's default area: each body's bounding sphere, exact for spheres)."""
        from .forces import BodyDrag, BodyGravity

        return {"gravity": BodyGravity, "drag": BodyDrag}

    def __init__(self, rows: list[dict], device):
        self.device = device
        n = self.body_count = self.count = len(rows)
        if n == 0:
            raise ValidationError("RigidBodyModel: no bodies")
        static = np.array([r["static"] for r in rows])
        m = np.array([r["mass"] for r in rows])
        I = np.array([r["moments"] for r in rows])
        inv_m = np.where(static, 0.0, 1.0 / m)
        inv_I = np.where(static[:, None], 0.0, 1.0 / I)
        self.mass_host, self.inertia_host, self.static_host = m, I, static
        self.names = [r["name"] for r in rows]
        self.shape_type_host = np.array([r["shape"] for r in rows], dtype=np.int32)
        self.shape_size_host = np.array([r["size"] for r in rows], dtype=np.float64)
        self.meshes = {i: r["mesh"] for i, r in enumerate(rows) if r["mesh"] is not None}
        self._wp_meshes = {
            i: wp.Mesh(
                points=wp.array(vf[0], dtype=wp.vec3, device=device),
                indices=wp.array(vf[1].reshape(-1), dtype=wp.int32, device=device),
            )
            for i, vf in self.meshes.items()
        }
        mesh_ids = np.zeros(n, dtype=np.uint64)
        for i, mesh in self._wp_meshes.items():
            mesh_ids[i] = mesh.id
        f32 = np.float32
        self.body_mass = wp.array(m.astype(f32), dtype=float, device=device)
        self.body_inv_mass = wp.array(inv_m.astype(f32), dtype=float, device=device)
        self.body_inertia = wp.array(np.stack([np.diag(d) for d in I]).astype(f32), dtype=wp.mat33, device=device)
        self.body_inv_inertia = wp.array(
            np.stack([np.diag(d) for d in inv_I]).astype(f32), dtype=wp.mat33, device=device
        )
        self.shape_type = wp.array(self.shape_type_host, dtype=wp.int32, device=device)
        self.shape_size = wp.array(self.shape_size_host.astype(f32), dtype=wp.vec3, device=device)
        self.shape_mesh = wp.array(mesh_ids, dtype=wp.uint64, device=device)
        self.shape_radius = wp.array(np.array([r["radius"] for r in rows], dtype=f32), dtype=float, device=device)
        self.body_restitution = wp.array(
            np.array([r["restitution"] for r in rows], dtype=f32), dtype=float, device=device
        )
        self.body_friction = wp.array(np.array([r["friction"] for r in rows], dtype=f32), dtype=float, device=device)

    def describe(self, state, index: int) -> str:
        x, v, w = (getattr(state, k).numpy()[index].tolist() for k in ("body_x", "body_v", "body_w"))
        return f"body {index} ({self.names[index]}) has x={x} v={v} w={w}"


class RigidBodyState(State):
    """Changing per-body data (world frame): ``body_x`` centre of mass (m), ``body_q``
    body->world quaternion (xyzw), ``body_P`` (kg m/s), ``body_L`` about the centre of
    mass (kg m^2/s), ``body_v`` (m/s), ``body_w`` (rad/s), ``body_f`` (N), ``body_t``
    (N m about the centre of mass), ``body_awake`` (1, or 0 while the body sleeps: see
    ``ContactSolver(sleep=...)``); plus the core's status, time and host dict."""

    def __init__(self, x, q, P, L, v, w, device):
        super().__init__(device)
        n = len(x)
        self.add("body_x", wp.array(x, dtype=wp.vec3, device=device))
        self.add("body_q", wp.array(q, dtype=wp.quat, device=device))
        self.add("body_P", wp.array(P, dtype=wp.vec3, device=device))
        self.add("body_L", wp.array(L, dtype=wp.vec3, device=device))
        self.add("body_v", wp.array(v, dtype=wp.vec3, device=device))
        self.add("body_w", wp.array(w, dtype=wp.vec3, device=device))
        self.add("body_f", wp.zeros(n, dtype=wp.vec3, device=device))
        self.add("body_t", wp.zeros(n, dtype=wp.vec3, device=device))
        self.add("body_awake", wp.ones(n, dtype=wp.int32, device=device))


class VelocityStage(Component, abc.ABC):
    """A velocity correction run inside :meth:`RigidBodySolver.step` between
    ``v, w = P/m, I^-1 L`` and the pose update (contacts, joints).

    ``bind(model, state)`` registers the stage's own arrays with ``state.add``;
    ``solve(model, state, dt)`` reads and writes only ``body_v`` / ``body_w`` (and its
    own arrays); ``kernels()`` lists what it launches; ``graph_safe = False`` turns off
    graph capture; ``before_frame`` does host work outside captured graphs.
    """

    acts_on = ("bodies",)

    @abc.abstractmethod
    def solve(self, model: RigidBodyModel, state: RigidBodyState, dt: float) -> None:
        """Correct ``state.body_v`` / ``state.body_w`` in place."""


class RigidBodySolver(Solver):
    """The course's rigid-body step with velocity stages (see the module docstring).

    Args:
        variant: ``"split"`` (default; exact L, bounded energy) or ``"explicit"``
            (the course's rotation by ``w dt``; exact L, first-order energy drift).
        stages: :class:`VelocityStage` objects run in order each step.
    """

    def __init__(self, variant: str = "split", stages=()):
        if variant not in VARIANTS:
            raise ValidationError(f"RigidBodySolver: unknown variant {variant!r}; choose one of {sorted(VARIANTS)}")
        self.variant = variant
        self._variant = int(VARIANTS[variant])
        self.stages: list[VelocityStage] = []
        self._bound = None
        for s in stages:
            self.add_stage(s)
        self.g = wp.vec3(0.0)

    def add_stage(self, stage: VelocityStage) -> VelocityStage:
        """Append a stage (bound at once when the solver is bound); returns it. A system
        that has captured graphs must recompose (``RigidBodySystem.add_stage`` does)."""
        if not isinstance(stage, VelocityStage):
            raise ValidationError(f"add_stage: {type(stage).__name__} is not a VelocityStage")
        self.stages.append(stage)
        if self._bound is not None:
            stage.bind(*self._bound)
        return stage

    def bind(self, model, state) -> None:
        super().bind(model, state)
        if not isinstance(model, RigidBodyModel):
            raise ValidationError(f"RigidBodySolver: needs a RigidBodyModel, got {type(model).__name__}")
        self._bound = (model, state)
        # scratch (overwritten every step, so not state): velocities before the stages
        self._v_pre = wp.zeros(model.body_count, dtype=wp.vec3, device=model.device)
        self._w_pre = wp.zeros(model.body_count, dtype=wp.vec3, device=model.device)
        for s in self.stages:
            s.bind(model, state)
        self.configure(model, None, [])

    @property
    def graph_safe(self) -> bool:
        return all(s.graph_safe for s in self.stages)

    def configure(self, model, fused_force, fused_constraints) -> None:
        super().configure(model, fused_force, fused_constraints)
        self.g = wp.vec3(0.0) if fused_force is None else wp.vec3(*fused_force.fused_value())

    def accepts_fused_clear(self, force) -> bool:
        return bool(getattr(force, "acts_on_bodies", False))

    def before_frame(self, model, state, dt) -> None:
        for s in self.stages:
            s.before_frame(model, state, dt)

    def begin_step(self, model, state) -> None:
        parallel.launch(
            K.body_clear,
            model.body_count,
            [state.body_f, state.body_t, state.status, model.body_mass, model.body_inv_mass, self.g],
            device=model.device,
            cost_ns=COST_CLEAR_NS,
        )

    def step(self, model, state, dt: float) -> None:
        m, s, n, dev = model, state, model.body_count, model.device
        if not self.stages:
            parallel.launch(
                K.body_step,
                n,
                [
                    self._variant, s.body_x, s.body_q, s.body_P, s.body_L, s.body_v, s.body_w, s.body_f, s.body_t,
                    m.body_mass, m.body_inv_mass, m.body_inertia, m.body_inv_inertia, dt, s.status, s.body_awake,
                ],
                device=dev,
                cost_ns=COST_STEP_NS,
            )  # fmt: skip
            return
        parallel.launch(
            K.body_velocities,
            n,
            [
                s.body_q, s.body_P, s.body_L, s.body_f, s.body_t, m.body_inv_mass, m.body_inv_inertia,
                s.body_v, s.body_w, dt, self._v_pre, self._w_pre, s.body_awake, m.body_mass, self.g,
            ],
            device=dev,
            cost_ns=COST_VELOCITIES_NS,
        )  # fmt: skip
        for stage in self.stages:
            stage.solve(m, s, dt)
        parallel.launch(
            K.body_advance,
            n,
            [
                self._variant, s.body_x, s.body_q, s.body_P, s.body_L, s.body_v, s.body_w,
                self._v_pre, self._w_pre, m.body_mass, m.body_inv_mass, m.body_inertia, m.body_inv_inertia, dt, s.status,
                s.body_awake,
            ],
            device=dev,
            cost_ns=COST_ADVANCE_NS,
        )  # fmt: skip

    def kernels(self) -> list:
        out = [K.body_clear, K.body_step, K.body_velocities, K.body_advance]
        for s in self.stages:
            out += s.kernels()
        return out


# -- building ---------------------------------------------------------------------
def _unit_quat(name: str, q) -> np.ndarray:
    q = as_float_array(name, q, (4,))
    n = float(np.linalg.norm(q))
    if n < 1e-9:
        raise ValidationError(f"{name}: zero quaternion is not a rotation")
    return q / n


class RigidBodyBuilder:
    """Collects bodies, then :meth:`build` makes the model, state and system.

    Every ``add_*`` takes the body's pose ``x`` (m) and ``q`` (xyzw) of the SHAPE's
    frame in the world, its velocity ``v`` (m/s, of the centre of mass) and ``w``
    (rad/s, world), ``static`` (infinite mass: never moves), ``friction``,
    ``restitution`` and a ``name``; mass by ``density`` (kg/m^3, default 1000) or
    ``mass`` (kg). A shape whose centre of mass or principal axes differ from its
    own frame (a mesh, a compound) gets a body frame at the centre of mass along the
    principal axes; ``body_x``/``body_q`` are that frame's pose. Returns the body index.
    """

    def __init__(self):
        self.rows: list[dict] = []

    def _add(self, props: M.MassProperties, shape: int, size, radius: float, mesh, *, x=(0.0, 0.0, 0.0),
             q=(0.0, 0.0, 0.0, 1.0), v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), static=False, friction=0.5,
             restitution=0.0, name=None) -> int:  # fmt: skip
        k = len(self.rows)
        tag = f"body {k}" if name is None else f"body {k} ({name})"
        x = as_float_array(f"{tag} x", x, (3,))
        q = _unit_quat(f"{tag} q", q)
        v = as_float_array(f"{tag} v", v, (3,))
        w = as_float_array(f"{tag} w", w, (3,))
        friction = check_scalar(f"{tag} friction", friction, nonnegative=True)
        restitution = check_scalar(f"{tag} restitution", restitution, nonnegative=True)
        if restitution > 1:
            raise ValidationError(f"{tag} restitution: must be in [0, 1], got {restitution}")
        if not props.mass > 0:
            raise ValidationError(f"{tag}: mass must be > 0 kg, got {props.mass}")
        I = M.check_inertia(props.inertia, f"{tag} inertia")
        off = I - np.diag(np.diag(I))
        if np.abs(off).max() <= 1e-12 * np.abs(I).max():
            moments, A = np.diag(I).copy(), np.eye(3)  # already principal: keep the shape's axes
        else:
            moments, A = props.principal()
        Rs = quat_to_matrix(q)
        R = Rs @ A
        xb = x + Rs @ props.com
        if mesh is not None:
            verts, faces = mesh
            verts = (verts - props.com) @ A  # body frame: A^T (p - com)
            radius = float(np.linalg.norm(verts, axis=1).max())
            mesh = (verts, faces)
        Iw = R @ np.diag(moments) @ R.T
        self.rows.append(
            dict(
                mass=props.mass, moments=moments, shape=int(shape), size=np.asarray(size, float), radius=radius,
                mesh=mesh, x=xb, q=matrix_to_quat(R), v=v, w=w, P=props.mass * v, L=Iw @ w, static=bool(static),
                friction=friction, restitution=restitution, name=name or f"body{k}", shape_rotation=A,
                shape_offset=props.com,
            )
        )  # fmt: skip
        return k

    def add_body(self, props: M.MassProperties, shape="box", size=(0.5, 0.5, 0.5), radius=None, **kw) -> int:
        """A body with given mass properties and a collision/visual ``shape`` (name or
        constant) of ``size`` (see :mod:`warpanim.kernels.sim.rigid.shapes`), e.g. an exact
        inertia on a box: ``add_body(MassProperties(1, 0, diag(1, 2, 3)), "box", h)``."""
        if isinstance(props, M.MassProperties):
            M.check_inertia(props.inertia)
            com = as_float_array("com", props.com, (3,))
            props = M.MassProperties(check_scalar("mass", props.mass), com, props.inertia, props.volume)
        else:
            raise ValidationError(f"add_body: props must be MassProperties, got {type(props).__name__}")
        code = SHAPES.get(shape, shape) if isinstance(shape, str) else int(shape)
        if code not in (S.SPHERE, S.BOX, S.CAPSULE, S.CYLINDER):
            raise ValidationError(f"add_body: unknown shape {shape!r} (use add_mesh for meshes)")
        I = np.asarray(props.inertia, float)
        if np.abs(I - np.diag(np.diag(I))).max() > 1e-12 * np.abs(I).max() or np.abs(props.com).max() > 0:
            raise ValidationError(
                "add_body: a primitive shape's inertia must be diagonal about its centre (com 0) in the shape's "
                "frame; place compound or rotated mass properties with add_mesh, or rotate the body with q"
            )
        size = as_float_array("size", size, (3,))
        if radius is None:
            radius = _bounding_radius(code, size)
        return self._add(props, code, size, float(radius), None, **kw)

    def add_box(self, half_extents, density=None, mass=None, **kw) -> int:
        """A solid box of half-extents ``(hx, hy, hz)`` m."""
        p = M.box_mass(half_extents, density, mass)
        h = np.asarray(half_extents, float)
        return self._add(p, S.BOX, h, float(np.linalg.norm(h)), None, **kw)

    def add_sphere(self, radius, density=None, mass=None, **kw) -> int:
        """A solid sphere of ``radius`` m."""
        p = M.sphere_mass(radius, density, mass)
        return self._add(p, S.SPHERE, (radius, 0.0, 0.0), float(radius), None, **kw)

    def add_capsule(self, radius, half_height, density=None, mass=None, **kw) -> int:
        """A solid capsule along body +y (cylinder half-height ``half_height`` m)."""
        p = M.capsule_mass(radius, half_height, density, mass)
        return self._add(p, S.CAPSULE, (radius, half_height, 0.0), float(radius + half_height), None, **kw)

    def add_cylinder(self, radius, half_height, density=None, mass=None, **kw) -> int:
        """A solid cylinder along body +y."""
        p = M.cylinder_mass(radius, half_height, density, mass)
        return self._add(p, S.CYLINDER, (radius, half_height, 0.0), float(np.hypot(radius, half_height)), None, **kw)

    def add_mesh(self, vertices, faces, density=None, mass=None, **kw) -> int:
        """A closed triangle mesh (shape-frame vertices, m); mass properties by the
        divergence theorem, the body frame at its centre of mass along its principal axes."""
        p = M.mesh_mass(vertices, faces, density, mass, name=f"body {len(self.rows)} mesh")
        v = np.asarray(vertices, float)
        f = np.asarray(faces, dtype=np.int32)
        return self._add(p, S.MESH, (0.0, 0.0, 0.0), 0.0, (v, f), **kw)

    @property
    def count(self) -> int:
        return len(self.rows)

    def build(self, solver=None, device=None) -> "RigidBodySystem":
        """The :class:`RigidBodySystem` of every body added (``solver`` defaults to
        ``RigidBodySolver()``)."""
        return RigidBodySystem(self, solver=solver, device=device)


def _bounding_radius(code: int, size: np.ndarray) -> float:
    if code == S.SPHERE:
        return float(size[0])
    if code == S.BOX:
        return float(np.linalg.norm(size))
    if code == S.CAPSULE:
        return float(size[0] + size[1])
    return float(np.hypot(size[0], size[1]))


class RigidBodySystem(System):
    """Bodies from a :class:`RigidBodyBuilder` on one device with a
    :class:`RigidBodySolver`; forces from :mod:`warpanim.sim.rigid.forces`."""

    def __init__(self, builder: RigidBodyBuilder, solver=None, device=None):
        device = resolve_device(device)
        rows = builder.rows
        model = RigidBodyModel(rows, device)
        model.shape_rotation_host = np.array([r["shape_rotation"] for r in rows])
        model.shape_offset_host = np.array([r["shape_offset"] for r in rows])
        st = {k: np.array([r[k] for r in rows], dtype=np.float32) for k in ("x", "q", "P", "L", "v", "w")}
        for i, r in enumerate(rows):  # static bodies neither move nor hold momentum
            if r["static"]:
                st["P"][i] = st["L"][i] = st["v"][i] = st["w"][i] = 0.0
        state = RigidBodyState(st["x"], st["q"], st["P"], st["L"], st["v"], st["w"], device)
        super().__init__(model, state, RigidBodySolver() if solver is None else solver)

    def add_constraint(self, constraint):
        """Append a constraint; returns it. A velocity stage (:class:`~warpanim.sim.rigid.contact.ContactSolver`,
        joints, :class:`~warpanim.sim.rigid.ragdoll.JointDamping`) runs inside the solver's step
        between the velocity update and the pose update, in the order added; drops captured graphs."""
        if isinstance(constraint, VelocityStage):
            constraint.bound = constraint
            self.solver.add_stage(constraint)
            self._recompose()
            return constraint
        if not isinstance(constraint, Component):
            raise ValidationError(
                f"add_constraint: {type(constraint).__name__} is not a Constraint or a VelocityStage "
                "(ContactSolver, BallJoints, JointDamping)"
            )
        return super().add_constraint(constraint)

    def add_stage(self, stage: VelocityStage) -> VelocityStage:
        """Deprecated: use :meth:`add_constraint` (the same for velocity stages)."""
        import warnings

        warnings.warn(
            "RigidBodySystem.add_stage is deprecated; use add_constraint (goes in the next release)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.add_constraint(stage)

    @property
    def count(self) -> int:
        return self.model.body_count

    # -- host copies -------------------------------------------------------------
    # As for particles: positions()/velocities()/orientations() are host copies in the
    # stored dtype (float32) that later steps leave alone; what is derived from them
    # (rotations, energies) is computed in float64.
    def positions(self) -> np.ndarray:
        """Each body's centre of mass, ``[N, 3]`` float32 (m, world frame): a copy."""
        return host_copy(self.state.body_x)

    def velocities(self) -> np.ndarray:
        """Each body's centre-of-mass velocity, ``[N, 3]`` float32 (m/s, world frame): a copy."""
        return host_copy(self.state.body_v)

    def angular_velocities(self) -> np.ndarray:
        """Each body's angular velocity, ``[N, 3]`` float32 (rad/s, world frame): a copy."""
        return host_copy(self.state.body_w)

    def orientations(self) -> np.ndarray:
        """Each body's orientation (body to world, principal axes), ``[N, 4]`` float32
        quaternions ``(i, j, k, real)``: a copy."""
        return host_copy(self.state.body_q)

    def rotations(self) -> np.ndarray:
        """Each body's rotation matrix, ``[N, 3, 3]`` float64 (column vectors)."""
        return quat_to_matrix(self.orientations())

    def angular_velocity_body(self) -> np.ndarray:
        """Each body's angular velocity in its own (principal) frame, ``R^T w``."""
        R = self.rotations()
        return np.einsum("nji,nj->ni", R, self.state.body_w.numpy().astype(np.float64))

    def kinetic_energy(self) -> np.ndarray:
        """``P.P / 2m + Pi.I0^-1 Pi / 2`` per body (J), from the momenta (``Pi = R^T L``)."""
        m = self.model
        P = self.state.body_P.numpy().astype(np.float64)
        L = self.state.body_L.numpy().astype(np.float64)
        pi = np.einsum("nji,nj->ni", self.rotations(), L)
        e = 0.5 * (P * P).sum(1) / m.mass_host + 0.5 * (pi * pi / m.inertia_host).sum(1)
        return np.where(m.static_host, 0.0, e)
