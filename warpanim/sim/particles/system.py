"""Particle systems: static :class:`ParticleModel`, changing :class:`ParticleState`,
and :class:`ParticleSystem`, the :class:`~warpanim.sim.core.System` built for them.

Each step (CSE169 review, "Particle systems"): clear forces, run every
emitter, apply every :class:`~warpanim.sim.core.Force`, integrate, apply
every :class:`~warpanim.sim.core.Constraint`; ageing and the NaN check are
fused into the integration. Units are SI; Y is up.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...device import resolve_device
from ...validate import as_float_array, check_positive, check_scalar, check_shape
from ..core import Model, Solver, State, System, as_bool_array, host_copy
from .integrators import make_integrator


class ParticleModel(Model):
    """Static per-particle data on the device.

    Attributes (Warp arrays of length ``count``):
        mass: kg, always > 0.
        inv_mass: 1/kg, 0 for pinned particles (they ignore forces).
        radius: m, used by contacts and as the default drag cross-section.
    Optional topology set by the builders: ``mesh`` (a cloth's
    :class:`~warpanim.sim.cloth.cloth.ClothMesh`), ``strands`` (hair: ``(S, P)``).
    """

    kind = "particles"

    def shared_components(self) -> dict:
        """Gravity and drag written for another model (``BodyGravity``, ``BodyDrag``) run as the
        particle forces of the same parameters."""
        from .forces import Drag, Gravity

        return {"gravity": Gravity, "drag": Drag}

    def __init__(
        self,
        mass: np.ndarray,
        radius: np.ndarray,
        pinned: np.ndarray,
        device,
        mesh=None,
        strands=None,
        requires_grad=False,
    ):
        self.count = int(mass.shape[0])
        self.device = device
        self.requires_grad = bool(requires_grad)
        inv = np.where(pinned, 0.0, 1.0 / mass)
        self.mass = wp.array(mass, dtype=float, device=device)
        self.inv_mass = wp.array(inv, dtype=float, device=device)
        self.radius = wp.array(radius, dtype=float, device=device)
        self.mass_host = mass.astype(np.float64)
        self.radius_host = radius.astype(np.float64)
        self.pinned_host = pinned.copy()
        self.mesh = mesh
        self.strands = strands

    def describe(self, state, index: int) -> str:
        x = state.x.numpy()[index]
        v = state.v.numpy()[index]
        return f"particle {index} has x={x.tolist()} v={v.tolist()}"


class ParticleState(State):
    """Changing per-particle data: position x (m), velocity v (m/s), force f (N),
    alive flag, age (s), lifetime (s, 0 = forever) and ``ids`` (int64: each
    particle's id for life; emitted particles get fresh ids, never reused; -1
    for slots that never held a particle), plus the step counter, fault flags
    and time of :class:`~warpanim.sim.core.State` and whatever components register.
    With ``requires_grad`` the arrays ``x, v, f`` carry gradients (``.grad``)."""

    def __init__(self, x, v, alive, lifetime, device, ids=None, requires_grad=False):
        super().__init__(device)
        n = x.shape[0]
        g = bool(requires_grad)
        self.add("x", wp.array(x, dtype=wp.vec3, device=device, requires_grad=g))
        self.add("v", wp.array(v, dtype=wp.vec3, device=device, requires_grad=g))
        self.add("f", wp.zeros(n, dtype=wp.vec3, device=device, requires_grad=g))
        self.add("alive", wp.array(alive.astype(np.int32), dtype=wp.int32, device=device))
        self.add("age", wp.zeros(n, dtype=float, device=device))
        self.add("lifetime", wp.array(lifetime, dtype=float, device=device))
        if ids is None:
            ids = np.where(alive, np.arange(n), -1)
        self.add("ids", wp.array(np.asarray(ids, dtype=np.int64), dtype=wp.int64, device=device))


class ParticleSystem(System):
    """N particles on one Warp device with forces, constraints and emitters.

    Args:
        positions: ``[N, 3]`` m.
        velocities: ``[N, 3]`` m/s (default zero).
        mass: kg, scalar or ``[N]``, every entry > 0.
        radius: m, scalar or ``[N]``, >= 0.
        pinned: bool ``[N]``; pinned particles keep their velocity (use zero).
        alive: bool scalar or ``[N]``; dead slots wait for an emitter.
        lifetime: s, scalar or ``[N]``; 0 means the particle never expires.
        integrator: ``"symplectic"`` (default), ``"euler"`` (forward), or a
            :class:`~warpanim.sim.core.Solver` (implicit Euler, an SPH solver).
        mesh, strands: topology kept on the model (set by the cloth and hair builders).
        device: Warp device; default ``cuda:0`` when present, else ``cpu``.
        requires_grad: allocate ``x, v, f`` (and the differentiable parameters of the
            forces added later) with gradients, for :meth:`~warpanim.sim.core.System.rollout`
            under a ``wp.Tape``; while a tape records, :meth:`advance` and :meth:`step`
            then raise :class:`~warpanim.errors.GradientError` (they step in place).
    """

    def __init__(
        self,
        positions,
        velocities=None,
        mass=1.0,
        radius=0.01,
        pinned=None,
        alive=True,
        lifetime=0.0,
        integrator="symplectic",
        device=None,
        mesh=None,
        strands=None,
        requires_grad=False,
    ):
        x = as_float_array("positions", positions, (None, 3))
        n = x.shape[0]
        v = np.zeros_like(x) if velocities is None else as_float_array("velocities", velocities, (n, 3))
        m = as_float_array("mass", mass, (n,), broadcast=True)
        check_positive("mass", m)
        r = as_float_array("radius", radius, (n,), broadcast=True)
        check_positive("radius", r, allow_zero=True)
        life = as_float_array("lifetime", lifetime, (n,), broadcast=True)
        check_positive("lifetime", life, allow_zero=True)
        pin = np.zeros(n, dtype=bool) if pinned is None else np.asarray(pinned, dtype=bool)
        check_shape("pinned", pin, (n,))
        live = as_bool_array("alive", alive, n)
        device = resolve_device(device)
        model = ParticleModel(m, r, pin, device, mesh=mesh, strands=strands, requires_grad=requires_grad)
        state = ParticleState(x, v, live, life, device, requires_grad=requires_grad)
        super().__init__(model, state, integrator if isinstance(integrator, Solver) else make_integrator(integrator))

    @classmethod
    def empty(cls, capacity: int, mass=1.0, radius=0.01, **kwargs) -> "ParticleSystem":
        """A system of ``capacity`` dead slots, to be filled by emitters."""
        capacity = int(check_scalar("capacity", capacity, positive=True))
        return cls(np.zeros((capacity, 3)), mass=mass, radius=radius, alive=False, **kwargs)

    @property
    def count(self) -> int:
        return self.model.count

    @property
    def integrator(self) -> Solver:
        """The solver (kept under the course's name for particle systems)."""
        return self.solver

    def set_integrator(self, integrator) -> Solver:
        """Replace the solver: ``"symplectic"``, ``"euler"`` or a Solver; returns it."""
        return self.set_solver(make_integrator(integrator) if isinstance(integrator, str) else integrator)

    @property
    def cloth_mesh(self):
        return self.model.mesh

    @property
    def strands(self):
        return self.model.strands

    # -- host copies -----------------------------------------------------------
    # Every system's positions()/velocities() are host copies in the stored dtype: the
    # array a caller holds does not change when the system steps (the live CPU view is
    # ``system.state.x.numpy()``). Dead slots are included; mask with alive_mask().
    def positions(self) -> np.ndarray:
        """Every slot's position, ``[N, 3]`` float32 (m, world frame): a copy."""
        return host_copy(self.state.x)

    def velocities(self) -> np.ndarray:
        """Every slot's velocity, ``[N, 3]`` float32 (m/s, world frame): a copy."""
        return host_copy(self.state.v)

    def alive_mask(self) -> np.ndarray:
        """Which slots hold a live particle, ``[N]`` bool: a copy."""
        return self.state.alive.numpy().astype(bool)

    def ids(self) -> np.ndarray:
        """Each slot's particle id, ``[N]`` int64 (-1 where no particle was ever born): a copy."""
        return host_copy(self.state.ids)
