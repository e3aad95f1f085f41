"""A procedural walker: a body driven by a command, feet from a gait, legs by two-bone IK.

Each step (``dt`` s) for all ``N`` walkers at once:

1. the body: heading ``yaw += w dt`` and position along the arc of forward speed
   ``v`` and turn rate ``w`` (from :meth:`Walker.command`, or from a
   :class:`Path` by pure pursuit); height and tilt follow the terrain: a plane
   fitted (least squares) to the ground under the legs' rest footholds, its
   height plus the stand height, low-pass filtered (time constant ``smoothing``);
2. the gait: the cycle phase advances by ``dt / T`` and each leg's offset, the
   duty factor and the period blend toward the gait chosen for the speed (a
   :class:`GaitSchedule`, or :meth:`Walker.set_gait`) over ``blend_time`` s;
   the period shortens when a stance would sweep more than ``max_stride``;
3. the feet, one thread per leg (:func:`warpanim.kernels.gait.walker.place_feet`):
   stance feet stay where they landed; swing feet follow a minimum-jerk arc to
   the next foothold, predicted from the body's velocity and turn rate;
4. the legs: :class:`~warpanim.ik.two_bone.TwoBoneIK` puts each foot end on its
   goal, knees bent toward the leg's pole; the root's 6 DOFs are the body pose.

The per-walker body and gait bookkeeping is numpy over ``N`` (no loop over
legs); the per-leg work is two kernel launches. Body frame: +Z forward, +Y up,
+X left; world units metres and seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..ik.two_bone import TwoBoneIK
from ..kernels.gait import walker as K
from ..rotations import euler_xyz, matrix_to_quat
from .gait import Gait, preset
from .terrain import Heightfield


@dataclass
class LegRig:
    """What the walker needs of a leg: joint indices, the end point in the knee's frame (m),
    the rest foothold in the body frame (m, on the ground) and the knee's pole direction (body frame)."""

    name: str
    hip: int
    knee: int
    end: np.ndarray
    home: np.ndarray
    pole: np.ndarray
    knee_dof: str | None = None


class GaitSchedule:
    """Gaits by speed: ``[(gait, max_speed), ...]``, the first whose ``max_speed`` >= |v| is chosen."""

    def __init__(self, entries):
        es = [(preset(g) if isinstance(g, str) else g, float(s)) for g, s in entries]
        if not es:
            raise ValidationError("GaitSchedule: no gaits")
        legs = es[0][0].legs
        for g, _ in es:
            if g.legs != legs:
                raise ValidationError(f"GaitSchedule: gait {g.name} has legs {g.legs}, expected {legs}")
        self.gaits = [g for g, _ in es]
        self.max_speed = np.array([s for _, s in es])
        if np.any(np.diff(self.max_speed) <= 0):
            raise ValidationError("GaitSchedule: max speeds must increase")

    def index(self, speed) -> np.ndarray:
        return np.minimum(np.searchsorted(self.max_speed, np.abs(speed)), len(self.gaits) - 1)


