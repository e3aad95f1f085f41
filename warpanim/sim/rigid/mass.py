"""Mass properties of rigid bodies: closed forms, closed triangle meshes by the
divergence theorem, principal axes, parallel-axis shifts and compounds.

CSE169 review, "Rigid body dynamics": the inertia tensor about the centre of
mass ``I = integral rho (r.r 1 - r r^T) dV``; a rotated body's tensor is
``I = A I0 A^T`` with ``I0`` diagonal in the principal frame; shifting the
reference point by ``d`` adds ``m (d.d 1 - d d^T)`` (parallel axis). The mesh
integrals are Eberly's ("Polyhedral Mass Properties (Revisited)", 2002),
which applies the divergence theorem to each triangle's projection.

Everything here is float64 numpy on the host, run once when a body is built.
Units: kg, m, kg m^2; density kg/m^3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ValidationError
from ...validate import as_float_array, as_index_array, check_scalar

__all__ = [
    "MassProperties",
    "box_mass",
    "capsule_mass",
    "check_inertia",
    "compound",
    "cylinder_mass",
    "mesh_mass",
    "parallel_axis",
    "principal_axes",
    "sphere_mass",
]

DEFAULT_DENSITY = 1000.0  # kg/m^3 (water)


@dataclass(frozen=True)
class MassProperties:
    """Mass ``mass`` (kg), centre of mass ``com`` (m, in the shape's frame) and the
    inertia tensor ``inertia`` (3x3, kg m^2) about the centre of mass in the shape's
    frame; ``volume`` (m^3) where known."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    volume: float = float("nan")

    def principal(self) -> tuple[np.ndarray, np.ndarray]:
        """``(moments, A)``: principal moments (ascending) and the rotation whose columns
        are the principal axes, ``inertia = A diag(moments) A^T``, ``det A = +1``."""
        return principal_axes(self.inertia)

    def transformed(self, rotation=None, translation=(0.0, 0.0, 0.0)) -> "MassProperties":
        """The same body after ``p -> R p + t`` (``R`` a 3x3 rotation): ``com -> R com + t``,
        ``I -> R I R^T``."""
        R = np.eye(3) if rotation is None else _rotation("rotation", rotation)
        t = as_float_array("translation", translation, (3,))
        return MassProperties(self.mass, R @ self.com + t, R @ self.inertia @ R.T, self.volume)

    def about(self, point) -> np.ndarray:
        """Inertia tensor about ``point`` (parallel axis from the centre of mass)."""
        p = as_float_array("point", point, (3,))
        return parallel_axis(self.inertia, self.mass, self.com - p)

    def __add__(self, other: "MassProperties") -> "MassProperties":
        return compound([self, other])


def _rotation(name: str, R) -> np.ndarray:
    R = as_float_array(name, R, (3, 3))
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValidationError(f"{name}: not a proper rotation matrix")
    return R


def _mass_from(volume: float, density, mass) -> float:
    if density is not None and mass is not None:
        raise ValidationError("give density or mass, not both")
    if mass is not None:
        m = check_scalar("mass", mass)
        if m <= 0:
            raise ValidationError(f"mass: must be > 0 kg, got {m}")
        return m
    rho = check_scalar("density", DEFAULT_DENSITY if density is None else density)
    if rho <= 0:
        raise ValidationError(f"density: must be > 0 kg/m^3, got {rho}")
    return rho * volume


def _positive(name: str, value) -> float:
    v = check_scalar(name, value)
    if v <= 0:
        raise ValidationError(f"{name}: must be > 0 m, got {v}")
    return v


def box_mass(half_extents, density=None, mass=None) -> MassProperties:
    """Solid box of half-extents ``(hx, hy, hz)`` m: ``I = m/3 diag(hy^2+hz^2, hx^2+hz^2, hx^2+hy^2)``."""
    h = as_float_array("half_extents", half_extents, (3,))
    if (h <= 0).any():
        raise ValidationError(f"half_extents: every entry must be > 0 m, got {h.tolist()}")
    vol = 8.0 * h.prod()
    m = _mass_from(vol, density, mass)
    s = h * h
    inertia = m / 3.0 * np.diag([s[1] + s[2], s[0] + s[2], s[0] + s[1]])
    return MassProperties(m, np.zeros(3), inertia, vol)


def sphere_mass(radius, density=None, mass=None) -> MassProperties:
    """Solid sphere: ``I = 2/5 m r^2``."""
    r = _positive("radius", radius)
    vol = 4.0 / 3.0 * np.pi * r**3
    m = _mass_from(vol, density, mass)
    return MassProperties(m, np.zeros(3), np.eye(3) * 0.4 * m * r * r, vol)


def cylinder_mass(radius, half_height, density=None, mass=None) -> MassProperties:
    """Solid cylinder, axis +y: ``I_yy = m r^2/2``, ``I_xx = I_zz = m (r^2/4 + h^2/3)``
    with ``h`` the half-height."""
    r, h = _positive("radius", radius), _positive("half_height", half_height)
    vol = np.pi * r * r * 2.0 * h
    m = _mass_from(vol, density, mass)
    a = m * (r * r / 4.0 + h * h / 3.0)
    return MassProperties(m, np.zeros(3), np.diag([a, 0.5 * m * r * r, a]), vol)


def capsule_mass(radius, half_height, density=None, mass=None) -> MassProperties:
    """Solid capsule (a cylinder of half-height ``h`` capped by hemispheres), axis +y.

    With ``m_c`` the cylinder's and ``m_s`` the two hemispheres' mass (each
    hemisphere's centre of mass ``3r/8`` beyond its flat face):
    ``I_yy = m_c r^2/2 + 2/5 m_s r^2``,
    ``I_xx = m_c (r^2/4 + h^2/3) + m_s (2/5 r^2 + h^2 + 3/4 h r)``.
    """
    r, h = _positive("radius", radius), _positive("half_height", half_height)
    vc = np.pi * r * r * 2.0 * h
    vs = 4.0 / 3.0 * np.pi * r**3
    m = _mass_from(vc + vs, density, mass)
    mc, ms = m * vc / (vc + vs), m * vs / (vc + vs)
    iyy = mc * r * r / 2.0 + 0.4 * ms * r * r
    ixx = mc * (r * r / 4.0 + h * h / 3.0) + ms * (0.4 * r * r + h * h + 0.75 * h * r)
    return MassProperties(m, np.zeros(3), np.diag([ixx, iyy, ixx]), vc + vs)


def check_closed(faces: np.ndarray, name: str = "mesh") -> None:
    """Refuse a mesh that is not closed and consistently wound: every directed edge
    must appear exactly once and its reverse exactly once."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    if (e[:, 0] == e[:, 1]).any():
        f = int(np.flatnonzero((e[:, 0] == e[:, 1]))[0] % len(faces))
        raise ValidationError(f"{name}: face {f} repeats a vertex (degenerate triangle)")
    n = int(faces.max()) + 1
    key = e[:, 0].astype(np.int64) * n + e[:, 1]
    rkey = e[:, 1].astype(np.int64) * n + e[:, 0]
    uniq, counts = np.unique(key, return_counts=True)
    if (counts > 1).any():
        a, b = divmod(int(uniq[np.argmax(counts > 1)]), n)
        raise ValidationError(
            f"{name}: edge ({a}, {b}) is used twice in the same direction (non-manifold or inconsistently wound)"
        )
    missing = ~np.isin(rkey, uniq)
    if missing.any():
        k = int(np.flatnonzero(missing)[0])
        raise ValidationError(
            f"{name}: not closed: edge ({int(e[k, 0])}, {int(e[k, 1])}) of face {k % len(faces)} has no "
            "opposite edge (an open mesh has no volume or inertia)"
        )


def mesh_mass(vertices, faces, density=None, mass=None, name: str = "mesh") -> MassProperties:
    """Volume, centre of mass and inertia (about the centre of mass) of a closed triangle
    mesh of uniform density, by the divergence theorem (Eberly 2002).

    Refuses an open or inconsistently wound mesh and one of zero volume; an inward-wound
    mesh (negative volume) is accepted as its outward twin.
    """
    v = as_float_array(f"{name} vertices", vertices, (None, 3))
    f = as_index_array(f"{name} faces", faces, (None, 3), len(v))
    if len(f) < 4:
        raise ValidationError(f"{name}: {len(f)} faces cannot close a volume")
    check_closed(f, name)
    centre = v.mean(axis=0)
    p = v - centre  # integrate about the vertex centroid for accuracy
    p0, p1, p2 = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    d = np.cross(p1 - p0, p2 - p0)

    def sub(w0, w1, w2):
        t0 = w0 + w1
        f1 = t0 + w2
        t1 = w0 * w0
        t2 = t1 + w1 * t0
        f2 = t2 + w2 * f1
        f3 = w0 * t1 + w1 * t2 + w2 * f2
        return f1, f2, f3, f2 + w0 * (f1 + w0), f2 + w1 * (f1 + w1), f2 + w2 * (f1 + w2)

    fx = sub(p0[:, 0], p1[:, 0], p2[:, 0])
    fy = sub(p0[:, 1], p1[:, 1], p2[:, 1])
    fz = sub(p0[:, 2], p1[:, 2], p2[:, 2])
    x0, x1, x2 = p0[:, 0], p1[:, 0], p2[:, 0]
    y0, y1, y2 = p0[:, 1], p1[:, 1], p2[:, 1]
    z0, z1, z2 = p0[:, 2], p1[:, 2], p2[:, 2]
    i = np.array(
        [
            (d[:, 0] * fx[0]).sum() / 6.0,
            (d[:, 0] * fx[1]).sum() / 24.0,
            (d[:, 1] * fy[1]).sum() / 24.0,
            (d[:, 2] * fz[1]).sum() / 24.0,
            (d[:, 0] * fx[2]).sum() / 60.0,
            (d[:, 1] * fy[2]).sum() / 60.0,
            (d[:, 2] * fz[2]).sum() / 60.0,
            (d[:, 0] * (y0 * fx[3] + y1 * fx[4] + y2 * fx[5])).sum() / 120.0,
            (d[:, 1] * (z0 * fy[3] + z1 * fy[4] + z2 * fy[5])).sum() / 120.0,
            (d[:, 2] * (x0 * fz[3] + x1 * fz[4] + x2 * fz[5])).sum() / 120.0,
        ]
    )
    if i[0] < 0:
        i = -i
    vol = i[0]
    scale = float(np.abs(p).max()) ** 3 if len(p) else 0.0
    if not vol > 1e-12 * max(scale, 1e-300):
        raise ValidationError(f"{name}: encloses no volume ({vol} m^3)")
    c = i[1:4] / vol
    ixx = i[5] + i[6] - vol * (c[1] ** 2 + c[2] ** 2)
    iyy = i[4] + i[6] - vol * (c[2] ** 2 + c[0] ** 2)
    izz = i[4] + i[5] - vol * (c[0] ** 2 + c[1] ** 2)
    ixy = -(i[7] - vol * c[0] * c[1])
    iyz = -(i[8] - vol * c[1] * c[2])
    ixz = -(i[9] - vol * c[2] * c[0])
    unit = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    m = _mass_from(vol, density, mass)
    return MassProperties(m, c + centre, unit * (m / vol), vol)


def parallel_axis(inertia, mass: float, d) -> np.ndarray:
    """Inertia about a point at offset ``-d`` from the centre of mass (``d`` = com minus
    the new reference point): ``I + m (d.d 1 - d d^T)``."""
    I = as_float_array("inertia", inertia, (3, 3))
    d = as_float_array("d", d, (3,))
    return I + mass * (d @ d * np.eye(3) - np.outer(d, d))


def compound(parts) -> MassProperties:
    """One body from several :class:`MassProperties` in a common frame (use
    :meth:`MassProperties.transformed` to place each): masses add, the centre of mass
    is the mass-weighted mean, inertias shift to it by the parallel-axis theorem."""
    parts = list(parts)
    if not parts:
        raise ValidationError("compound: no parts")
    m = sum(p.mass for p in parts)
    c = sum(p.mass * p.com for p in parts) / m
    inertia = sum(parallel_axis(p.inertia, p.mass, p.com - c) for p in parts)
    vol = sum(p.volume for p in parts)
    return MassProperties(m, c, inertia, vol)


def principal_axes(inertia) -> tuple[np.ndarray, np.ndarray]:
    """``(moments, A)`` with ``inertia = A diag(moments) A^T``: moments ascending, the
    columns of the rotation ``A`` (``det A = +1``) the principal axes."""
    I = check_inertia(inertia)
    moments, A = np.linalg.eigh(I)
    if np.linalg.det(A) < 0:
        A[:, 2] = -A[:, 2]
    return moments, A


def check_inertia(inertia, name: str = "inertia") -> np.ndarray:
    """Refuse a tensor that is not symmetric, not positive definite, or breaks the
    triangle inequality ``I_a + I_b >= I_c`` of any real mass distribution."""
    I = as_float_array(name, inertia, (3, 3))
    scale = max(float(np.abs(I).max()), 1e-300)
    if not np.allclose(I, I.T, atol=1e-9 * scale):
        raise ValidationError(f"{name}: not symmetric")
    ev = np.linalg.eigvalsh(0.5 * (I + I.T))
    if ev[0] <= 0:
        raise ValidationError(f"{name}: principal moments {ev.tolist()} must all be > 0 kg m^2")
    if ev[0] + ev[1] < ev[2] * (1 - 1e-6):
        raise ValidationError(f"{name}: principal moments {ev.tolist()} break I1 + I2 >= I3")
    return 0.5 * (I + I.T)
