"""The simulation core every simulator shares: Model / State / Solver, forces and
constraints with one signature each, and the :class:`System` that runs them.

The shape is Newton's (``newton/_src/sim/state.py``, ``solver_*.py``) fitted to the
course's general Newtonian loop (CSE169 review, "Particle systems")::

    step(dt): solver.begin_step  (clear accumulators, fused force, step counter)
              each Source.apply(model, state, dt)        emitters
              each Force.apply(model, state)             accumulate into state.f
              solver.step(model, state, dt)              integrate (+ fused constraints)
              each Constraint.apply(model, state, dt)    contacts, projections

- A **Model** holds what does not change during a run: masses, topology, rest
  shapes, parameters. It is built once and checked once.
- A **State** holds everything that changes: positions, velocities, forces,
  the step counter and fault flags (``status``), the simulated time, and every
  array a component registers (emitter cursors, collider poses, neighbour
  lists, warm starts). :meth:`State.copy` and :meth:`State.assign` cover all of
  it, so a state copied and assigned back replays bit-identically on the CPU.
- A **Solver** advances a state in place: ``step(model, state, dt)``. In place
  rather than Newton's ``state_in -> state_out`` because a captured graph
  replays on fixed buffers, and on the CPU a second state doubles the memory
  traffic of the cheapest steps; :meth:`State.copy` gives the two-state form
  when a caller wants it.
- **Forces**, **Constraints** and **Sources** (emitters) are small objects, one
  kernel launch each. Fusing is declared, never type-tested: a force with
  ``fuse_into_clear = True`` may be folded into the solver's clear pass when it
  leads the force list, and constraints with ``fuse_into_integrator = True``
  at the head of the list may run inside the solver's integration thread.

Rigid bodies and grid fluids plug into the same slots: a body model (mass,
inertia, shapes) with a state holding ``x, q, P, L`` and ``f, tau``, a solver
whose ``begin_step`` clears ``f, tau`` and whose ``step`` integrates them;
gravity and drag are :class:`Force` objects over the body arrays, contacts are
:class:`Constraint` objects. A grid fluid is a model (grid shape, spacing,
solid cells) with a state of velocity and scalar fields and a solver whose
``step`` is advect, add forces, diffuse, project. Coupling between models goes
through named fields of the states, never through another object's private
attributes.
"""

from __future__ import annotations

import abc

import numpy as np
import warp as wp

from .. import parallel
from ..device import active_tape
from ..errors import GradientError, SimulationError, ValidationError
from ..validate import check_scalar

NO_FAULT = 2147483647  # status[1], status[2] while no step has gone non-finite


