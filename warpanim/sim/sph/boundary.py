"""The boundary particles of an SPH fluid (Akinci, Ihmsen, Akinci, Solenthaler & Teschner 2012).

:class:`SPHBoundary` is the public surface through which walls, obstacles and moving
bodies (:class:`~warpanim.sim.coupling.sph_rigid.RigidBoundary`) talk to a fluid: the
device arrays :attr:`~SPHBoundary.x` (positions, m), :attr:`~SPHBoundary.v` (velocities,
m/s), :attr:`~SPHBoundary.psi` (volumes ``psi_b = gamma rho0 / sum_k W_bk``, kg: Akinci
2012 eq. 4, with gamma = 1), :attr:`~SPHBoundary.nu` (friction nu_b, m^2/s) and the hash
grid :attr:`~SPHBoundary.grid` over the positions; :meth:`~SPHBoundary.move` moves them
from the host, and a kernel that writes ``x`` and ``v`` in place (a rigid body's pose)
calls :meth:`~SPHBoundary.refresh` after it. Every solver (WCSPH, PCISPH, DFSPH) reads
the same object (``fluid.boundary``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.sph import fluid as K
from ...validate import as_float_array

COST_BOUNDARY_NS = 400.0  # boundary_density, boundary_pressure, boundary_volume (a boundary-grid query)


class SPHBoundary:
    """Akinci 2012 boundary particles of one fluid.

    Args:
        points: positions ``[N, 3]`` (m), N > 0.
        friction: nu_b (m^2/s), a scalar or ``[N]`` (SPlisHSPlasH's boundary viscosity).

    The device arrays exist once the fluid is bound to a system (:meth:`bind`):
    ``x``, ``v`` ``[N]`` vec3, ``psi``, ``nu`` ``[N]`` float, ``grid`` a ``wp.HashGrid``
    of cell size h over ``x``. :attr:`moving` is True once the particles move (then
    every fluid particle queries the grid each step).
    """

    def __init__(self, points, friction=0.0):
        self.points = as_float_array("boundary", points, (None, 3))
        self.count = len(self.points)
        if self.count == 0:
            raise ValidationError("SPHBoundary: no boundary particles")
        if np.ndim(friction) == 0:
            self.friction, self._nu_host = float(friction), None
        else:
            nub = as_float_array("boundary_viscosity", friction, (self.count,))
            self.friction, self._nu_host = float(nub.max(initial=0.0)), nub.astype(np.float32)
        self.moving = False
        self.x = self.v = self.psi = self.nu = self.grid = None

    def bind(self, h: float, scale: float, kind: int, device) -> None:
        """Allocate the device arrays and compute every volume: ``h`` the support radius
        (m), ``scale = gamma rho0`` (kg/m^3), ``kind`` the smoothing kernel's id."""
        self.h, self.scale, self.kind = h, scale, kind
        nb = self.count
        self.x = wp.array(self.points, dtype=wp.vec3, device=device)
        self._x_host = self.x.numpy()  # where move() last put them (float32, as on the device)
        bd = max(8, int(round(nb ** (1 / 3))))
        self.grid = wp.HashGrid(bd, bd, bd, device=device)
        self.grid.build(self.x, h)  # static until something moves them
        self.v = wp.zeros(nb, dtype=wp.vec3, device=device)
        self.psi = wp.zeros(nb, dtype=float, device=device)
        nub = self._nu_host if self._nu_host is not None else np.full(nb, self.friction, np.float32)
        self.nu = wp.array(nub, dtype=float, device=device)
        self.update_volumes()

    def update_volumes(self, first: int = 0, count: int | None = None) -> None:
        """Recompute the volumes ``psi_b = gamma rho0 / sum_k W_bk`` (Akinci 2012 eq. 4) of
        particles ``first .. first + count`` (default all) from every boundary particle
        where it stands now (SPlisHSPlasH recomputes its moving bodies' volumes each step)."""
        count = self.count - first if count is None else int(count)
        if count <= 0:
            return
        parallel.launch(
            K.boundary_volume,
            count,
            [self.grid.id, self.x, self.h, self.scale, self.kind, int(first), self.psi],
            self.x.device,
            cost_ns=COST_BOUNDARY_NS,
        )

    def refresh(self, first: int = 0, count: int | None = None) -> None:
        """After ``x`` (and ``v``) of particles ``first .. first + count`` were written in
        place on the device: rebuild the grid, recompute those volumes, and mark the
        boundary as moving."""
        self.moving = True
        self.grid.build(self.x, self.h)
        self.update_volumes(first, count)

    def move(self, positions, velocities=None) -> None:
        """Move the particles to ``positions`` (m) with ``velocities`` (m/s, default 0), each
        ``[N, 3]``. The grid is rebuilt and the volumes of the particles that moved (the
        index range from the first to the last of them) are recomputed where they now
        stand; the others keep theirs, as SPlisHSPlasH's static walls do."""
        self.moving = True
        nb = self.count
        x = as_float_array("boundary positions", positions, (nb, 3)).astype(np.float32)
        moved = np.flatnonzero(np.any(x != self._x_host, axis=1))
        self._x_host = x
        self.x.assign(x)
        if velocities is None:
            self.v.zero_()
        else:
            self.v.assign(as_float_array("boundary velocities", velocities, (nb, 3)).astype(np.float32))
        self.grid.build(self.x, self.h)
        if len(moved):
            self.update_volumes(int(moved[0]), int(moved[-1] - moved[0]) + 1)
