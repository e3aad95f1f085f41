"""Rigid contact and joint response: :class:`ContactSolver`, a velocity stage of the
:class:`~warpanim.sim.rigid.bodies.RigidBodySolver` (sequential impulses / projected
Gauss-Seidel with restitution, Coulomb friction and warm starting; the
equations are in :mod:`warpanim.kernels.sim.rigid.contact`).

Position error is corrected with a Baumgarte bias on the normal rows, beyond a
``slop`` and capped at ``max_bias``. Why not split impulses: the stage contract
lets a stage change only velocities, and the bias is applied to penetration
deeper than ``slop`` only, so resting contacts settle at a penetration below
``slop`` and receive no bias (no jitter, no energy gain at rest); a hit takes
the larger of the restitution and bias targets (never their sum), so the bias
adds no bounce beyond ``e``; and speculative contacts (``margin``) keep the
penetration of arriving bodies near zero, so the bias mostly corrects drift in
stacks. The cap bounds the energy a deep overlap (bodies spawned inside each
other) can inject.

Joints are different: an anchor gap has no slop, so a Baumgarte bias through the
velocities acts every step at rest, and wherever a contact or a sibling pushes back
the correction stays in the momenta as jitter (a ragdoll's leg rocking on a stair
edge at 0.1-5 rad/s, never at rest). So by default (``joint_split``) the joints'
gaps are closed by split impulses: pseudo velocities that move the poses once,
after the velocity sweeps, and never enter the momenta
(:func:`~warpanim.kernels.sim.rigid.contact.correct_joint_positions`). Contacts are
prepared (approach speeds for restitution) from the step's velocities before any
warm start is applied, as Box2D does; a joint's warm-start impulse, balanced by
contact impulses not yet applied, made resting contacts look like hits.

Determinism and threads: the pair and contact lists come out in the same order
every run (slots, scan, compact). The sweeps run colour by colour by default
(``sweep="colour"``): the body pairs are greedily coloured each step so that no two
pairs of a colour move the same dynamic body (static bodies and planes never
conflict), each colour is one launch with one thread per pair, split over the CPU
threads, and the result is the same bit for bit at any thread count and on CUDA
(:mod:`warpanim.kernels.sim.rigid.colour`). The colouring puts a resting pair after
the pairs holding its lower body up, so a stack is still swept from the ground up in
one sweep, as the serial order does. ``sweep="serial"`` keeps the original one-thread
sweep in list order. Joints are coloured once, at bind (their topology is fixed); the
exact joint block stays one thread. The warm-start impulses and the sleep timers live
in the state (they rewind with it).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ... import parallel
from ...errors import ValidationError
from ...kernels.sim.rigid import arrays as KA
from ...kernels.sim.rigid import colour as KC
from ...kernels.sim.rigid import contact as K
from ...kernels.sim.rigid import joint_block as KB
from ...kernels.sim.rigid import sleep as KS
from ...validate import check_scalar
from .bodies import VelocityStage
from .collide import GROUND, Collider, bundle
from .joints import BallJoints

SWEEPS = ("colour", "serial")
UP = wp.vec3(0.0, 1.0, 0.0)  # the support direction of the colouring (Y up)

# measured cost per element on one core of the build machine (ns); they only decide
# whether warpanim.parallel.launch splits a launch (results never depend on it)
COST_BODY_NS = 25.0  # world inverse inertia, range clear, mask clear
COST_PREPARE_NS = 120.0  # per contact
COST_STORE_NS = 15.0  # per contact
COST_PAIR_SOLVE_NS = 70.0  # per pair and sweep (1-4 contacts)
COST_PAIR_WARM_NS = 30.0
COST_JOINT_NS = 150.0


def colour_joints(parent: np.ndarray, child: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Greedy colours of the joints (host, once: the topology is fixed): joint j takes the
    lowest colour that neither of its bodies has yet (the world, ``parent = -1``, never
    conflicts). Returns the joints listed colour by colour and the colours' starts."""
    used: dict[int, set[int]] = {}
    colours = np.zeros(len(child), dtype=np.int64)
    for j, (p, c) in enumerate(zip(parent.tolist(), child.tolist(), strict=True)):
        taken = used.get(c, set()) | (used.get(p, set()) if p >= 0 else set())
        k = 0
        while k in taken:
            k += 1
        colours[j] = k
        for b in (p, c):
            if b >= 0:
                used.setdefault(b, set()).add(k)
    order = np.argsort(colours, kind="stable").astype(np.int32)
    counts = np.bincount(colours, minlength=1) if len(child) else np.zeros(0, dtype=np.int64)
    starts = [0, *np.cumsum(counts).tolist()]
    return order, starts