class State:
    """Everything of a system that changes, as named Warp arrays plus the host clock.

    Every system's state has ``status`` (int32 ``[3]``: steps taken, first
    non-finite step, its first bad element; :data:`NO_FAULT` while clean) and
    ``time`` (s simulated, a host float) and ``host`` (a dict of small host-side
    values). Components register more with :meth:`add`; :meth:`copy` and
    :meth:`assign` cover every registered array, ``time`` and ``host``.
    """

    def __init__(self, device):
        self.device = device
        self.time = 0.0
        self.host: dict = {}  # small host-side values that change (e.g. the step size an emitter last set)
        self._names: list[str] = []
        self.layout = 0  # bumped when an array is replaced (captured graphs must be redone)
        self.add("status", wp.array([0, NO_FAULT, NO_FAULT], dtype=wp.int32, device=device))

    def add(self, name: str, array: wp.array) -> wp.array:
        """Register ``array`` as changing data under ``name`` (an attribute); returns it."""
        if name in self._names:
            raise ValidationError(f"State: a field named {name!r} exists already")
        if not name.isidentifier():
            raise ValidationError(f"State: field name {name!r} is not an identifier")
        self._names.append(name)
        setattr(self, name, array)
        return array

    def unique_name(self, stem: str) -> str:
        """``stem0``, ``stem1``, ...: the first not yet registered (for components' fields)."""
        k = 0
        while any(n.startswith(f"{stem}{k}_") for n in self._names):
            k += 1
        return f"{stem}{k}_"

    def replace(self, name: str, array: wp.array) -> None:
        """Swap a registered field for a new array (e.g. a neighbour list that grew)."""
        if name not in self._names:
            raise ValidationError(f"State: no field named {name!r}")
        setattr(self, name, array)
        self.layout += 1

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self._names)

    def copy(self, record: bool = True) -> "State":
        """A deep copy on the same device (rewind, comparison, the two-state step form).

        With ``record=False`` the copy is not recorded on an active ``wp.Tape``: its arrays
        are leaves whose ``.grad`` (zeroed, as requested by ``requires_grad``) a backward
        pass fills and keeps (what :meth:`System.rollout` gives as ``states[0]``)."""
        out = object.__new__(type(self))
        out.__dict__.update({k: v for k, v in self.__dict__.items() if k not in self._names})
        out._names = list(self._names)
        out.host = dict(self.host)
        for name in self._names:
            a = getattr(self, name)
            if record:
                b = wp.clone(a)
            else:
                b = wp.clone(a, requires_grad=False)
                b.requires_grad = a.requires_grad
            setattr(out, name, b)
        return out

    def assign(self, other: "State") -> None:
        """Copy every field of ``other`` into this state in place (keeps captured graphs valid
        while shapes match; a field whose shape changed is replaced)."""
        if list(other._names) != list(self._names):
            raise ValidationError(f"State.assign: fields differ ({self._names} vs {other._names})")
        for name in self._names:
            mine, theirs = getattr(self, name), getattr(other, name)
            if mine.shape == theirs.shape and mine.dtype == theirs.dtype:
                wp.copy(mine, theirs)
            else:
                self.replace(name, wp.clone(theirs))
        self.time = other.time
        self.host = dict(other.host)

    @property
    def step_count(self) -> int:
        """Steps taken so far (a device read)."""
        return int(self.status.numpy()[0])

    def fork(self, fresh: dict) -> "State":
        """A new state sharing every array of this one except those in ``fresh``
        (``name: array``), which replace them: the next state of a rollout, where
        what a step does not change (lifetimes, ids) is stored once."""
        out = object.__new__(type(self))
        out.__dict__.update({k: v for k, v in self.__dict__.items() if k not in self._names})
        out._names = list(self._names)
        out.host = dict(self.host)
        for name in self._names:
            setattr(out, name, fresh[name] if name in fresh else getattr(self, name))
        return out


class Model:
    """Static data of one simulated kind on one device (see the module docstring).

    Subclasses add their arrays and implement :meth:`describe` for error messages.
    """

    device = None
    count = 0
    #: what this model simulates ("particles": particles, cloth, hair and SPH fluids;
    #: "bodies": rigid bodies; "grid": grid fluids); components name the kinds they act on
    kind = "model"

    def shared_components(self) -> dict:
        """This model's own classes for the shared ideas (``{"gravity": ..., "drag": ...}``);
        subclasses import them here, on first use, so that the core imports no domain."""
        return {}

    def implement(self, component: "Component") -> "Component":
        """The component this model runs for ``component``: itself, or, for a shared idea
        written for another kind of model (``component.shared``: "gravity", "drag"), this
        model's own class of it from :meth:`shared_components`, built from
        ``component.shared_params()``. Unknown pairings are refused by :meth:`System._adopt`
        with one line naming what the component acts on."""
        if component.shared and component.acts_on is not None and self.kind not in component.acts_on:
            cls = self.shared_components().get(component.shared)
            if cls is not None:
                return cls(**component.shared_params())
        return component

    def describe(self, state: State, index: int) -> str:
        """What element ``index`` of ``state`` holds, for a non-finite-step error."""
        return f"element {index}"


