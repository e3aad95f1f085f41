"""Animation state machines for crowds: one definition, per-character state.

(CSE169 review, "Animation state machines".) A state plays a clip, a
two-clip blend (:class:`BlendState`, weighted by a constant or by each
character's own parameter), or a nested :class:`StateMachine`. Transitions
fire on events or, for one-shot states, when the clip has played to its end
(exit time); each cross-dissolves over its own duration with smoothstep
weights. Events are queued per character and applied in order, one launch
per queued depth; a transition that is still blending can be interrupted
(the blend restarts from the state it was heading to).

Nested machines are flattened when built: a nested state's sub-states are
named ``"outer/inner"``, entering it enters its start state, and the outer
state's transitions apply from every one of its sub-states (its exit-time
transitions from sub-states that have none of their own).

All characters' poses come from one batched evaluation: four clip samples
per character (current and previous state, each possibly a blend of two
clips) mixed in one kernel. A state's clip is any
:class:`~warpanim.anim.clip.Animation`: keyframe ``Clip`` and
``BakedClip`` clips (say, read back from USD) mix in one machine.

Everything that changes per character lives in
:attr:`StateMachineInstances.state` (a :class:`StateMachineState`), which
copies and assigns back: replaying the same events from an assigned copy
gives bit-identical poses.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import warp as wp

from .. import parallel
from ..errors import ValidationError
from ..kernels.anim import statemachine as K
from ..kernels.anim.quat_blend import mix_slots_quat
from .clip import Animation, ClipSet
from .rotation_blend import SLERP_NS, rotation_layout

SM_NS = 4.0  # a state-machine kernel, per character (or per character and DOF), one core (ns)


ROTATIONS = ("dof", "quaternion")


def _check_rotation(rotation: str, what: str) -> str:
    if rotation not in ROTATIONS:
        raise ValidationError(f"{what}: rotation must be 'dof' or 'quaternion', got {rotation!r}")
    return rotation


@dataclass
class BlendState:
    """``lerp(a, b, w)`` where ``w`` is ``weight`` or, if ``weight`` is ``"param"``, each character's parameter.

    ``rotation="quaternion"`` blends each joint's rotation along the shortest arc
    (:func:`warpanim.anim.rotation_blend.slerp`) instead of its DOF values; the
    machine's instances then need the skeleton (``instantiate(..., skeleton=)``).
    """

    a: object
    b: object
    weight: object = 0.5
    rotation: str = "dof"

    def __post_init__(self):
        _check_rotation(self.rotation, "BlendState")


@dataclass
class _State:
    name: str
    motion: object
    loop: bool
    events: dict = field(default_factory=dict)  # event -> (target, duration)
    exit: tuple | None = None  # (target, duration)


class StateMachine:
    """A state graph; call :meth:`instantiate` for N characters.

    ``rotation``: how transitions cross-dissolve the previous state's pose into
    the current one: ``"dof"`` (DOF values) or ``"quaternion"`` (each joint's
    rotation along the shortest arc; :func:`warpanim.anim.rotation_blend.slerp`).
    Where any blend of a machine is ``"quaternion"``, its poses are mixed joint
    by joint (:func:`warpanim.kernels.anim.quat_blend.mix_slots_quat`) and its
    ``"dof"`` blends take the shortest arc for rotation DOFs (``lerp(wrap=...)``).
    """

    def __init__(self, events=(), rotation: str = "dof"):
        self.rotation = _check_rotation(rotation, "StateMachine")
        self.events: list[str] = list(events)
        self.states: dict[str, _State] = {}
        self.start: str | None = None

    def add_state(self, name: str, motion, loop: bool = True, start: bool = False) -> "StateMachine":
        """``motion``: a clip (``Clip`` or ``BakedClip``), a :class:`BlendState` or a nested :class:`StateMachine`."""
        if name in self.states or "/" in name:
            raise ValidationError(f"state {name!r}: duplicate or contains '/'")
        clips = (
            (motion.a, motion.b)
            if isinstance(motion, BlendState)
            else ()
            if isinstance(motion, StateMachine)
            else (motion,)
        )
        for c in clips:
            if not isinstance(c, Animation):
                raise ValidationError(
                    f"state {name!r}: motion is a {type(c).__name__}; use a Clip, BakedClip, BlendState or StateMachine"
                )
        self.states[name] = _State(name, motion, loop)
        if start or self.start is None:
            self.start = name
        return self

    def add_transition(self, src: str, dst: str, event: str | None = None, duration: float = 0.2) -> "StateMachine":
        """On ``event`` (or at the end of ``src``'s clip when ``event`` is None) go to ``dst``."""
        for s in (src, dst):
            if s not in self.states:
                raise ValidationError(f"transition {src} -> {dst}: no state {s!r}")
        if not duration >= 0:
            raise ValidationError(f"transition {src} -> {dst}: duration must be >= 0")
        st = self.states[src]
        if event is None:
            if st.loop and not isinstance(st.motion, StateMachine):
                raise ValidationError(f"state {src!r} loops, so it never reaches an exit time; make it loop=False")
            st.exit = (dst, float(duration))
        else:
            if event not in self.events:
                self.events.append(event)
            st.events[event] = (dst, float(duration))
        return self

    # -- flattening --------------------------------------------------------------
    def _flatten(self, prefix=""):
        """Leaf states ``{path: (motion, loop)}``, their transitions, the entry path."""
        leaves, trans, entry = {}, [], {}
        for name, st in self.states.items():
            path = prefix + name
            if isinstance(st.motion, StateMachine):
                sub_leaves, sub_trans, sub_entry = st.motion._flatten(path + "/")
                leaves.update(sub_leaves)
                trans += sub_trans
                entry[name] = sub_entry
                self.events += [e for e in st.motion.events if e not in self.events]
            else:
                leaves[path] = (st.motion, st.loop)
                entry[name] = path
        for name, st in self.states.items():
            path = prefix + name
            subs = [p for p in leaves if p == path or p.startswith(path + "/")]
            for ev, (dst, dur) in st.events.items():
                for p in subs:
                    trans.append((p, ev, entry[dst], dur, False))
            if st.exit is not None:
                for p in subs:
                    trans.append((p, None, entry[st.exit[0]], st.exit[1], True))
        return leaves, trans, entry[self.start]

    def instantiate(self, count: int, device=None, skeleton=None) -> "StateMachineInstances":
        """``count`` characters in the start state; ``skeleton`` (whose DOFs are the clips'
        channels) is needed where a blend or the transitions use ``rotation="quaternion"``."""
        if self.start is None:
            raise ValidationError("StateMachine: no states")
        return StateMachineInstances(self, count, device, skeleton=skeleton)


class StateMachineState:
    """Per-character state of a :class:`StateMachineInstances` (device arrays, one entry each).

    ``current`` (state index), ``state_time`` (s in it), ``prev`` (the state
    blending out, -1 when none), ``prev_time``, ``blend_elapsed`` and
    ``blend_duration`` (s), ``fired`` (transitions taken so far), ``param``
    (the blend parameter) and ``queues`` (events sent and not yet applied,
    host deques, one per character).
    """

    _fields = ("current", "state_time", "prev", "prev_time", "blend_elapsed", "blend_duration", "fired", "param")

    def __init__(self, count: int, entry: int, device):
        n = count
        self.current = wp.full(n, entry, dtype=wp.int32, device=device)
        self.state_time = wp.zeros(n, dtype=float, device=device)
        self.prev = wp.full(n, -1, dtype=wp.int32, device=device)
        self.prev_time = wp.zeros(n, dtype=float, device=device)
        self.blend_elapsed = wp.zeros(n, dtype=float, device=device)
        self.blend_duration = wp.zeros(n, dtype=float, device=device)
        self.fired = wp.zeros(n, dtype=wp.int32, device=device)
        self.param = wp.zeros(n, dtype=float, device=device)
        self.queues = [deque() for _ in range(n)]

    def copy(self) -> "StateMachineState":
        """A deep copy on the same device, queued events included (for rewind and comparison)."""
        out = object.__new__(StateMachineState)
        for f in self._fields:
            setattr(out, f, wp.clone(getattr(self, f)))
        out.queues = [deque(q) for q in self.queues]
        return out

    def assign(self, other: "StateMachineState") -> None:
        """Copy ``other``'s values into this state in place (arrays and queues keep their identity)."""
        if len(other.queues) != len(self.queues):
            raise ValidationError(f"StateMachineState.assign: {len(other.queues)} characters into {len(self.queues)}")
        for f in self._fields:
            wp.copy(getattr(self, f), getattr(other, f))
        for q, o in zip(self.queues, other.queues):
            q.clear()
            q.extend(o)


def _state_field(name):
    return property(lambda self: getattr(self.state, name), doc=f"``state.{name}``")


class StateMachineInstances:
    """N characters running one :class:`StateMachine`, each in its own state."""

    def __init__(self, machine: StateMachine, count: int, device=None, skeleton=None):
        leaves, trans, entry = machine._flatten()
        self.state_names = list(leaves)
        index = {n: i for i, n in enumerate(self.state_names)}
        self.events = list(machine.events)
        S, E = len(leaves), len(self.events)
        clips, clip_id = [], {}

        def cid(c):
            if id(c) not in clip_id:
                clip_id[id(c)] = len(clips)
                clips.append(c)
            return clip_id[id(c)]

        a, b, fixed, use_param, length, start, loop = (
            np.zeros(S, np.int32),
            np.zeros(S, np.int32),
            np.zeros(S),
            np.zeros(S, np.int32),
            np.zeros(S),
            np.zeros(S),
            np.zeros(S, np.int32),
        )
        state_quat = np.zeros(S, np.int32)
        for i, (_name, (motion, lp)) in enumerate(leaves.items()):
            if isinstance(motion, BlendState):
                state_quat[i] = int(motion.rotation == "quaternion")
                a[i], b[i] = cid(motion.a), cid(motion.b)
                if motion.weight == "param":
                    use_param[i] = 1
                else:
                    fixed[i] = float(motion.weight)
                ra, rb = motion.a.range, motion.b.range
                start[i], length[i] = ra[0], max(ra[1] - ra[0], rb[1] - rb[0])
            else:
                a[i] = b[i] = cid(motion)
                start[i], length[i] = motion.range[0], motion.range[1] - motion.range[0]
            loop[i] = int(lp)
        ev_target = np.full(S * E if E else 1, -1, np.int32)
        ev_dur = np.zeros(max(S * E, 1))
        ex_target = np.full(S, -1, np.int32)
        ex_dur = np.zeros(S)
        for src, ev, dst, dur, is_exit in trans:
            s = index[src]
            if is_exit:
                if ex_target[s] < 0:  # inner transitions come first and win
                    ex_target[s], ex_dur[s] = index[dst], dur
            else:
                k = s * E + self.events.index(ev)
                if ev_target[k] < 0:  # the innermost machine's transition wins
                    ev_target[k], ev_dur[k] = index[dst], dur
        self.clips = ClipSet(clips, device=device)
        self.device = self.clips.device
        self.count = n = int(count)
        dev = self.device
        arr = lambda x, t=float: wp.array(np.asarray(x), dtype=t, device=dev)  # noqa: E731
        self._t = dict(
            event_target=arr(ev_target, wp.int32),
            event_duration=arr(ev_dur),
            exit_target=arr(ex_target, wp.int32),
            exit_duration=arr(ex_dur),
            clip_a=arr(a, wp.int32),
            clip_b=arr(b, wp.int32),
            clip_start=arr(start),
            clip_length=arr(length),
            looping=arr(loop, wp.int32),
            uses_param=arr(use_param, wp.int32),
            fixed_weight=arr(fixed),
        )
        self.entry = index[entry]
        self.state = StateMachineState(n, self.entry, dev)
        self._slot_clip = wp.zeros(4 * n, dtype=wp.int32, device=dev)
        self._slot_time = wp.zeros(4 * n, dtype=float, device=dev)
        self._weights = wp.zeros((n, 3), dtype=float, device=dev)
        C = self.clips.num_channels
        self._sampled = wp.zeros((4 * n, C), dtype=float, device=dev)
        self._pose = wp.zeros((n, C), dtype=float, device=dev)
        self._quat = None
        if state_quat.any() or machine.rotation == "quaternion":
            if skeleton is None:
                raise ValidationError("rotation='quaternion': give the skeleton, instantiate(..., skeleton=...)")
            if skeleton.num_dofs != C:
                raise ValidationError(f"skeleton: {skeleton.num_dofs} DOFs but the clips have {C} channels")
            if skeleton.device != dev:
                raise ValidationError(f"skeleton: on {skeleton.device}, the machine runs on {dev}")
            self._quat = dict(
                skeleton=skeleton,
                state_quat=arr(state_quat, wp.int32),
                dissolve=int(machine.rotation == "quaternion"),
                scratch=wp.zeros((2 * n, C), dtype=float, device=dev),
            )

    # the per-character arrays, as fields of the state
    current_state = _state_field("current")
    state_time = _state_field("state_time")
    prev = _state_field("prev")
    prev_time = _state_field("prev_time")
    blend_elapsed = _state_field("blend_elapsed")
    blend_duration = _state_field("blend_duration")
    fired = _state_field("fired")
    param = _state_field("param")

    def copy_state(self) -> StateMachineState:
        """``state.copy()``: a snapshot to :meth:`assign_state` back later."""
        return self.state.copy()

    def assign_state(self, snapshot: StateMachineState) -> None:
        """``state.assign(snapshot)``: rewind every character to the snapshot."""
        self.state.assign(snapshot)

    # -- events ------------------------------------------------------------------
    def send(self, event: str, which=None) -> None:
        """Queue ``event`` for the characters ``which`` (default all); applied at the next update."""
        if event not in self.events:
            raise ValidationError(f"unknown event {event!r}; the machine knows {', '.join(self.events)}")
        who = range(self.count) if which is None else [int(i) for i in np.atleast_1d(which)]
        bad = [i for i in who if not 0 <= i < self.count]
        if bad:
            raise ValidationError(f"send {event!r}: character {bad[0]} but the machine has {self.count} characters")
        for i in who:
            self.state.queues[i].append(event)

    def set_param(self, values) -> None:
        """Per-character blend parameter for :class:`BlendState` ``weight="param"`` states."""
        self.param.assign(np.broadcast_to(np.asarray(values, dtype=np.float64), (self.count,)).astype(np.float32))

    def update(self, dt: float) -> None:
        """Apply queued events in order, then advance clocks and fire exit transitions."""
        t, dev, n = self._t, self.device, self.count
        E = len(self.events)
        while any(self.state.queues):
            layer = np.array([self.events.index(q.popleft()) if q else -1 for q in self.state.queues], dtype=np.int32)
            parallel.launch(
                K.apply_events,
                n,
                [
                    wp.array(layer, dtype=wp.int32, device=dev),
                    E,
                    t["event_target"],
                    t["event_duration"],
                    self.current_state,
                    self.state_time,
                    self.prev,
                    self.prev_time,
                    self.blend_elapsed,
                    self.blend_duration,
                    self.fired,
                ],
                device=dev,
                cost_ns=SM_NS,
            )
        parallel.launch(
            K.advance_states,
            n,
            [
                float(dt),
                t["clip_length"],
                t["exit_target"],
                t["exit_duration"],
                self.current_state,
                self.state_time,
                self.prev,
                self.prev_time,
                self.blend_elapsed,
                self.blend_duration,
                self.fired,
            ],
            device=dev,
            cost_ns=SM_NS,
        )

    def pose(self) -> wp.array:
        """Every character's pose ``[N, channels]`` (device array, reused): 3 launches."""
        t, dev, n = self._t, self.device, self.count
        parallel.launch(
            K.state_clips,
            n,
            [
                self.current_state,
                self.state_time,
                self.prev,
                self.prev_time,
                self.blend_elapsed,
                self.blend_duration,
                t["clip_a"],
                t["clip_b"],
                t["clip_start"],
                t["clip_length"],
                t["looping"],
                self.param,
                t["uses_param"],
                t["fixed_weight"],
                self._slot_clip,
                self._slot_time,
                self._weights,
            ],
            device=dev,
            cost_ns=SM_NS,
        )
        self.clips.evaluate_device(self._slot_time, self._slot_clip, self._sampled)
        if self._quat is not None:
            q = self._quat
            sk = q["skeleton"]
            parallel.launch(
                mix_slots_quat,
                (n, sk.num_joints),
                [
                    sk.model,
                    rotation_layout(sk),
                    self._sampled,
                    self._weights,
                    n,
                    self.current_state,
                    self.prev,
                    q["state_quat"],
                    q["dissolve"],
                    q["scratch"],
                    self._pose,
                ],
                device=dev,
                cost_ns=3 * SLERP_NS,
            )
            return self._pose
        parallel.launch(
            K.mix_slots,
            (n, self.clips.num_channels),
            [self._sampled, self._weights, n, self._pose],
            device=dev,
            cost_ns=SM_NS,
        )
        return self._pose

    def current(self) -> list[str]:
        """Each character's current state name."""
        return [self.state_names[s] for s in self.current_state.numpy()]


def run_script(instances: StateMachineInstances, script, fps: float, frames: int, which=None):
    """Drive ``instances`` with a script of ``(time, event)`` pairs; returns the states per frame."""
    script = sorted(script, key=lambda e: e[0])
    visited, k, dt = [], 0, 1.0 / fps
    for f in range(frames):
        t = f * dt
        while k < len(script) and script[k][0] <= t + 1e-9:
            instances.send(script[k][1], which)
            k += 1
        instances.update(dt if f else 0.0)
        visited.append(instances.current())
    return visited
