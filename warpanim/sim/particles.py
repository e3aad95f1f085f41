"""Particle systems: static :class:`ParticleModel`, changing :class:`ParticleState`,
and the :class:`ParticleSystem` that runs the course's Newtonian loop.

Each step (CSE169 review, "Particle systems"): clear forces, run every
emitter, apply every :class:`~warpanim.sim.forces.Force`, integrate, apply
every :class:`~warpanim.sim.constraints.Constraint`, then age particles and
check the result for NaN/inf. Units are SI; Y is up.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device import resolve_device
from ..errors import SimulationError
from ..validate import as_float_array, check_positive, check_scalar, check_shape
from ..kernels import particles as K
from .integrators import make_integrator


class ParticleModel:
    """Static per-particle data on the device.

    Attributes (Warp arrays of length ``count``):
        mass: kg, always > 0.
        inv_mass: 1/kg, 0 for pinned particles (they ignore forces).
        radius: m, used by contacts and as the default drag cross-section.
    """

    def __init__(self, mass: np.ndarray, radius: np.ndarray, pinned: np.ndarray, device):
        self.count = int(mass.shape[0])
        self.device = device
        inv = np.where(pinned, 0.0, 1.0 / mass)
        self.mass = wp.array(mass, dtype=float, device=device)
        self.inv_mass = wp.array(inv, dtype=float, device=device)
        self.radius = wp.array(radius, dtype=float, device=device)
        self.mass_host = mass.astype(np.float64)
        self.radius_host = radius.astype(np.float64)


class ParticleState:
    """Changing per-particle data: position x (m), velocity v (m/s), force f (N),
    alive flag, age (s) and lifetime (s, 0 = forever)."""

    def __init__(self, x, v, alive, lifetime, device):
        n = x.shape[0]
        self.device = device
        self.x = wp.array(x, dtype=wp.vec3, device=device)
        self.v = wp.array(v, dtype=wp.vec3, device=device)
        self.f = wp.zeros(n, dtype=wp.vec3, device=device)
        self.alive = wp.array(alive.astype(np.int32), dtype=wp.int32, device=device)
        self.age = wp.zeros(n, dtype=float, device=device)
        self.lifetime = wp.array(lifetime, dtype=float, device=device)

    _fields = ("x", "v", "f", "alive", "age", "lifetime")

    def copy(self) -> "ParticleState":
        """A deep copy on the same device (for rewind and comparison)."""
        out = object.__new__(ParticleState)
        out.device = self.device
        for name in self._fields:
            setattr(out, name, wp.clone(getattr(self, name)))
        return out

    def assign(self, other: "ParticleState") -> None:
        """Copy ``other``'s values into this state's arrays in place (keeps graphs valid)."""
        for name in self._fields:
            wp.copy(getattr(self, name), getattr(other, name))


class ParticleSystem:
    """N particles on one Warp device with forces, constraints and emitters.

    Args:
        positions: ``[N, 3]`` m.
        velocities: ``[N, 3]`` m/s (default zero).
        mass: kg, scalar or ``[N]``, every entry > 0.
        radius: m, scalar or ``[N]``, >= 0.
        pinned: bool ``[N]``; pinned particles keep their velocity (use zero).
        alive: bool scalar or ``[N]``; dead slots wait for an emitter.
        lifetime: s, scalar or ``[N]``; 0 means the particle never expires.
        integrator: ``"symplectic"`` (default) or ``"euler"`` (forward).
        device: Warp device; default ``cuda:0`` when present, else ``cpu``.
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
        integrator: str = "symplectic",
        device=None,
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
        live = np.broadcast_to(np.asarray(alive, dtype=bool), (n,)) if np.ndim(alive) == 0 else np.asarray(alive, dtype=bool)
        check_shape("alive", live, (n,))

        self.device = resolve_device(device)
        self.model = ParticleModel(m, r, pin, self.device)
        self.state = ParticleState(x, v, live, life, self.device)
        self.integrator = make_integrator(integrator)
        self.forces: list = []
        self.constraints: list = []
        self.emitters: list = []
        self.status = wp.array([0, K.NO_FAULT, K.NO_FAULT], dtype=wp.int32, device=self.device)
        self.model.status = self.status  # the step counter, for components that move with time
        self._graphs: dict = {}
        self._pack_planes()
        self.time = 0.0  # s simulated so far (host clock; fields sample it before each frame)

    @classmethod
    def empty(cls, capacity: int, mass=1.0, radius=0.01, **kwargs) -> "ParticleSystem":
        """A system of ``capacity`` dead slots, to be filled by emitters."""
        capacity = int(check_scalar("capacity", capacity, positive=True))
        return cls(np.zeros((capacity, 3)), mass=mass, radius=radius, alive=False, **kwargs)

    @property
    def count(self) -> int:
        return self.model.count

    # -- composition -----------------------------------------------------------
    def add_force(self, force):
        """Append a force; returns it. Invalidates captured graphs."""
        force.bind(self.model, self.state)
        self.forces.append(force)
        self._graphs.clear()
        return force

    def add_constraint(self, constraint):
        """Append a constraint (applied after integration, in order); returns it."""
        constraint.bind(self.model, self.state)
        self.constraints.append(constraint)
        self._graphs.clear()
        self._pack_planes()
        return constraint

    def set_integrator(self, integrator):
        """Replace the integrator (``"symplectic"``, ``"euler"``, or an object such as
        :class:`~warpanim.sim.implicit.ImplicitEuler`); returns it. Invalidates graphs."""
        if isinstance(integrator, str):
            integrator = make_integrator(integrator)
        bind = getattr(integrator, "bind", None)
        if bind is not None:
            bind(self.model, self.state)
        self.integrator = integrator
        self._graphs.clear()
        return integrator

    def add_emitter(self, emitter):
        """Append an emitter (run before forces each step); returns it."""
        emitter.bind(self, self.step_count)
        self.emitters.append(emitter)
        self._graphs.clear()
        return emitter

    # -- stepping --------------------------------------------------------------
    @property
    def step_count(self) -> int:
        """Steps taken so far (reads the device counter)."""
        return int(self.status.numpy()[0])

    def _prepare(self, dt: float) -> None:
        for e in self.emitters:
            e.prepare(dt, lambda: self.step_count)

    def _launch_step(self, dt: float) -> None:
        """One step: clear forces (fused with gravity when it comes first), emit, forces,
        integrate fused with ageing and the NaN check, then constraints.

        The NaN check sees the integrated state; contacts only move finite
        particles to finite places, so a fault is still caught at its step.
        """
        from .forces import Gravity

        m, s, dev = self.model, self.state, self.device
        forces = self.forces
        if forces and type(forces[0]) is Gravity:
            wp.launch(K.clear_forces_gravity, m.count, inputs=[s.f, self.status, m.mass, s.alive, forces[0].g], device=dev)
            forces = forces[1:]
        else:
            wp.launch(K.clear_forces, m.count, inputs=[s.f, self.status], device=dev)
        for e in self.emitters:
            e.apply(m, s, self.status)
        for force in forces:
            force.apply(m, s)
        fused = self._fused
        self.integrator.apply(m, s, dt, self.status, fused)
        for c in self.constraints[fused.count :]:
            c.apply(m, s, dt)

    def _pack_planes(self) -> None:
        """Pack the leading :class:`Plane` constraints for the integrator kernel, which
        resolves them in the integrating thread (later constraints keep their order).
        Done when constraints are added, outside any graph capture; a plane's parameters
        are read then."""
        from .constraints import Plane
        from .integrators import FusedPlanes

        lead = []
        for c in self.constraints:
            if not isinstance(c, Plane):
                break
            lead.append(c)
        self._fused = FusedPlanes(lead, self.device) if lead else FusedPlanes.none(self.device)

    def _kernels(self):
        ks = [K.clear_forces, K.clear_forces_gravity, self.integrator.kernel]
        for part in (*self.emitters, *self.forces, *self.constraints):
            ks.append(part.kernel)
        return ks

    def step(self, dt: float) -> None:
        """Advance one step of ``dt`` seconds (no graph) and check for NaN."""
        dt = check_scalar("dt", dt, positive=True)
        self._prepare(dt)
        self._launch_step(dt)
        self.time += dt
        self.check()

    def advance(self, dt: float, substeps: int = 1, graph: bool = True) -> None:
        """Advance ``substeps`` steps of ``dt / substeps`` each, then check once.

        With ``graph`` the fixed step sequence is captured once per
        ``(dt, substeps)`` in a Warp graph and replayed, which removes the
        per-launch overhead on the CPU as on CUDA.
        """
        dt = check_scalar("dt", dt, positive=True)
        substeps = int(check_scalar("substeps", substeps, positive=True))
        h = dt / substeps
        self._prepare(h)
        for part in (*self.forces, *self.constraints):
            hook = getattr(part, "before_frame", None)
            if hook is not None:
                hook(self.time, self.state)
        graph = graph and all(getattr(p, "graph_safe", True) for p in (*self.forces, *self.constraints))
        if not graph:
            for _ in range(substeps):
                self._launch_step(h)
        else:
            key = (h, substeps)
            g = self._graphs.get(key)
            if g is None:
                for k in self._kernels():
                    wp.load_module(k.module.name, device=self.device)
                with wp.ScopedCapture(device=self.device, force_module_load=False) as cap:
                    for _ in range(substeps):
                        self._launch_step(h)
                g = self._graphs[key] = cap.graph
            wp.capture_launch(g)
        self.time += dt
        self.check()

    def check(self) -> None:
        """Raise :class:`SimulationError` if any step so far went non-finite."""
        st = self.status.numpy()
        if st[1] != K.NO_FAULT:
            step, idx = int(st[1]), int(st[2])
            x = self.state.x.numpy()[idx]
            v = self.state.v.numpy()[idx]
            raise SimulationError(
                f"simulation went non-finite at step {step}: particle {idx} has x={x.tolist()} v={v.tolist()}",
                step=step,
                index=idx,
            )

    # -- host views ------------------------------------------------------------
    def positions(self) -> np.ndarray:
        return self.state.x.numpy()

    def velocities(self) -> np.ndarray:
        return self.state.v.numpy()

    def alive_mask(self) -> np.ndarray:
        return self.state.alive.numpy().astype(bool)