class Component:
    """What forces, constraints, sources and solvers share.

    ``bind(model, state)`` runs once when the component joins a system (check
    arrays there, register changing data with ``state.add``); ``before_frame``
    runs on the host before each ``advance`` (outside captured graphs: sample a
    wind field, rebase a cursor). ``graph_safe = False`` makes the system step
    without graph capture (a component that rebuilds a hash grid, or reads the
    device to decide).
    """

    graph_safe = True
    kernel = None
    #: whether :meth:`System.rollout` can run this component (a two-state form a tape
    #: replays with a correct adjoint); see :meth:`Force.apply_rollout`
    differentiable = False
    #: model kinds (:attr:`Model.kind`) this component acts on; None: any
    acts_on: tuple[str, ...] | None = None
    #: a shared idea other models implement too ("gravity", "drag"); see :meth:`Model.implement`
    shared: str | None = None
    #: the component a system actually runs for this one (itself, or the model's implementation)
    bound = None

    def shared_params(self) -> dict:
        """The parameters another model's implementation of :attr:`shared` is built from."""
        return {}

    def hint(self, kind: str) -> str:
        """What to use instead on a model of ``kind`` (appended to the refusal), or ''."""
        return ""

    def bind(self, model: Model, state: State) -> None:
        self.device = model.device

    def before_frame(self, model: Model, state: State, dt: float) -> None:
        """Host work before a frame of steps of ``dt`` s (default: none)."""

    def kernels(self) -> list:
        """Kernels this component launches (loaded before a graph capture)."""
        return [self.kernel] if self.kernel is not None else []


class Force(Component, abc.ABC):
    """A force: ``apply(model, state)`` accumulates into the state's force arrays.

    ``fuse_into_clear = True`` declares that the solver may fold this force
    into its clear pass when it comes first (its :meth:`fused_value` is then
    handed to the solver and :meth:`apply` is not called).
    """

    fuse_into_clear = False

    @abc.abstractmethod
    def apply(self, model: Model, state: State) -> None:
        """Subclasses launch their kernel(s) here."""

    def apply_rollout(self, model: Model, state_in: State, state_out: State) -> None:
        """Accumulate the force at ``state_in`` into ``state_out``'s (zeroed) force arrays
        with differentiable kernels; forces that set ``differentiable`` implement it."""
        raise GradientError(f"{type(self).__name__} has no differentiable form")

    def fused_value(self):
        """The parameter a solver's fused clear uses (e.g. gravity's ``g``); only forces
        that set ``fuse_into_clear`` are asked."""
        raise TypeError(f"{type(self).__name__} does not declare fuse_into_clear")


class Constraint(Component, abc.ABC):
    """A constraint: ``apply(model, state, dt)`` after integration (contacts, projections).

    ``fuse_into_integrator = True`` declares that leading constraints of this
    kind may run inside the solver's integration thread; :meth:`fused_row`
    gives their packed parameters.
    """

    fuse_into_integrator = False

    @abc.abstractmethod
    def apply(self, model: Model, state: State, dt: float) -> None:
        """Subclasses launch their kernel(s) here."""

    def fused_row(self):
        """Packed parameters for the integrator; only constraints that set
        ``fuse_into_integrator`` are asked."""
        raise TypeError(f"{type(self).__name__} does not declare fuse_into_integrator")


class Source(Component, abc.ABC):
    """A source (an emitter): ``apply(model, state, dt)`` before the forces each step."""

    @abc.abstractmethod
    def apply(self, model: Model, state: State, dt: float) -> None:
        """Subclasses launch their kernel(s) here."""


class Solver(Component, abc.ABC):
    """Advances a state in place by one step.

    ``begin_step(model, state)`` clears the accumulators (with the fused force,
    if any) and advances ``state.status[0]``; ``step(model, state, dt)``
    integrates (with the fused constraints), flags the first non-finite element
    in ``state.status`` and leaves the state at ``t + dt``. ``configure`` is
    called when the composition changes, outside any capture.
    """

    def configure(self, model: Model, fused_force, fused_constraints: list) -> None:
        self.fused_force = fused_force
        self.fused_constraints = list(fused_constraints)

    @abc.abstractmethod
    def begin_step(self, model: Model, state: State) -> None:
        """Subclasses launch their kernel(s) here."""

    @abc.abstractmethod
    def step(self, model: Model, state: State, dt: float) -> None:
        """Subclasses launch their kernel(s) here."""

    def accepts_fused_clear(self, force: Force) -> bool:
        return False

    def rollout_step(self, model: Model, forces: list, constraints: list, state_in: State, dt: float) -> State:
        """The state one step of ``dt`` after ``state_in``, written into fresh arrays with
        differentiable kernels (:meth:`System.rollout`); solvers that set ``differentiable``
        implement it and run ``constraints`` themselves (or refuse them)."""
        raise GradientError(f"{type(self).__name__} has no differentiable form")

    def accepts_fused_constraint(self, constraint: Constraint) -> bool:
        return False


