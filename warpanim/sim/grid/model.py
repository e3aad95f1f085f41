"""Eulerian grid fluid on a uniform MAC (staggered) grid: the model, its state and
the builder (CSE169 review, "Fluid dynamics"; Bridson, *Fluid Simulation for
Computer Graphics*, ch. 2).

Why staggered: the divergence of a MAC velocity at a cell and the gradient of a
cell pressure at a face are both central differences over one cell, so the
projection's discrete Laplacian is the compact 5/7-point stencil and a projected
field is divergence-free to the solver tolerance; a collocated grid's wide
stencil decouples odd and even cells (checkerboard pressure) and leaves a
divergence the projection cannot see.

Layout (index space, cells of ``dx`` m): ``u`` is ``(nx+1, ny, nz)`` on the x
faces, ``v`` ``(nx, ny+1, nz)``, ``w`` ``(nx, ny, nz+1)``; density, temperature
and the pressure unknown live at cell centres. A 2D grid is ``nz = 1`` with
``dim = 2`` (no z coupling; ``w`` stays 0). Y is up. World position of cell
``(i, j, k)``'s centre: ``origin + (i + 1/2, j + 1/2, k + 1/2) dx``.

Domain sides ``-x, +x, -y, +y, -z, +z`` are each ``"no-slip"``, ``"free-slip"``
(walls) or ``"open"`` (pressure 0 beyond, zero-gradient velocity); a wall may
move tangentially (``wall_velocity``: the cavity's lid). Obstacles are solid
cells (``solid`` mask, state field, so they may move) with a per-cell velocity.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...device import resolve_device
from ...errors import ValidationError
from ...validate import as_float_array, check_scalar
from ..core import Model, State

SIDES = ("-x", "+x", "-y", "+y", "-z", "+z")
BOUNDARY_CODES = {"no-slip": 0, "free-slip": 1, "open": 2}


class GridModel(Model):
    """Static data of a grid fluid: shape ``(nx, ny, nz)``, spacing ``dx`` (m), origin (m),
    boundary codes per side (see the module docstring), wall velocities (m/s), and the
    obstacle slip condition (``"no-slip"`` or ``"free-slip"``)."""

    kind = "grid"

    def __init__(self, shape, dx, origin, boundary, wall_velocity, obstacle_slip, device):
        self.device = device
        self.shape = tuple(int(s) for s in shape)
        self.dim = 2 if self.shape[2] == 1 else 3
        self.dx = float(dx)
        self.origin = np.asarray(origin, dtype=np.float64)
        self.boundary = tuple(boundary)
        self.count = int(np.prod(self.shape))
        self.n = wp.vec3i(*self.shape)
        self.bc = wp.array([BOUNDARY_CODES[b] for b in self.boundary], dtype=wp.int32, device=device)
        self.wall_velocity = np.asarray(wall_velocity, dtype=np.float64)
        self.wall_vel = wp.array(self.wall_velocity.astype(np.float32), dtype=wp.vec3, device=device)
        self.obstacle_slip = BOUNDARY_CODES[obstacle_slip]
        self.closed = "open" not in self.boundary[: 2 * self.dim]

    @property
    def size(self) -> np.ndarray:
        """Domain extent (m) per axis."""
        return np.asarray(self.shape) * self.dx

    def cell_centres(self) -> np.ndarray:
        """World positions ``[nx, ny, nz, 3]`` (m) of the cell centres."""
        ax = [self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.dx for a in range(3)]
        return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)

    def face_positions(self, axis: int) -> np.ndarray:
        """World positions of the ``axis`` faces (m), shaped like that velocity component."""
        ax = []
        for a in range(3):
            k = np.arange(self.shape[a] + (a == axis)) + (0.0 if a == axis else 0.5)
            ax.append(self.origin[a] + k * self.dx)
        return np.stack(np.meshgrid(*ax, indexing="ij"), axis=-1)

    def describe(self, state: State, index: int) -> str:
        nx, ny, nz = self.shape
        i, r = divmod(int(index), ny * nz)
        j, k = divmod(r, nz)
        return f"grid cell ({i}, {j}, {k}) of {self.shape}"


def _boundary(boundary) -> tuple[str, ...]:
    if isinstance(boundary, str):
        boundary = {s: boundary for s in SIDES}
    if isinstance(boundary, dict):
        bad = set(boundary) - set(SIDES)
        if bad:
            raise ValidationError(f"boundary: unknown side(s) {sorted(bad)}; sides are {SIDES}")
        boundary = [boundary.get(s, "no-slip") for s in SIDES]
    boundary = tuple(boundary)
    if len(boundary) != 6:
        raise ValidationError(f"boundary: expected 6 sides {SIDES}, got {len(boundary)}")
    for s, b in zip(SIDES, boundary):
        if b not in BOUNDARY_CODES:
            raise ValidationError(f"boundary[{s}]: {b!r} is not one of {sorted(BOUNDARY_CODES)}")
    return boundary


def check_shape3(shape) -> tuple[int, int, int]:
    try:
        s = tuple(int(x) for x in shape)
    except (TypeError, ValueError):
        raise ValidationError(f"shape: expected (nx, ny) or (nx, ny, nz) integers, got {shape!r}") from None
    if len(s) == 2:
        s = (*s, 1)
    if len(s) != 3:
        raise ValidationError(f"shape: expected (nx, ny) or (nx, ny, nz), got {shape!r}")
    for name, v, orig in zip("xyz", s, list(shape) + [1]):
        if v <= 0 or v != orig:
            raise ValidationError(f"shape: n{name} must be a positive integer, got {orig!r}")
    if s[0] < 2 or s[1] < 2:
        raise ValidationError(f"shape: nx and ny must be >= 2, got {s}")
    return s


class GridState(State):
    """A grid fluid's changing data (see :func:`make_grid_state` for the fields)."""