class Path:
    """A polyline path in X-Z (``points [P, 2]`` or ``[P, 3]``, m) followed by pure pursuit."""

    def __init__(self, points, closed: bool = False):
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or len(p) < 2:
            raise ValidationError(f"Path: points must be [P, 2] or [P, 3] with P >= 2, got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValidationError("Path: points must be finite")
        xz = p[:, [0, 2]] if p.shape[1] == 3 else p
        if closed:
            xz = np.vstack([xz, xz[:1]])
        self.points = xz
        seg = np.linalg.norm(np.diff(xz, axis=0), axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.s[-1])
        self.closed = closed

    def at(self, s) -> np.ndarray:
        """Points at arc lengths ``s`` (m), ``[..., 2]``."""
        s = np.asarray(s, float)
        s = np.mod(s, self.length) if self.closed else np.clip(s, 0, self.length)
        return np.stack([np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])], -1)

    def closest(self, xz) -> np.ndarray:
        """Arc length of the closest point for each ``xz [N, 2]``."""
        a, b = self.points[:-1], self.points[1:]
        d = b - a
        t = np.clip(np.einsum("nsk,sk->ns", xz[:, None] - a, d) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
        q = a + t[..., None] * d
        dist = np.linalg.norm(xz[:, None] - q, axis=-1)
        k = np.argmin(dist, axis=1)
        return self.s[k] + t[np.arange(len(xz)), k] * np.linalg.norm(d[k], axis=1)

    @classmethod
    def curve(cls, points, samples: int = 200, closed: bool = False) -> "Path":
        """A smooth Catmull-Rom curve through ``points`` (``[P, 2]`` x, z)."""
        p = np.asarray(points, float)
        if closed:
            ext = np.vstack([p[-1:], p, p[:2]])
        else:
            ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
        out = []
        nseg = len(ext) - 3
        for i in range(nseg):
            p0, p1, p2, p3 = ext[i : i + 4]
            t = np.linspace(0, 1, max(2, samples // nseg), endpoint=False)[:, None]
            out.append(
                0.5
                * (
                    (2 * p1)
                    + (-p0 + p2) * t
                    + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                    + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
                )
            )
        if not closed:
            out.append(ext[-2:-1])
        return cls(np.vstack(out), closed=closed)


def _yaw_matrix(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.zeros(np.shape(yaw) + (3, 3))
    m[..., 0, 0], m[..., 0, 2], m[..., 1, 1], m[..., 2, 0], m[..., 2, 2] = c, s, 1.0, -s, c
    return m


class Walker:
    """``count`` walkers of one skeleton over a terrain.

    Args:
        skeleton: a skeleton whose root has free DOFs (tx, ty, tz, rx, ry, rz) and whose legs'
            hips are children of the root.
        legs: :class:`LegRig` per leg (names must match the gaits' legs).
        gaits: a :class:`GaitSchedule` (gaits chosen by speed), a gait, or a preset name.
        stand_height: body origin over the ground when standing (m).
        foot_radius: the foot end's height above the contact point (m).
        step_height: swing apex (m); scaled by each gait's ``swing_height``.
        terrain: a :class:`~warpanim.gait.terrain.Heightfield` (default flat at 0).
        root_to_body: 3x3 rotation taking the skeleton root's axes to the body frame (+Z forward);
            e.g. a skeleton facing -Z needs a half turn about Y.
        start: ``[N, 3]`` (x, z, yaw) start poses.
        max_stride: longest stance sweep (m); faster walking shortens the period.
        blend_time: gait blend duration (s); smoothing: body filter time constant (s).
        max_accel, max_turn_accel: the body's speed (m/s^2) and turn rate (rad/s^2) reach a new
            command no faster than this.
    """

    def __init__(
        self,
        skeleton,
        legs,
        gaits,
        stand_height: float,
        foot_radius: float = 0.0,
        step_height: float = 0.1,
        terrain: Heightfield | None = None,
        root_to_body=None,
        count: int = 1,
        start=None,
        max_stride: float | None = None,
        blend_time: float = 1.0,
        smoothing: float = 0.15,
        max_accel: float = 1.5,
        max_turn_accel: float = 3.0,
    ):
        sk = skeleton
        self.skeleton = sk
        self.device = sk.device
        self.legs = list(legs)
        L = len(self.legs)
        if sk.num_dofs < 6 or [d.name for d in sk.dofs[:6]] != ["tx", "ty", "tz", "rx", "ry", "rz"]:
            raise ValidationError("Walker: the skeleton's root needs free DOFs tx, ty, tz, rx, ry, rz first")
        for leg in self.legs:
            if sk.parents[leg.hip] != 0:
                raise ValidationError(
                    f"Walker: leg {leg.name}'s hip {sk.joint_names[leg.hip]} is not a child of the root"
                )
        if isinstance(gaits, (str, Gait)):
            gaits = GaitSchedule([(gaits, math.inf)])
        self.schedule = gaits
        names = tuple(leg.name for leg in self.legs)
        if gaits.gaits[0].legs != names:
            raise ValidationError(f"Walker: the gaits' legs {gaits.gaits[0].legs} differ from the legs {names}")
        if not (stand_height > 0 and math.isfinite(stand_height)):
            raise ValidationError(f"Walker: stand_height {stand_height} must be > 0")
        self.count = N = int(count)
        self.terrain = terrain or Heightfield.flat(device=self.device)
        self.F = np.eye(3) if root_to_body is None else np.asarray(root_to_body, float).reshape(3, 3)
        self.stand_height, self.foot_radius, self.step_height = (
            float(stand_height),
            float(foot_radius),
            float(step_height),
        )
        self.blend_time, self.smoothing = float(blend_time), float(smoothing)
        self.home = np.array([leg.home for leg in self.legs], float)
        self.hip_body = np.array([self.F @ sk.offsets[leg.hip] for leg in self.legs])
        reach = np.array([np.linalg.norm(sk.offsets[leg.knee]) + np.linalg.norm(leg.end) for leg in self.legs])
        delta = self.home + [0.0, self.foot_radius, 0.0] - self.hip_body
        reach_fwd = np.sqrt(np.maximum((0.9 * reach) ** 2 - delta[:, 0] ** 2 - delta[:, 1] ** 2, 0.0))
        sweep = 2.0 * np.maximum(reach_fwd - np.abs(delta[:, 2]), 0.0)
        self.max_stride = float(max_stride) if max_stride is not None else max(float(sweep.min()), 0.02)
        self.leg_radius = float(np.max(np.linalg.norm(self.home[:, [0, 2]], axis=1)))
        # plane fit through the rest footholds: h = a + b x + c z
        A = np.stack([np.ones(L), self.home[:, 0], self.home[:, 2]], 1)
        self._fit = np.linalg.pinv(A)  # [3, L]
        self.ik = TwoBoneIK(
            sk,
            [(leg.hip, leg.knee) for leg in self.legs],
            end_offsets=[leg.end for leg in self.legs],
            knee_dofs=[leg.knee_dof for leg in self.legs],
        )
        G = self.schedule.gaits
        self._g_off = np.array([g.offsets for g in G])
        self._g_duty = np.array([g.duty for g in G])
        self._g_period = np.array([g.period for g in G])
        self._g_lift = np.array([g.swing_height for g in G])
        dev = self.device
        # state
        st = np.zeros((N, 3)) if start is None else np.asarray(start, float)
        if st.shape != (N, 3) or not np.all(np.isfinite(st)):
            raise ValidationError(f"Walker: start must be {N} finite (x, z, yaw) rows, got shape {st.shape}")
        self.time = 0.0
        self.xz = st[:, :2].copy()
        self.yaw = st[:, 2].copy()
        self.speed = np.zeros(N)
        self.turn = np.zeros(N)
        self.cmd_speed = np.zeros(N)
        self.cmd_turn = np.zeros(N)
        self.max_accel, self.max_turn_accel = float(max_accel), float(max_turn_accel)
        self.phase = np.zeros(N)
        self.gait_from = np.zeros(N, int)
        self.gait_to = np.zeros(N, int)
        self.blend = np.ones(N)
        self.forced: np.ndarray | None = None
        self.path: Path | None = None
        self._apply_gait()
        h, n = self._terrain_plane()
        self.height, self.normal = h, n
        self._body()
        dofs = np.tile(sk.pose_dofs(), (N, 1))
        self.dofs = wp.array(dofs, dtype=float, device=dev)
        feet = self._world_homes()
        feet[..., 1] = self.terrain.height(feet[..., 0], feet[..., 2])
        self._d = dict(
            home=wp.array(self.home, dtype=wp.vec3, device=dev),
            hip=wp.array(self.hip_body, dtype=wp.vec3, device=dev),
            pole=wp.array([leg.pole for leg in self.legs], dtype=wp.vec3, device=dev),
            mode=wp.zeros((N, L), dtype=wp.int32, device=dev),
            progress=wp.zeros((N, L), dtype=float, device=dev),
            liftoff=wp.array(feet, dtype=wp.vec3, device=dev),
            foot=wp.array(feet, dtype=wp.vec3, device=dev),
            foothold=wp.array(feet, dtype=wp.vec3, device=dev),
            target=wp.zeros((N, L), dtype=wp.vec3, device=dev),
            pole_w=wp.zeros((N, L), dtype=wp.vec3, device=dev),
            params=wp.zeros((N, K.P_COUNT), dtype=float, device=dev),
            root=wp.zeros((N, 6), dtype=float, device=dev),
            error=wp.zeros((N, L), dtype=float, device=dev),
            reach=wp.zeros((N, L), dtype=wp.int32, device=dev),
        )
        self._launch(0.0)

    # -- commands --------------------------------------------------------------
    def command(self, speed, turn_rate=0.0) -> None:
        """Forward speed (m/s) and turn rate (rad/s, + turns left) per walker (scalars broadcast)."""
        v = np.broadcast_to(np.asarray(speed, float), (self.count,)).copy()
        w = np.broadcast_to(np.asarray(turn_rate, float), (self.count,)).copy()
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
            raise ValidationError("Walker.command: speed and turn rate must be finite")
        self.cmd_speed, self.cmd_turn = v, w
        self.path = None

    def follow(self, path: Path, speed, lookahead: float = 1.0, max_turn: float = 1.5) -> None:
        """Follow ``path`` at ``speed`` (m/s): each step steers toward the point ``lookahead`` m ahead."""
        self.path = path
        self.path_speed = np.broadcast_to(np.asarray(speed, float), (self.count,)).copy()
        self.lookahead, self.max_turn = float(lookahead), float(max_turn)

    def set_gait(self, gait) -> None:
        """Blend to ``gait`` (a name or index into the schedule) whatever the speed; None: by speed again."""
        if gait is None:
            self.forced = None
            return
        names = [g.name for g in self.schedule.gaits]
        i = names.index(gait) if isinstance(gait, str) and gait in names else gait
        if not isinstance(i, (int, np.integer)) or not 0 <= i < len(names):
            raise ValidationError(f"Walker.set_gait: {gait!r} is not one of {names}")
        self.forced = np.full(self.count, int(i))

    # -- stepping --------------------------------------------------------------
    def _steer(self):
        p = self.path
        s = p.closest(self.xz)
        ahead = p.at(s + self.lookahead)
        d = ahead - self.xz
        want = np.arctan2(d[:, 0], d[:, 1])
        err = np.mod(want - self.yaw + np.pi, 2 * np.pi) - np.pi
        self.cmd_turn = np.clip(2.0 * err * self.path_speed / max(self.lookahead, 1e-6), -self.max_turn, self.max_turn)
        done = (~np.full(self.count, p.closed)) & (s >= p.length - 1e-3)
        self.cmd_speed = np.where(done, 0.0, self.path_speed)

    def _apply_gait(self):
        w = np.clip(self.blend, 0, 1)[:, None]
        a, b = self._g_off[self.gait_from], self._g_off[self.gait_to]
        self.offsets = a + w * (np.mod(b - a + 0.5, 1.0) - 0.5)
        w = w[:, 0]
        self.duty = (1 - w) * self._g_duty[self.gait_from] + w * self._g_duty[self.gait_to]
        base = (1 - w) * self._g_period[self.gait_from] + w * self._g_period[self.gait_to]
        sweep = (np.abs(self.speed) + np.abs(self.turn) * self.leg_radius) * self.duty
        self.period = np.maximum(np.minimum(base, self.max_stride / np.maximum(sweep, 1e-9)), 0.35 * base)
        self.lift = self.step_height * ((1 - w) * self._g_lift[self.gait_from] + w * self._g_lift[self.gait_to])

    def _world_homes(self):
        R = _yaw_matrix(self.yaw)  # heading only
        h = np.einsum("nab,lb->nla", R, self.home)
        h[..., 0] += self.xz[:, None, 0]
        h[..., 2] += self.xz[:, None, 1]
        return h

    def _terrain_plane(self):
        h = self._world_homes()
        g = self.terrain.height(h[..., 0], h[..., 2])  # [N, L]
        coef = g @ self._fit.T  # [N, 3]: a, b, c in the heading frame
        n = np.stack([-coef[:, 1], np.ones(self.count), -coef[:, 2]], 1)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return coef[:, 0], n

    def _body(self):
        """World-from-body rotation and origin from the heading, height and ground normal."""
        R = _yaw_matrix(self.yaw)
        up = np.einsum("nab,nb->na", R, self.normal)
        fwd = R[:, :, 2] - np.sum(R[:, :, 2] * up, 1, keepdims=True) * up
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        left = np.cross(up, fwd)
        self.rot = np.stack([left, up, fwd], -1)  # columns
        self.pos = np.stack([self.xz[:, 0], self.height + self.stand_height * up[:, 1], self.xz[:, 1]], 1)

    def step(self, dt: float) -> None:
        """Advance every walker by ``dt`` seconds (body, gait, feet, legs)."""
        if not dt > 0:
            raise ValidationError(f"Walker.step: dt {dt} must be > 0")
        if self.path is not None:
            self._steer()
        self.speed = self.speed + np.clip(self.cmd_speed - self.speed, -self.max_accel * dt, self.max_accel * dt)
        self.turn = self.turn + np.clip(self.cmd_turn - self.turn, -self.max_turn_accel * dt, self.max_turn_accel * dt)
        want = self.schedule.index(self.speed) if self.forced is None else self.forced
        switch = want != self.gait_to
        self.gait_from = np.where(switch, self.gait_to, self.gait_from)
        self.blend = np.where(switch, 0.0, self.blend)
        self.gait_to = want
        self.blend = np.minimum(1.0, self.blend + dt / max(self.blend_time, 1e-9))
        self._apply_gait()
        v, w = self.speed, self.turn
        y1 = self.yaw + w * dt
        small = np.abs(w) < 1e-6
        ws = np.where(small, 1.0, w)
        dx = np.where(small, np.sin(self.yaw) * v * dt, v / ws * (np.cos(self.yaw) - np.cos(y1)))
        dz = np.where(small, np.cos(self.yaw) * v * dt, v / ws * (np.sin(y1) - np.sin(self.yaw)))
        self.xz = self.xz + np.stack([dx, dz], 1)
        self.yaw = y1
        dphase = dt / self.period
        self.phase = self.phase + dphase
        self.time += dt
        h, n = self._terrain_plane()
        a = 1.0 - math.exp(-dt / max(self.smoothing, 1e-9))
        self.height = self.height + a * (h - self.height)
        self.normal = self.normal + a * (n - self.normal)
        self.normal /= np.linalg.norm(self.normal, axis=1, keepdims=True)
        self._body()
        self._launch(dphase)

    def _launch(self, dphase) -> None:
        N = self.count
        q = matrix_to_quat(self.rot, positive_real=False)
        P = np.zeros((N, K.P_COUNT))
        P[:, K.P_POS : K.P_POS + 3] = self.pos
        P[:, K.P_QUAT : K.P_QUAT + 4] = q
        P[:, K.P_YAW] = self.yaw
        P[:, K.P_SPEED] = self.speed
        P[:, K.P_TURN] = self.turn
        P[:, K.P_PHASE] = self.phase
        P[:, K.P_DPHASE] = dphase
        P[:, K.P_DUTY] = self.duty
        P[:, K.P_PERIOD] = self.period
        P[:, K.P_LIFT] = self.lift
        d = self._d
        d["params"].assign(P.astype(np.float32))
        t = self.terrain
        dev = self.device
        wp.launch(
            K.place_feet,
            (N, len(self.legs)),
            inputs=[
                d["params"],
                wp.array(self.offsets, dtype=float, device=dev),
                d["home"],
                d["hip"],
                d["pole"],
                self.foot_radius,
                t.device_heights,
                wp.vec2(*t.origin),
                t.cell,
            ],
            outputs=[d["mode"], d["progress"], d["liftoff"], d["foot"], d["foothold"], d["target"], d["pole_w"]],
            device=dev,
        )
        root_rot = self.rot @ self.F  # world from root
        root = np.concatenate([self.pos, euler_xyz(root_rot)], 1)
        d["root"].assign(root.astype(np.float32))
        wp.launch(K.write_root, (N, 6), inputs=[d["root"], 0], outputs=[self.dofs], device=dev)
        self.ik.solve_device(self.dofs, d["target"], d["pole_w"], out=self.dofs, error=d["error"], reach=d["reach"])

    # -- read back -------------------------------------------------------------
    def stance(self) -> np.ndarray:
        """Which feet are planted ``[N, L]`` (bool)."""
        return self._d["mode"].numpy() == K.STANCE

    def feet(self) -> np.ndarray:
        """Foot contact points ``[N, L, 3]`` (m, world) the feet were placed at."""
        return self._d["foot"].numpy().astype(np.float64)

    def ik_error(self) -> np.ndarray:
        """Each foot end's distance from its goal after IK ``[N, L]`` (m)."""
        return self._d["error"].numpy().astype(np.float64)

    def foot_ends(self) -> np.ndarray:
        """The foot ends where FK puts them ``[N, L, 3]`` (m, world)."""
        w = self.skeleton.fk_device(self.dofs).numpy().astype(np.float64)[:, [leg.knee for leg in self.legs]]
        ends = np.array([leg.end for leg in self.legs])
        return np.einsum("nlab,lb->nla", w[..., :3, :3], ends) + w[..., :3, 3]

    def gait_names(self) -> list[str]:
        """The gait each walker is blending toward."""
        return [self.schedule.gaits[i].name for i in self.gait_to]


def creature_legs(creature) -> list[LegRig]:
    """:class:`LegRig` for a built-in :class:`~warpanim.rig.creatures.Creature`."""
    sk = creature.skeleton
    return [
        LegRig(leg.name, leg.hip, leg.knee, sk.offsets[leg.foot].copy(), leg.home, leg.pole) for leg in creature.legs
    ]


def creature_walker(creature, gaits=None, terrain=None, count: int = 1, start=None, **kw) -> Walker:
    """A :class:`Walker` for a built-in creature; ``gaits`` defaults to its gaits by speed."""
    if gaits is None:
        gaits = default_schedule(creature.name)
    return Walker(
        creature.skeleton,
        creature_legs(creature),
        gaits,
        creature.stand_height,
        foot_radius=creature.foot_radius,
        step_height=creature.step_height,
        terrain=terrain,
        count=count,
        start=start,
        **kw,
    )


def default_schedule(name: str) -> GaitSchedule:
    """Gaits by speed for the built-in creatures (m/s): hexapod wave < 0.15 < ripple < 0.35 < tripod;
    quadruped walk < 0.8 < trot < 1.8 < canter < 2.6 < rotary gallop; biped walk < 1.6 < run."""
    if name == "hexapod":
        return GaitSchedule([("wave", 0.15), ("ripple", 0.35), ("tripod", math.inf)])
    if name == "quadruped":
        return GaitSchedule([("walk", 0.8), ("trot", 1.8), ("canter", 2.6), ("rotary_gallop", math.inf)])
    if name == "biped":
        return GaitSchedule([("biped_walk", 1.6), ("biped_run", math.inf)])
    raise ValidationError(f"no default gaits for {name!r}")


def leg_rigs(skeleton, chains: dict, skin=None, end_offsets=None, root_to_body=None, knee_dof=None, pole_up=1.0):
    """:class:`LegRig` for any skeleton (a course ``.skel``): ``chains`` maps leg names to
    ``(hip, knee)`` joint names; returns ``(legs, stand_height)`` for the skeleton's pose.

    A knee's end point is ``end_offsets[name]`` (knee frame, m), else the offset of the knee's
    first child, else the skin vertex bound mostly to the knee that lies farthest from it (the
    tip of the lower leg). Rest footholds are the pose's foot ends, dropped onto one ground plane
    at their mean height; poles point up and outward from each hip.
    """
    sk = skeleton
    F = np.eye(3) if root_to_body is None else np.asarray(root_to_body, float).reshape(3, 3)
    w = sk.fk(sk.pose_dofs())[0].astype(np.float64)
    root_inv = np.linalg.inv(w[0])
    legs = []
    for name, (hip, knee) in chains.items():
        h = sk.joint_names.index(hip) if hip in sk.joint_names else sk.original_names.index(hip)
        k = sk.joint_names.index(knee) if knee in sk.joint_names else sk.original_names.index(knee)
        if end_offsets is not None and name in end_offsets:
            end = np.asarray(end_offsets[name], float)
        elif np.any(sk.parents == k):
            end = sk.offsets[int(np.flatnonzero(sk.parents == k)[0])].copy()
        elif skin is not None:
            dom = skin.joint_indices[np.arange(skin.num_vertices), np.argmax(skin.joint_weights, 1)] == k
            if not dom.any():
                raise ValidationError(f"leg {name}: no skin vertex is bound mostly to {knee}; give end_offsets")
            local = (np.linalg.inv(skin.bind_matrices[k]) @ np.c_[skin.rest_points[dom], np.ones(dom.sum())].T).T[:, :3]
            end = local[np.argmax(np.linalg.norm(local, axis=1))]
        else:
            raise ValidationError(f"leg {name}: knee {knee} has no child; give end_offsets or a skin")
        foot_root = (root_inv @ w[k] @ np.r_[end, 1.0])[:3]
        hip_body = F @ sk.offsets[h]
        home = F @ foot_root
        out = np.array([np.sign(hip_body[0]) or 1.0, 0.0, 0.0])
        legs.append(LegRig(name, h, k, end, home, 0.6 * out + [0.0, pole_up, 0.0], knee_dof))
    ground = float(np.mean([leg.home[1] for leg in legs]))
    for leg in legs:
        leg.home = leg.home.copy()
        leg.home[1] = ground
    return legs, -ground


WASP_CHAINS = {
    f"{side.upper()}{i}": (f"hip_0{i}_{side}", f"knee_0{i}_{side}") for side in ("l", "r") for i in (1, 2, 3)
}
"""The course wasp's legs by hexapod name (``01`` is the front pair; the wasp faces -Z)."""


def wasp_walker(skeleton, skin, gaits="tripod", terrain=None, count: int = 1, start=None, **kw) -> Walker:
    """A :class:`Walker` for the course's ``wasp.skel``/``wasp.skin`` (hips and hinged knees, rz)."""
    half_turn = np.diag([-1.0, 1.0, -1.0])  # the wasp faces -Z
    legs, stand = leg_rigs(skeleton, WASP_CHAINS, skin=skin, root_to_body=half_turn, knee_dof="rz")
    legs.sort(key=lambda g: ("L1", "L2", "L3", "R1", "R2", "R3").index(g.name))
    return Walker(
        skeleton,
        legs,
        gaits,
        stand,
        step_height=0.15,
        terrain=terrain,
        root_to_body=half_turn,
        count=count,
        start=start,
        **kw,
    )