class System:
    """A model, its state, a solver, and the forces, constraints and sources that act.

    The clock, graph capture and the non-finite check are written here once,
    for every simulated kind. ``advance(dt, substeps)`` captures the fixed
    sequence of ``substeps`` steps in one Warp graph per ``(dt, substeps)`` and
    replays it (CPU and CUDA), unless a component is not graph-safe.
    """

    def __init__(self, model: Model, state: State, solver: Solver):
        self.model = model
        self.state = state
        self.device = model.device
        self.forces: list[Force] = []
        self.constraints: list[Constraint] = []
        self.sources: list[Source] = []
        self._graphs: dict = {}
        self._layout = None
        self.solver = None
        self.set_solver(solver)

    # -- composition -----------------------------------------------------------
    def _recompose(self) -> None:
        s = self.solver
        lead = (
            self.forces[0]
            if self.forces and self.forces[0].fuse_into_clear and s.accepts_fused_clear(self.forces[0])
            else None
        )
        planes = []
        for c in self.constraints:
            if not (c.fuse_into_integrator and s.accepts_fused_constraint(c)):
                break
            planes.append(c)
        s.configure(self.model, lead, planes)
        self._fused_force = lead
        self._fused_count = len(planes)
        self._graphs.clear()

    def _adopt(self, component: Component, verb: str) -> Component:
        """The component to run for ``component`` on this system's model (recorded as
        ``component.bound``), or one clear error naming what it acts on."""
        impl = self.model.implement(component)
        if impl.acts_on is not None and self.model.kind not in impl.acts_on:
            raise ValidationError(
                f"{verb}: {type(component).__name__} acts on {' and '.join(impl.acts_on)}, not on this "
                f"{type(self.model).__name__} ({self.model.kind}){impl.hint(self.model.kind)}"
            )
        component.bound = impl
        return impl

    def add_force(self, force: Force) -> Force:
        """Append a force; returns the force that runs (``force`` itself, or this model's
        implementation of a shared force such as :class:`~warpanim.sim.particles.forces.Gravity`
        on rigid bodies). Invalidates captured graphs."""
        if not isinstance(force, Force):
            raise ValidationError(f"add_force: {type(force).__name__} is not a Force")
        force = self._adopt(force, "add_force")
        force.bind(self.model, self.state)
        self.forces.append(force)
        self._recompose()
        return force

    def add_constraint(self, constraint: Constraint) -> Constraint:
        """Append a constraint (applied after integration, in order); returns it."""
        if not isinstance(constraint, Constraint):
            if isinstance(constraint, Component):
                self._adopt(constraint, "add_constraint")  # a component of another kind: name what it acts on
            raise ValidationError(f"add_constraint: {type(constraint).__name__} is not a Constraint")
        constraint = self._adopt(constraint, "add_constraint")
        constraint.bind(self.model, self.state)
        self.constraints.append(constraint)
        self._recompose()
        return constraint

    def add_source(self, source: Source) -> Source:
        """Append a source (an emitter; run before the forces each step); returns it."""
        if not isinstance(source, Source):
            raise ValidationError(f"add_source: {type(source).__name__} is not a Source")
        source.bind(self.model, self.state)
        self.sources.append(source)
        self._graphs.clear()
        return source

    add_emitter = add_source

    def set_solver(self, solver: Solver) -> Solver:
        """Replace the solver; returns it. Invalidates captured graphs."""
        if not isinstance(solver, Solver):
            raise ValidationError(f"set_solver: {type(solver).__name__} is not a Solver")
        solver.bind(self.model, self.state)
        self.solver = solver
        self._recompose()
        return solver

    @property
    def emitters(self) -> list:
        return self.sources

    @property
    def time(self) -> float:
        """Seconds simulated so far (the state's clock)."""
        return self.state.time

    @property
    def step_count(self) -> int:
        """Steps taken so far (reads the device counter)."""
        return self.state.step_count

    @property
    def components(self) -> list[Component]:
        return [*self.sources, *self.forces, *self.constraints, self.solver]

    # -- stepping --------------------------------------------------------------
    def _launch_step(self, dt: float) -> None:
        m, s = self.model, self.state
        self.solver.begin_step(m, s)
        for src in self.sources:
            src.apply(m, s, dt)
        for f in self.forces[1 if self._fused_force is not None else 0 :]:
            f.apply(m, s)
        self.solver.step(m, s, dt)
        for c in self.constraints[self._fused_count :]:
            c.apply(m, s, dt)

    def _before_frame(self, h: float) -> None:
        for c in self.components:
            c.before_frame(self.model, self.state, h)

    def _refuse_tape(self, verb: str) -> None:
        """In-place steps have no adjoint: recording them on a tape would give zero or wrong
        gradients, so a system built with ``requires_grad`` refuses while a tape records."""
        if getattr(self.model, "requires_grad", False) and active_tape() is not None:
            raise GradientError(
                f"{verb}: steps in place, which a wp.Tape cannot run backwards; "
                "record system.rollout(dt, steps) instead"
            )

    def rollout(self, dt: float, steps: int) -> list:
        """Run ``steps`` steps of ``dt`` s, each into a new state; returns the list of states.

        ``states[0]`` is a copy of :attr:`state` at the call and ``states[k]`` the state
        after k steps (``states[k].f`` holds the forces that step k used); no step
        overwrites an array an earlier one wrote, so a ``wp.Tape`` recording the call
        replays it backwards: after ``tape.backward(loss)`` (or
        ``tape.backward(grads={states[-1].x: g})``) ``states[0].x.grad`` and
        ``states[0].v.grad`` hold the gradients, as do the arrays of differentiable
        parameters (a spring's ``ks``, ``kd``, ``rest_length``; a drag's ``cd_array``,
        ``wind``) when the system was built with ``requires_grad=True``.

        :attr:`state` is left unchanged (``system.state.assign(states[-1])`` continues from
        the end). The launches are plain ``wp.launch`` (not split over CPU threads, not
        captured), so a rollout runs slower than :meth:`advance`. Every component must be
        ``differentiable`` (gravity, drag, spring-dampers, planes and the ground with the
        symplectic or forward Euler solver for particles); any other raises
        :class:`~warpanim.errors.GradientError` rather than give a wrong gradient.

        Memory per stored step, for N particles (measured by ``tests/sim/test_rollout.py``):
        ``x, v, f`` (36 B), ``alive`` and ``age`` (8 B) and, with ``requires_grad``, the
        gradients of ``x, v, f`` (36 B): 44 B per particle a step without gradients, 80 B
        with them (80 MB a step for 1M particles); lifetimes and ids are shared. For long
        rollouts :meth:`rollout_gradient` stores every k-th state and recomputes between.
        """
        dt = check_scalar("dt", dt, positive=True)
        steps = check_substeps(steps)
        self._check_differentiable()
        states = [self.state.copy(record=False)]
        self._rollout_from(states, dt, steps)
        return states

    def _check_differentiable(self) -> None:
        bad = [c for c in self.components if not c.differentiable]
        if bad:
            names = ", ".join(type(c).__name__ for c in bad)
            raise GradientError(
                f"rollout: {names} has no differentiable two-state form; "
                "differentiable are Gravity, Drag, SpringDampers, AeroTriangles (constant wind), "
                "Plane and Ground with the symplectic or forward Euler solver"
            )

    def _rollout_from(self, states: list, dt: float, steps: int) -> None:
        """Append ``steps`` states after ``states[-1]`` (in place) and check them."""
        for _ in range(steps):
            states.append(self.solver.rollout_step(self.model, self.forces, self.constraints, states[-1], dt))
        if hasattr(states[-1], "x") and hasattr(states[-1], "v"):
            self._check_rollout(states)

    def rollout_gradient(self, dt: float, steps: int, seed, every: int = 16):
        """A rollout's gradient in bounded memory: store every ``every``-th state, recompute between.

        Runs ``steps`` steps of ``dt`` s from :attr:`state` (left unchanged) without a tape,
        keeping a copy of every ``every``-th state; then ``seed(final)`` gives the loss's
        gradient with respect to the final state's positions and velocities (``(g_x, g_v)``,
        ``[N, 3]`` numpy or Warp arrays, either may be None), and the segments are re-run on
        a tape one at a time, last first, each seeded with the adjoint of the next (as
        Warp's ``example_fluid_checkpoint``). Returns ``(final, start)``: the final state and
        the start state, whose ``x.grad`` and ``v.grad`` hold the gradients;
        differentiable parameters (``ks``, ``cd_array``, ...) accumulate theirs as under
        :meth:`rollout`. Same gradients as a taped :meth:`rollout` (the same kernels, the
        same order), for ``steps / every`` stored states of 44 B a particle plus one
        segment of ``every`` taped steps (80 B each) instead of ``steps`` taped steps.
        """
        dt = check_scalar("dt", dt, positive=True)
        steps = check_substeps(steps)
        every = check_substeps(every)
        self._check_differentiable()
        if not getattr(self.model, "requires_grad", False):
            raise GradientError("rollout_gradient: build the system with requires_grad=True")
        dev = self.device
        cur = self.state.copy(record=False)
        marks = [cur]
        done = 0
        while done < steps:
            k = min(every, steps - done)
            seg = [marks[-1]]
            self._rollout_from(seg, dt, k)
            done += k
            marks.append(seg[-1])
            del seg
        for mark in marks[:-1]:
            _drop_grads(mark)  # a stored state keeps no gradient buffers until its segment is re-run
        final = marks[-1]
        gx, gv = seed(final)
        adj = [
            None
            if g is None
            else (g if isinstance(g, wp.array) else wp.array(np.asarray(g, np.float32), dtype=wp.vec3, device=dev))
            for g in (gx, gv)
        ]
        for p in self._parameter_arrays():
            p.grad.zero_()
        for m in range(len(marks) - 2, -1, -1):
            start = marks[m]
            _keep_grads(start, self.model)
            k = min(every, steps - m * every)
            seg = [start]
            with wp.Tape() as tape:
                self._rollout_from(seg, dt, k)
            grads = {}
            if adj[0] is not None:
                grads[seg[-1].x] = wp.clone(adj[0])
            if adj[1] is not None:
                grads[seg[-1].v] = wp.clone(adj[1])
            tape.backward(grads=grads)  # (no tape.reset(): it would zero the gradients just made)
            adj = [start.x.grad, start.v.grad]
            del tape, seg
        return final, marks[0]

    def _parameter_arrays(self) -> list:
        """The components' arrays with gradients (a spring's ``ks``, a drag's ``cd_array`` ...)."""
        out = []
        for c in self.components:
            for a in vars(c).values():
                if isinstance(a, wp.array) and a.requires_grad and a.grad is not None:
                    out.append(a)
        return out

    def _check_rollout(self, states: list) -> None:
        """Raise :class:`SimulationError` naming the first non-finite step of a rollout."""

        def bad(s):
            x, v = s.x.numpy(), s.v.numpy()
            ok = np.isfinite(x).all(axis=1) & np.isfinite(v).all(axis=1)
            return np.flatnonzero(~ok)

        if not len(bad(states[-1])):
            return
        for k, s in enumerate(states):
            idx = bad(s)
            if len(idx):
                raise SimulationError(
                    f"rollout went non-finite at step {k - 1}: {self.model.describe(s, int(idx[0]))}",
                    step=k - 1,
                    index=int(idx[0]),
                )

    def step(self, dt: float) -> None:
        """Advance one step of ``dt`` seconds (no graph) and check for non-finite values."""
        self._refuse_tape("step")
        dt = check_scalar("dt", dt, positive=True)
        self._before_frame(dt)
        self._launch_step(dt)
        self.state.time += dt
        self.check()

    def advance(self, dt: float, substeps: int = 1, graph: bool = True) -> None:
        """Advance ``substeps`` steps of ``dt / substeps`` each, then check once.

        With ``graph`` the step sequence is captured once per ``(dt, substeps)``
        in a Warp graph and replayed, which removes the per-launch cost on the
        CPU as on CUDA; a component with ``graph_safe = False`` turns it off.
        """
        self._refuse_tape("advance")
        dt = check_scalar("dt", dt, positive=True)
        substeps = check_substeps(substeps)
        h = dt / substeps
        self._before_frame(h)
        comps = self.components
        if not (graph and all(c.graph_safe for c in comps)):
            for _ in range(substeps):
                self._launch_step(h)
        else:
            if self._layout != self.state.layout:
                self._graphs.clear()
                self._layout = self.state.layout
            key = (h, substeps, parallel.threads())
            g = self._graphs.get(key)
            if g is None:
                for c in comps:
                    for k in c.kernels():
                        wp.load_module(k.module.name, device=self.device)
                with parallel.ScopedCapture(device=self.device, force_module_load=False) as cap:
                    for _ in range(substeps):
                        self._launch_step(h)
                g = self._graphs[key] = cap.graph
            parallel.capture_launch(g)
        self.state.time += dt
        self.check()

    def check(self) -> None:
        """Raise :class:`SimulationError` naming the step and element if any step went non-finite."""
        st = self.state.status.numpy()
        if st[1] != NO_FAULT:
            step, idx = int(st[1]), int(st[2])
            raise SimulationError(
                f"simulation went non-finite at step {step}: {self.model.describe(self.state, idx)}",
                step=step,
                index=idx,
            )