def make_grid_state(model: GridModel, velocity=None, density=None, temperature=None, solid=None, solid_velocity=None):
    """The state: ``u, v, w`` (m/s, faces), ``density`` (smoke, kg/m^3 or unitless),
    ``temperature`` (any unit, compared with ``Buoyancy``'s ambient), ``phi``
    (pressure unknown, the projection's warm start), ``solid`` (int32 obstacle mask),
    ``solid_vel`` (vec3 m/s per cell), ``fu, fv, fw`` (face accelerations, m/s^2)."""
    nx, ny, nz = model.shape
    dev = model.device
    st = GridState(dev)
    comps = [(nx + 1, ny, nz), (nx, ny + 1, nz), (nx, ny, nz + 1)]
    vel = velocity if velocity is not None else (None, None, None)
    if len(vel) not in (2, 3):
        raise ValidationError("velocity: expected (u, v) or (u, v, w) face arrays")
    vel = list(vel) + [None] * (3 - len(vel))
    for name, shp, val in zip("uvw", comps, vel):
        a = np.zeros(shp) if val is None else as_float_array(f"velocity.{name}", val, shp, broadcast=np.ndim(val) == 0)
        if name == "w" and model.dim == 2 and np.any(a):
            raise ValidationError("velocity.w: a 2D grid (nz = 1) has no z velocity")
        st.add(name, wp.array(a.astype(np.float32), dtype=float, device=dev))
    for name, val in (("density", density), ("temperature", temperature)):
        a = (
            np.zeros(model.shape)
            if val is None
            else as_float_array(name, val, model.shape, broadcast=np.ndim(val) == 0)
        )
        st.add(name, wp.array(a.astype(np.float32), dtype=float, device=dev))
    st.add("phi", wp.zeros(model.count, dtype=float, device=dev))
    if solid is None:
        m = np.zeros(model.shape, dtype=np.int32)
    else:
        m = np.asarray(solid)
        if m.shape != model.shape:
            if m.ndim == 2 and model.dim == 2 and m.shape == model.shape[:2]:
                m = m[:, :, None]
            else:
                raise ValidationError(f"solid: obstacle mask has shape {m.shape}, the grid has {model.shape}")
        if m.dtype != bool and not np.all(np.isin(m, (0, 1))):
            raise ValidationError("solid: obstacle mask entries must be 0/1 or bool")
        m = m.astype(np.int32)
    st.add("solid", wp.array(m, dtype=wp.int32, device=dev))
    sv = np.zeros((*model.shape, 3))
    if solid_velocity is not None:
        sv = as_float_array("solid_velocity", solid_velocity, (*model.shape, 3), broadcast=True)
    st.add("solid_vel", wp.array(sv.astype(np.float32), dtype=wp.vec3, device=dev))
    for name, shp in zip(("fu", "fv", "fw"), comps):
        st.add(name, wp.zeros(shp, dtype=float, device=dev))
    return st


def build_grid(
    shape,
    dx: float,
    origin=(0.0, 0.0, 0.0),
    boundary="no-slip",
    wall_velocity=None,
    obstacle_slip: str = "no-slip",
    velocity=None,
    density=None,
    temperature=None,
    solid=None,
    solid_velocity=None,
    device=None,
) -> tuple[GridModel, GridState]:
    """Build and check a grid fluid's model and initial state.

    Args:
        shape: ``(nx, ny)`` (2D) or ``(nx, ny, nz)`` cells, each a positive integer.
        dx: cell size (m), positive.
        boundary: one code for every side, a dict ``{"+y": "open", ...}`` (others no-slip)
            or six codes in :data:`SIDES` order.
        wall_velocity: ``{side: (vx, vy, vz)}`` m/s, a moving wall (only its tangential
            part acts; the lid of a cavity).
        velocity: initial ``(u, v[, w])`` face arrays (m/s) of the MAC shapes; density,
            temperature: initial cell arrays; solid: obstacle mask (cells);
            solid_velocity: ``[nx, ny, nz, 3]`` m/s of the obstacle cells.
    Raises ValidationError on non-positive sizes, NaN/inf fields or a mask of the wrong shape.
    """
    s = check_shape3(shape)
    dx = check_scalar("dx", dx, positive=True)
    origin = as_float_array("origin", origin, (3,))
    b = _boundary(boundary)
    wv = np.zeros((6, 3))
    for side, vel in (wall_velocity or {}).items():
        if side not in SIDES:
            raise ValidationError(f"wall_velocity: unknown side {side!r}; sides are {SIDES}")
        wv[SIDES.index(side)] = as_float_array(f"wall_velocity[{side}]", vel, (3,))
    if obstacle_slip not in ("no-slip", "free-slip"):
        raise ValidationError(f"obstacle_slip: expected 'no-slip' or 'free-slip', got {obstacle_slip!r}")
    model = GridModel(s, dx, origin, b, wv, obstacle_slip, resolve_device(device))
    state = make_grid_state(model, velocity, density, temperature, solid, solid_velocity)
    return model, state
