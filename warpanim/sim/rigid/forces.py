"""Forces on rigid bodies (the particle forces' counterparts): :class:`BodyGravity`,
:class:`BodyDrag`, :class:`BodyAero` (the course's aerodynamic force on each face of a
body) and :class:`BodyParticleSprings` (spring-dampers between body points and the
particles of another system, coupled through the two states' named fields).

Each is a :class:`~warpanim.sim.core.Force` on a
:class:`~warpanim.sim.rigid.bodies.RigidBodySystem`: one launch that adds into ``body_f`` and
``body_t`` (torque about the centre of mass). Units SI, world frame, Y up.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.rigid import forces as K
from ...kernels.sim.rigid import shapes as S
from ...validate import as_float_array, as_index_array, check_positive, check_scalar, check_vec3
from ..core import Force

__all__ = ["BodyAero", "BodyDrag", "BodyGravity", "body_faces"]


class BodyGravity(Force):
    """Uniform gravity ``f = m g`` on every dynamic body (m/s^2, default ``(0, -9.81, 0)``).

    Declares ``fuse_into_clear`` (and ``acts_on_bodies``): as the first force of a
    rigid-body system it is folded into the solver's clear pass."""

    kernel = K.body_gravity
    fuse_into_clear = True
    acts_on_bodies = True
    acts_on = ("bodies",)
    shared = "gravity"  # on particles it runs as Gravity(g)

    def __init__(self, g=(0.0, -9.81, 0.0)):
        self.g = wp.vec3(*check_vec3("g", g))

    def shared_params(self) -> dict:
        return {"g": tuple(self.g)}

    def fused_value(self):
        return tuple(self.g)

    def apply(self, model, state) -> None:
        parallel.launch(self.kernel, model.body_count, [model.body_mass, model.body_inv_mass, self.g, state.body_f],
                        device=model.device, cost_ns=4.0)  # fmt: skip


class _Wind:
    def _bind_wind(self, device):
        self.wind = wp.array([self._wind0], dtype=wp.vec3, device=device)

    def set_wind(self, wind) -> None:
        """Set the air velocity (m/s); safe between captured-graph replays."""
        if self.bound is not None and self.bound is not self:  # running as another model's drag
            return self.bound.set_wind(wind)
        self.wind.assign(np.asarray([check_vec3("wind", wind)], dtype=np.float32))


class BodyDrag(_Wind, Force):
    """Drag at the centre of mass, ``f = -1/2 rho c_d a |u| u`` (``u = v - wind``), and
    angular damping ``tau = -c_w w``.

    Args:
        density: air density rho (kg/m^3).
        cd: drag coefficient.
        area: cross-section a (m^2), scalar or per body; default ``pi r^2`` of each
            body's bounding sphere (exact for spheres).
        angular: c_w in N m s (>= 0). Applied explicitly (as a torque), so keep
            ``c_w dt / I_min < 1`` for the lightest body (else it overshoots and
            diverges); :class:`~warpanim.sim.rigid.ragdoll.JointDamping` is the
            unconditionally stable form for joints.
        wind: air velocity (m/s).
    """

    kernel = K.body_drag
    acts_on = ("bodies",)
    shared = "drag"  # on particles it runs as Drag (without the angular term, refused there)

    def __init__(self, density=1.225, cd=0.47, area=None, angular=0.0, wind=(0.0, 0.0, 0.0)):
        self.density = check_scalar("density", density, nonnegative=True)
        self.cd = check_scalar("cd", cd, nonnegative=True)
        self.angular = check_scalar("angular", angular, nonnegative=True)
        self._area = area
        self._wind0 = check_vec3("wind", wind)

    def shared_params(self) -> dict:
        if self.angular:
            raise ValidationError("BodyDrag(angular=...): particles do not rotate; use Drag without angular damping")
        return {"density": self.density, "cd": self.cd, "area": self._area, "wind": tuple(self._wind0)}

    def bind(self, model, state) -> None:
        super().bind(model, state)
        if self._area is None:
            a = np.pi * model.shape_radius.numpy().astype(np.float64) ** 2
        else:
            a = as_float_array("area", self._area, (model.body_count,), broadcast=True)
            check_positive("area", a, allow_zero=True)
        self.area = wp.array(a, dtype=float, device=model.device)
        self._bind_wind(model.device)

    def apply(self, model, state) -> None:
        parallel.launch(
            self.kernel,
            model.body_count,
            [state.body_v, state.body_w, model.body_inv_mass, self.area, self.wind,
             0.5 * self.density * self.cd, self.angular, state.body_f, state.body_t],
            device=model.device,
            cost_ns=8.0,
        )  # fmt: skip