def _drop_grads(state: State) -> None:
    for name in state.fields:
        a = getattr(state, name)
        if a.requires_grad:
            a.requires_grad = False


def _keep_grads(state: State, model: Model) -> None:
    """Zeroed gradients on the positions and velocities of ``state`` (a segment's start)."""
    if getattr(model, "requires_grad", False):
        for name in ("x", "v"):
            a = getattr(state, name)
            if a.requires_grad:
                a.grad.zero_()
            else:
                a.requires_grad = True


def host_copy(a: wp.array) -> np.ndarray:
    """A numpy copy of ``a`` on the host, in ``a``'s own dtype, that later steps leave alone.

    This is what every system's ``positions()``/``velocities()`` return. On a CUDA
    device :meth:`wp.array.numpy` already copies to the host, so that is all it costs;
    on the CPU that call aliases the state, so the copy is made here (measured: 0.14 ms
    a frame for 108k cloth particles, 0.6% of the capes scene's 22 ms USD write). The
    live view stays ``system.state.x.numpy()`` (CPU) for those who want it.
    """
    host = a.numpy()
    return host.copy() if a.device.is_cpu else host


def check_substeps(substeps) -> int:
    """``substeps`` as an int >= 1; refuses 0, 0.5, NaN, True and non-numbers (a fraction would
    divide the step by zero or silently round)."""
    if isinstance(substeps, (bool, np.bool_)) or not isinstance(substeps, (int, float, np.integer, np.floating)):
        raise ValidationError(f"substeps: expected an integer >= 1, got {substeps!r}")
    if isinstance(substeps, (int, np.integer)):
        n = int(substeps)
    else:
        v = check_scalar("substeps", substeps)
        if v != int(v):
            raise ValidationError(f"substeps: expected an integer >= 1, got {substeps!r}")
        n = int(v)
    if n < 1:
        raise ValidationError(f"substeps: must be >= 1, got {n}")
    return n


def as_bool_array(name: str, value, n: int) -> np.ndarray:
    """A bool ``[n]`` array from a scalar or a length-n sequence."""
    a = np.asarray(value, dtype=bool)
    if a.ndim == 0:
        return np.full(n, bool(a))
    if a.shape != (n,):
        raise ValidationError(f"{name}: expected shape ({n},), got {a.shape}")
    return a