class ContactSolver(VelocityStage):
    """Contacts against ground planes and between bodies, plus optional ball joints.

    Args:
        planes: ``[(normal, offset), ...]``; default the ground ``y = 0`` (``((0, 1, 0), 0)``).
        joints: a :class:`~warpanim.sim.rigid.joints.BallJoints` solved in the same iterations
            (jointed bodies do not collide with each other).
        iterations: Gauss-Seidel sweeps per step.
        margin: speculative contact distance (m).
        beta, slop, max_bias: Baumgarte factor, allowed penetration (m) and the largest
            push-out speed (m/s).
        rest_speed: approach speeds below this (m/s) do not bounce (resting contact).
        plane_friction, plane_restitution: the planes' Coulomb mu and e (combined with a
            body's as ``sqrt(mu_a mu_b)`` and ``max(e_a, e_b)``, as between bodies).
        warm_start: scale of last step's impulses used as the start (0 turns it off).
        rolling_resistance: rolling-resistance length (m): each contact resists the bodies'
            relative rolling (the tangential part of ``w_a - w_b``) with a couple of at most
            ``rolling_resistance * j_n``; a rolling solid sphere then decelerates at
            ``rolling_resistance g / (1.4 r)``. Default 0 (spheres and capsules roll on).
        joint_bias_iterations: Gauss-Seidel sweeps of the joints' position correction
            (default a quarter of ``iterations``; 0 turns it off; with the exact block one
            solve does it). With ``joint_split`` they run after the velocity sweeps on
            pseudo velocities that move the poses only; without it they are the last
            velocity sweeps, driving the anchors to their Baumgarte bias, and only the
            earlier sweeps' impulse is warm-started.
        joint_split: correct the joints' anchor gaps by split impulses (default): the
            bias ``beta * gap / dt`` moves the poses but never enters the velocities, so a
            correction that a contact or another joint pushes back on adds no energy
            (velocity-level Baumgarte kept resting ragdolls jittering).
        joint_block: solve the joints' point rows as one exact block (dense Cholesky,
            :mod:`warpanim.kernels.sim.rigid.joint_block`) when there are at most this many joints and
            they form a forest; else per joint. The block is what keeps warm-started
            skeletons (a root with many children, long anchor levers) stable.
        collide: ``False`` solves only the joints.
        sweep: ``"colour"`` (default): each Gauss-Seidel sweep runs colour by colour over a
            greedy colouring of the contact pairs and joints (no two of a colour share a
            dynamic body; :mod:`warpanim.kernels.sim.rigid.colour`), one thread per pair or
            joint, each colour one split launch: the same bits at any thread count, and
            parallel on CUDA. ``"serial"``: every sweep in one thread in list order (the
            original sequential impulses; also deterministic, but a different order, so
            not the same bits as ``"colour"``).
        broad: ``"grid"`` (``wp.HashGrid``) or ``"brute"`` (O(N^2) reference).
        sleep: put islands to rest (:mod:`warpanim.kernels.sim.rigid.sleep`): an island of
            bodies linked by contacts whose every body's speed ``|v| + |w| r`` stayed below
            ``sleep_speed`` (m/s) for ``sleep_time`` (s) sleeps (velocities zeroed, no
            integration, no contact solve) until an awake body touches it or a force other
            than the fused gravity acts on one of its bodies. Jointed bodies never sleep.
            The timers and ``body_awake`` live in the state (rewind keeps them).
    """

    graph_safe = False  # the hash grid is rebuilt on the host side each step; counts are read back

    def __init__(
        self,
        planes=(GROUND,),
        joints: BallJoints | None = None,
        iterations: int = 12,
        margin: float = 0.02,
        beta: float = 0.2,
        slop: float = 0.002,
        max_bias: float = 2.0,
        rest_speed: float = 0.2,
        plane_friction: float = 0.5,
        plane_restitution: float = 0.0,
        warm_start: float = 1.0,
        collide: bool = True,
        broad: str = "grid",
        joint_bias_iterations: int | None = None,
        joint_block: int = 64,
        rolling_resistance: float = 0.0,
        joint_split: bool = True,
        sweep: str = "colour",
        sleep: bool = False,
        sleep_speed: float = 0.05,
        sleep_time: float = 0.5,
    ):
        if joints is not None and not isinstance(joints, BallJoints):
            raise ValidationError(f"ContactSolver: joints must be BallJoints, got {type(joints).__name__}")
        self.iterations = int(check_scalar("iterations", iterations, positive=True))
        nb = max(1, self.iterations // 4) if joint_bias_iterations is None else joint_bias_iterations
        self.bias_iterations = int(check_scalar("joint_bias_iterations", nb, nonnegative=True))
        if self.bias_iterations > self.iterations:
            raise ValidationError(
                f"ContactSolver: joint_bias_iterations ({self.bias_iterations}) exceeds iterations ({self.iterations})"
            )
        self.beta = check_scalar("beta", beta, nonnegative=True)
        self.slop = check_scalar("slop", slop, nonnegative=True)
        self.max_bias = check_scalar("max_bias", max_bias, nonnegative=True)
        self.rest_speed = check_scalar("rest_speed", rest_speed, nonnegative=True)
        self.plane_friction = check_scalar("plane_friction", plane_friction, nonnegative=True)
        self.plane_restitution = check_scalar("plane_restitution", plane_restitution, nonnegative=True)
        self.warm = check_scalar("warm_start", warm_start, nonnegative=True)
        self.collide = bool(collide)
        self.rolling = check_scalar("rolling_resistance", rolling_resistance, nonnegative=True)
        self.joint_block = int(check_scalar("joint_block", joint_block, nonnegative=True))
        self.joint_split = bool(joint_split)
        if sweep not in SWEEPS:
            raise ValidationError(f"ContactSolver: sweep must be one of {SWEEPS}, got {sweep!r}")
        self.sweep = sweep
        self.sleep = bool(sleep)
        self.sleep_speed = check_scalar("sleep_speed", sleep_speed, nonnegative=True)
        self.sleep_time = check_scalar("sleep_time", sleep_time, positive=True)
        self.support = True
        self.joints = joints
        self.collider = Collider(planes=planes, margin=margin, broad=broad)
        self.count = 0

    # -- binding -------------------------------------------------------------------------
    def bind(self, model, state) -> None:
        super().bind(model, state)
        d, n = model.device, model.body_count
        self.collider.bind(model)
        self._iw = wp.zeros(n, dtype=wp.mat33, device=d)
        self._pv = wp.zeros(n, dtype=wp.vec3, device=d)  # pseudo velocities (joint split impulses)
        self._pw = wp.zeros(n, dtype=wp.vec3, device=d)
        self.prefix = state.unique_name("contact")
        state.add(self.prefix + "start", wp.zeros(n, dtype=wp.int32, device=d))
        state.add(self.prefix + "end", wp.zeros(n, dtype=wp.int32, device=d))
        self._grow_state(state, max(4 * n, 64), first=True)
        self._work_capacity = 0
        self._grow_work(max(4 * n, 64))
        J = self.joints
        self.n_joints = 0 if J is None else J.count
        nj = max(self.n_joints, 1)
        if J is not None:
            J.check(n)
            self.collider.set_excluded(J.excluded_pairs(n))
            j = J.to_device(d)
        else:
            z3 = wp.zeros(1, dtype=wp.vec3, device=d)
            j = {
                "parent": wp.zeros(1, dtype=wp.int32, device=d),
                "child": wp.zeros(1, dtype=wp.int32, device=d),
                "anchor_p": z3,
                "anchor_c": z3,
                "frame_p": wp.zeros(1, dtype=wp.quat, device=d),
                "frame_c": wp.zeros(1, dtype=wp.quat, device=d),
                "lower": z3,
                "upper": z3,
                "friction": wp.zeros(1, dtype=float, device=d),
            }
        self._joints = bundle(KA.JointArrays, j)
        self.direct = 1 if J is not None and 0 < J.count <= self.joint_block and J.is_forest() else 0
        nb3 = 3 * nj if self.direct else 1
        state.add(self.prefix + "joint_impulse", wp.zeros(nj, dtype=wp.vec3, device=d))
        state.add(self.prefix + "joint_friction_impulse", wp.zeros(nj, dtype=wp.vec3, device=d))
        self._jw = {
            k: wp.zeros(nj, dtype=t, device=d)
            for k, t in (
                ("rp", wp.vec3),
                ("rc", wp.vec3),
                ("kinv", wp.mat33),
                ("bias", wp.vec3),
                ("axes", wp.mat33),
                ("lim_target", wp.vec3),
                ("lim_mass", wp.vec3),
                ("lim_side", wp.vec3),
                ("lam_lim", wp.vec3),
                ("lam_b", wp.vec3),
                ("akinv", wp.mat33),
                ("fmax", float),
            )
        }
        self._jw["L"] = wp.zeros((nb3, nb3), dtype=wp.float64, device=d)
        self._jw["x"] = wp.zeros(nb3, dtype=wp.float64, device=d)
        self._params_of = None
        self._bundles_key = None
        self._n = n
        state.add(self.prefix + "sleep_timer", wp.zeros(n, dtype=float, device=d))
        self._root = wp.zeros(n, dtype=wp.int32, device=d)
        self._flag = wp.zeros(n, dtype=wp.int32, device=d)
        self._least = wp.zeros(n, dtype=float, device=d)
        never = np.zeros(n, dtype=np.int32)
        if J is not None and J.count:
            never[J.child] = 1
            never[J.parent[J.parent >= 0]] = 1
        self._never = wp.array(never, dtype=wp.int32, device=d)
        self._mask = wp.zeros(n, dtype=wp.int64, device=d)
        self._level = wp.zeros(n, dtype=wp.int32, device=d)
        self._man_key = None
        self._cstart = wp.zeros(KC.MAX_COLOURS + 1, dtype=wp.int32, device=d)
        self._cursor = wp.zeros(KC.MAX_COLOURS, dtype=wp.int32, device=d)
        if J is not None and J.count:
            order, starts = colour_joints(J.parent, J.child)
            self._jorder = wp.array(order, dtype=wp.int32, device=d)
            self._jstarts = starts
        else:
            self._jorder = wp.zeros(1, dtype=wp.int32, device=d)
            self._jstarts = [0]
        self.colours = 0

    def _settings(self) -> tuple:
        return (
            self.beta, self.slop, self.max_bias, self.rest_speed, self.warm, self.plane_friction,
            self.plane_restitution, self.rolling, self.iterations, self.bias_iterations, self.joint_split,
            self.direct, self.n_joints,
        )  # fmt: skip

    def _solver_params(self, dt: float):
        """The :class:`~warpanim.kernels.sim.rigid.arrays.SolverParams` of this step: rebuilt
        only when a setting changed since the last step (they are read at every step, as
        plain attributes)."""
        settings = self._settings()
        if settings != self._params_of:
            split = self.joint_split and self.n_joints > 0
            self._params = bundle(
                KA.SolverParams,
                {
                    "beta": self.beta,
                    "slop": self.slop,
                    "max_bias": self.max_bias,
                    "rest_speed": self.rest_speed,
                    "warm": self.warm,
                    "plane_friction": self.plane_friction,
                    "plane_restitution": self.plane_restitution,
                    "rolling": self.rolling,
                    "iterations": self.iterations,
                    "bias_iterations": 0 if split else self.bias_iterations,
                    "position_sweeps": self.bias_iterations,
                    "direct": self.direct,
                    "n_joints": self.n_joints,
                },
            )
            self._params_of = settings
        self._params.dt = dt
        return self._params

    def _grow_state(self, state, cap: int, first: bool = False) -> None:
        """Last step's contact keys and impulses (warm start), registered in the state."""
        d = self.device
        fields = (("prev_b", wp.int32), ("prev_feat", wp.int32), ("prev_jn", float), ("prev_jt", wp.vec3))
        for name, dt in fields:
            full = self.prefix + name
            new = wp.zeros(cap, dtype=dt, device=d)
            if first:
                state.add(full, new)
            else:
                old = getattr(state, full)
                wp.copy(new, old, count=old.shape[0])
                state.replace(full, new)

    def _grow_work(self, cap: int) -> None:
        d = self.device
        self._work_capacity = cap
        self._w = {
            k: wp.zeros(cap, dtype=t, device=d)
            for k, t in (
                ("r_a", wp.vec3),
                ("r_b", wp.vec3),
                ("t1", wp.vec3),
                ("rxa", wp.mat33),
                ("rxb", wp.mat33),
                ("ia", wp.mat33),
                ("ib", wp.mat33),
                ("mass_n", float),
                ("mass_t", wp.vec2),
                ("target", float),
                ("mu", float),
                ("jn", float),
                ("jt", wp.vec3),
                ("jr", wp.vec2),
            )
        }
        self._rows = bundle(KA.ContactRows, self._w)
        self._slot = wp.zeros(cap, dtype=wp.int32, device=d)
        self._cperm = bundle(
            KA.ContactList,
            {
                k: wp.zeros(cap, dtype=t, device=d)
                for k, t in (
                    ("body_a", wp.int32),
                    ("body_b", wp.int32),
                    ("point", wp.vec3),
                    ("normal", wp.vec3),
                    ("sep", float),
                    ("feature", wp.int32),
                )
            },
        )

    def _bundles(self, model, state):
        """The bundles over this state's arrays (bodies, pseudo bodies, warm start, joint
        rows): rebuilt when the state or its layout changed (a field replaced: a grown
        warm-start list, ``State.assign`` of another shape), else the last step's. The state
        object itself is kept (not its id), so a new state can never pass for it. The
        contact rows follow the work arrays (:meth:`_grow_work`), the contact list the
        collider's (``Collider.contact_list``)."""
        key = state.layout
        if self._bundles_key == key and self._bundles_state is state:
            return self._bodies, self._pseudo, self._prev, self._jrows
        f = lambda k: getattr(state, self.prefix + k)
        arrays = {
            "x": state.body_x,
            "q": state.body_q,
            "v": state.body_v,
            "w": state.body_w,
            "inv_mass": model.body_inv_mass,
            "inv_I0": model.body_inv_inertia,
            "inv_I": self._iw,
            "friction": model.body_friction,
            "restitution": model.body_restitution,
            "awake": state.body_awake,
        }
        self._bodies = bundle(KA.BodyArrays, arrays)
        self._pseudo = bundle(KA.BodyArrays, {**arrays, "v": self._pv, "w": self._pw})
        self._prev = bundle(
            KA.WarmStart,
            {
                "body_b": f("prev_b"),
                "feature": f("prev_feat"),
                "jn": f("prev_jn"),
                "jt": f("prev_jt"),
                "start": f("start"),
                "end": f("end"),
            },
        )
        self._jrows = bundle(
            KA.JointRows, {**self._jw, "lam": f("joint_impulse"), "lam_f": f("joint_friction_impulse")}
        )
        self._bundles_key, self._bundles_state = key, state
        return self._bodies, self._pseudo, self._prev, self._jrows

    def kernels(self) -> list:
        return [
            *self.collider.kernels(),
            K.body_world_inv_inertia,
            K.clear_ranges,
            K.store_contacts,
            K.prepare_contacts,
            K.apply_warm_start,
            K.prepare_joints,
            K.apply_joint_warm_start,
            KB.factor_joint_block,
            K.solve_rows,
            KC.clear_masks,
            KC.colour_pairs,
            KC.warm_colour,
            KC.solve_colour,
            KC.solve_range,
            KC.clear_rolling,
            KC.solve_joint_colour,
            KC.solve_joint_block_once,
            KC.carry_joint_bias,
            KC.fill_slots,
            KS.islands_wake,
            KS.sleep_timers,
            KS.sleep_islands,
            K.correct_joint_positions,
        ]

    # -- the stage -----------------------------------------------------------------------
    def _field(self, state, name):
        return getattr(state, self.prefix + name)

    def _manifolds(self):
        """The :class:`~warpanim.kernels.sim.rigid.colour.PairManifolds` over the collider's
        pair arrays (rebuilt when they grew)."""
        col = self.collider
        key = (id(col.pair_a), col.pair_capacity)
        if key != self._man_key:
            cap, d = col.pair_capacity, self.device
            self._man = bundle(
                KC.PairManifolds,
                {
                    "a": col.pair_a,
                    "b": col.pair_b,
                    "ncon": col.pair_ncon,
                    "offset": col.con_offsets,
                    "colour": wp.zeros(cap, dtype=wp.int32, device=d),
                    "order": wp.zeros(cap, dtype=wp.int32, device=d),
                    "start": self._cstart,
                    "cursor": self._cursor,
                    "row": wp.zeros(cap, dtype=wp.int32, device=d),
                },
            )
            self._man_key = key
        return self._man

    def solve(self, model, state, dt: float) -> None:
        d, n = model.device, model.body_count
        count = self.collider.detect(model, state) if self.collide else 0
        self.count = count
        if count > self._work_capacity:
            self._grow_work(int(count * 1.5) + 16)
        if count > self._field(state, "prev_b").shape[0]:  # the state's own size: an assigned
            # (rewound) state may hold a shorter list than the one this solver grew
            self._grow_state(state, int(count * 1.5) + 16)
        bodies, pseudo, prev, jrows = self._bundles(model, state)
        contacts = self.collider.contact_list
        rows, joints, prm = self._rows, self._joints, self._solver_params(dt)
        nj = self.n_joints
        if self.sleep:
            wp.launch(
                KS.islands_wake, 1,
                inputs=[n, self.collider.pair_count if count else 0, self._manifolds(), nj, joints.parent,
                        joints.child, bodies, self._root, self._flag, self._field(state, "sleep_timer")],
                device=d,
            )  # fmt: skip
        parallel.launch(K.body_world_inv_inertia, n, [bodies], device=d, cost_ns=COST_BODY_NS)
        if nj:
            parallel.launch(K.prepare_joints, nj, [joints, bodies, prm, jrows], device=d, cost_ns=COST_JOINT_NS)
            if self.direct:
                wp.launch(KB.factor_joint_block, 1, inputs=[nj, joints, jrows, bodies], device=d)
        perm = 1 if self.sweep == "colour" and count else 0
        if perm:
            self._colour(contacts, bodies)
        else:
            self.colours, self._segments = 0, []
        cperm = self._cperm if perm else contacts
        if count:
            parallel.launch(
                K.prepare_contacts, count, [count, contacts, bodies, prm, prev, rows, self._slot, perm, cperm],
                device=d, cost_ns=COST_PREPARE_NS,
            )  # fmt: skip
        if nj:  # after prepare_contacts: a contact's approach speed (restitution) is
            # judged on the step's velocities before any warm start, not mid-way through it
            wp.launch(K.apply_joint_warm_start, 1, inputs=[joints, jrows, bodies], device=d)
        if self.sweep == "serial":
            if count and self.warm > 0.0:
                wp.launch(K.apply_warm_start, 1, inputs=[count, contacts, rows, bodies], device=d)
            if count or nj:
                wp.launch(K.solve_rows, 1, inputs=[count, contacts, rows, joints, jrows, prm, bodies], device=d)
        elif count or nj:
            self._coloured_sweeps(count, cperm, rows, joints, jrows, prm, bodies)
        if self.joint_split and nj > 0 and self.bias_iterations > 0:
            wp.launch(K.correct_joint_positions, 1, inputs=[joints, jrows, prm, bodies, pseudo], device=d)
        if self.sleep:
            timer = self._field(state, "sleep_timer")
            parallel.launch(
                KS.sleep_timers, n, [bodies, model.shape_radius, self._never, timer, self.sleep_speed, dt], device=d,
                cost_ns=COST_BODY_NS,
            )  # fmt: skip
            wp.launch(
                KS.sleep_islands, 1,
                inputs=[n, bodies, self._root, timer, self._least, self.sleep_time, state.body_P, state.body_L],
                device=d,
            )  # fmt: skip
        parallel.launch(K.clear_ranges, n, [prev], device=d, cost_ns=COST_BODY_NS)
        if count:
            parallel.launch(
                K.store_contacts, count, [count, contacts, rows, prev, self._slot, perm], device=d,
                cost_ns=COST_STORE_NS,
            )  # fmt: skip

    def _recorded(self, man, contacts, rows, joints, jrows, bodies) -> dict:
        """The colour launches, packed once (:class:`warpanim.parallel.Recorded`) and
        re-recorded only when a bundle or setting behind them changed."""
        key = (id(man), id(contacts), id(rows), id(joints), id(jrows), id(bodies), self.rolling, self.direct)
        if key != getattr(self, "_rec_key", None):
            d = self.device
            if man is None:  # joints only: a placeholder the contact launches never run with
                man = self._manifolds()
            self._rec = {
                "warm": parallel.Recorded(KC.warm_colour, [0, 0, man, contacts, rows, bodies], d, COST_PAIR_WARM_NS),
                "solve": parallel.Recorded(
                    KC.solve_colour, [0, 0, man, contacts, rows, self.rolling, bodies], d, COST_PAIR_SOLVE_NS
                ),
                "joint": parallel.Recorded(
                    KC.solve_joint_colour,
                    [self._jorder, 0, 0, 0, 1 - self.direct, joints, jrows, bodies],
                    d,
                    COST_JOINT_NS,
                ),  # fmt: skip
            }
            self._rec_key = key
        return self._rec

    def _colour(self, contacts, bodies) -> None:
        """This step's colouring (:func:`~warpanim.kernels.sim.rigid.colour.colour_pairs`),
        each contact's row in colour order (``_slot``), and the launch plan: ``_segments``,
        ``(split, start, end)`` over the colour order, colours too small to pay for a split
        (and the overflow set) merged into one-thread ranges."""
        d, n = self.device, self._n
        man = self._manifolds()
        pc = self.collider.pair_count
        parallel.launch(KC.clear_masks, n, [self._mask, self._level], device=d, cost_ns=COST_BODY_NS)
        wp.launch(
            KC.colour_pairs, 1,
            inputs=[pc, man, contacts.normal, bodies.inv_mass, bodies.awake, self._mask, self._level, UP,
                    int(self.support)],
            device=d,
        )  # fmt: skip
        parallel.launch(KC.fill_slots, pc, [pc, man, self._slot], device=d, cost_ns=COST_STORE_NS)
        starts = self._cstart.numpy().tolist()
        self.colours = sum(1 for k in range(KC.MAX_COLOURS) if starts[k + 1] > starts[k])
        nt = parallel.threads() if d.is_cpu else 1 << 20
        segments: list[tuple[bool, int, int]] = []
        for k in range(KC.MAX_COLOURS):
            s0, e0 = starts[k], starts[k + 1]
            if e0 == s0:
                continue
            big = k < KC.MAX_COLOURS - 1 and (
                not d.is_cpu or parallel.plan_chunks(e0 - s0, COST_PAIR_SOLVE_NS, nt, parallel.MIN_CHUNK_US) > 1
            )
            if not big and segments and not segments[-1][0]:
                segments[-1] = (False, segments[-1][1], e0)
            else:
                segments.append((big, s0, e0))
        self._segments = segments

    def _coloured_sweeps(self, count, contacts, rows, joints, jrows, prm, bodies) -> None:
        """Warm start and ``iterations`` sweeps, colour by colour (see ``sweep``), over the
        plan of :meth:`_colour` (``contacts``: the contacts copied in colour order). Colours
        too small to pay for a split, and the overflow set, run as one-thread ranges of whole
        colours (:func:`~warpanim.kernels.sim.rigid.colour.solve_range`): the same bits, fewer
        launches; with no joints and nothing to split, all sweeps are one launch."""
        d, nj = self.device, self.n_joints
        man = self._manifolds() if count else None
        segments = self._segments if count else []
        rec = self._recorded(man, contacts, rows, joints, jrows, bodies)
        rl = self.rolling

        def sweep(iterations: int, warm: int) -> None:
            for big, s0, e0 in segments:
                if big:
                    rec["warm" if warm else "solve"].run(e0 - s0, {0: s0, 1: e0 - s0})
                else:
                    wp.launch(KC.solve_range, 1, inputs=[s0, e0, iterations, warm, man, contacts, rows, rl, bodies],
                              device=d)  # fmt: skip

        if count and self.warm > 0.0:
            sweep(1, 1)
        if count and self.rolling > 0.0:
            parallel.launch(KC.clear_rolling, count, [count, rows], device=d, cost_ns=COST_BODY_NS)
        split = self.joint_split and nj > 0
        bias_its = 0 if split else self.bias_iterations
        js = self._jstarts
        if nj == 0 and all(not big for big, _, _ in segments):
            sweep(self.iterations, 0)  # at most one one-thread range: every sweep in one launch
        else:
            for it in range(self.iterations):
                use_bias = 1 if it >= self.iterations - bias_its else 0
                for k in range(len(js) - 1):
                    m = js[k + 1] - js[k]
                    rec["joint"].run(m, {1: js[k], 2: m, 3: use_bias})
                if self.direct and nj:
                    wp.launch(KC.solve_joint_block_once, 1, inputs=[nj, use_bias, joints, jrows, bodies], device=d)
                sweep(1, 0)
        if nj and bias_its >= self.iterations:
            parallel.launch(KC.carry_joint_bias, nj, [jrows], device=d, cost_ns=COST_BODY_NS)

    # -- host views --------------------------------------------------------------------------
    def impulses(self) -> dict:
        """The last step's contacts with their normal and friction impulses (host copies, N s)."""
        out = self.collider.contacts()
        rows = np.arange(self.count)
        if self.sweep == "colour":
            rows = self._slot.numpy()[: self.count]  # the rows are in colour order
        out["jn"] = self._w["jn"].numpy()[rows]
        out["jt"] = self._w["jt"].numpy()[rows]
        return out

    def joint_error(self, state) -> np.ndarray:
        """Distance (m) between each joint's two anchors at the state's poses (host, float64)."""
        from .bodies import quat_to_matrix

        J = self.joints
        if J is None:
            return np.zeros(0)
        x = state.body_x.numpy().astype(np.float64)
        R = quat_to_matrix(state.body_q.numpy().astype(np.float64))
        c = x[J.child] + np.einsum("nij,nj->ni", R[J.child], J.anchor_child)
        p = J.anchor_parent.copy()
        m = J.parent >= 0
        p[m] = x[J.parent[m]] + np.einsum("nij,nj->ni", R[J.parent[m]], J.anchor_parent[m])
        return np.linalg.norm(c - p, axis=1)