def body_faces(model, body: int, segments: int = 24, patches: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body-frame faces of body ``body``'s shape: ``(centres [F,3], outward unit normals
    [F,3], areas [F])``. A box's six faces are split into ``patches x patches``
    rectangles (so a spinning box's faces feel the normal velocity that varies across
    them); a mesh gives its triangles; spheres, capsules and cylinders are tessellated
    (``segments`` around)."""
    kind = int(model.shape_type_host[body])
    size = model.shape_size_host[body]
    if kind == S.BOX:
        h = size
        u = (np.arange(patches) + 0.5) / patches * 2.0 - 1.0  # patch centres on [-1, 1]
        c, n, a = [], [], []
        for ax in range(3):
            j, k = [i for i in range(3) if i != ax]
            for sgn in (1.0, -1.0):
                for uj in u:
                    for uk in u:
                        e = np.zeros(3)
                        e[ax] = sgn
                        p = e * h[ax]
                        p[j], p[k] = uj * h[j], uk * h[k]
                        c.append(p)
                        n.append(e)
                        a.append(4.0 * h[j] * h[k] / patches**2)
        return np.array(c), np.array(n), np.array(a)
    if kind == S.MESH:
        v, f = model.meshes[body]
    else:
        import trimesh  # tessellation only, when a round shape needs its faces

        if kind == S.SPHERE:
            m = trimesh.creation.icosphere(3, radius=size[0])
        elif kind == S.CAPSULE:
            m = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[segments, segments])
        else:
            m = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=segments)
        if kind != S.SPHERE:  # trimesh's axis is z; ours is y
            m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
        v, f = m.vertices, m.faces
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cr = np.cross(p1 - p0, p2 - p0)
    area = 0.5 * np.linalg.norm(cr, axis=1)
    keep = area > 0
    return (p0 + p1 + p2)[keep] / 3.0, cr[keep] / (2.0 * area[keep, None]), area[keep]


class BodyAero(_Wind, Force):
    """The course's aerodynamic force on every face of each body (see
    :func:`warpanim.kernels.sim.rigid.forces.body_face_aero`): pressure drag on the faces
    that meet the relative wind, at their centres, so a tumbling plate feels torque.

    Args:
        density: air density rho (kg/m^3); cd: drag coefficient of a face;
        wind: air velocity (m/s); bodies: indices to include (default all dynamic).
    """

    acts_on = ("bodies",)
    kernel = K.body_face_aero

    def __init__(self, density=1.225, cd=1.0, wind=(0.0, 0.0, 0.0), bodies=None):
        self.density = check_scalar("density", density, nonnegative=True)
        self.cd = check_scalar("cd", cd, nonnegative=True)
        self._wind0 = check_vec3("wind", wind)
        self._bodies = bodies

    def bind(self, model, state) -> None:
        super().bind(model, state)
        n = model.body_count
        if self._bodies is None:
            ids = np.flatnonzero(~model.static_host)
        else:
            ids = as_index_array("bodies", self._bodies, (None,), n)
        owner, cen, nor, area = [], [], [], []
        for b in ids:
            c, nn, a = body_faces(model, int(b))
            owner.append(np.full(len(a), b))
            cen.append(c)
            nor.append(nn)
            area.append(a)
        dev = model.device
        self.count = int(sum(len(a) for a in area))
        cat = lambda parts, shape: np.concatenate(parts) if parts else np.zeros(shape)  # noqa: E731
        self.face_body = wp.array(cat(owner, (0,)).astype(np.int32), dtype=wp.int32, device=dev)
        self.face_center = wp.array(cat(cen, (0, 3)).astype(np.float32), dtype=wp.vec3, device=dev)
        self.face_normal = wp.array(cat(nor, (0, 3)).astype(np.float32), dtype=wp.vec3, device=dev)
        self.face_area = wp.array(cat(area, (0,)).astype(np.float32), dtype=float, device=dev)
        self._bind_wind(dev)

    def apply(self, model, state) -> None:
        if self.count == 0:
            return
        wp.launch(
            self.kernel,
            self.count,
            inputs=[self.face_body, self.face_center, self.face_normal, self.face_area, state.body_x, state.body_q,
                    state.body_v, state.body_w, model.body_inv_mass, self.wind, 0.5 * self.density * self.cd,
                    state.body_f, state.body_t],
            device=model.device,
        )  # fmt: skip
