"""Root motion: a clip's travel over the ground as a separate track, and an in-place clip.

Game runtimes (Unity's Mecanim "root motion", Unreal's root-motion
extraction, ozz-animation's motion-extraction sample) take the root joint's
trajectory out of a locomotion clip, play the clip in place, and move the
character's world transform by the trajectory's deltas, so the character
controller owns where the character is (it can steer, collide, loop the
clip forever without snapping back).

Here, with the root's local transform ``L(t) = [R(t), p(t)]`` (the root has
no parent, so this is its world transform in the clip's frame) and the up
axis ``u`` (Y, DESIGN.md):

- the track is ``T(t) = [R_u(yaw(t)), g(t)]``: ``g = p - (p.u) u`` the
  ground-plane position (m) and ``yaw`` the twist of ``R`` about ``u`` (rad,
  ``2 atan2(q_v.u, q_w)`` of its quaternion; the same twist whichever side
  the swing is on), unwrapped over time;
- the in-place clip's root is ``T(t)^-1 L(t)``: its height, pitch and roll
  stay, its ground position is 0 and its heading 0.

So ``T(t) FK_in_place(t) = FK(t)`` for every joint. Played in a loop, the
track continues cycle after cycle (``T(t + k P) = C^k T(t)`` with the cycle
transform ``C = T(end) T(start)^-1`` and period ``P``), as the clock of a
character controller does with :meth:`RootTrack.delta`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ValidationError
from ..rotations import euler_from_matrix, matrix_to_quat
from .clip import BakedClip

_UNITS = {(1.0, 0.0, 0.0): 0, (0.0, 1.0, 0.0): 1, (0.0, 0.0, 1.0): 2}


def _about(axis: int, angle) -> np.ndarray:
    """Rotations ``[T, 3, 3]`` about coordinate axis ``axis`` by ``angle`` ``[T]`` (rad)."""
    angle = np.atleast_1d(np.asarray(angle, dtype=np.float64))
    m = np.zeros((len(angle), 3, 3))
    p, q = (axis + 1) % 3, (axis + 2) % 3
    m[:, axis, axis] = 1.0
    m[:, p, p] = m[:, q, q] = np.cos(angle)
    m[:, q, p] = np.sin(angle)
    m[:, p, q] = -np.sin(angle)
    return m


@dataclass
class RootTrack:
    """A root trajectory sampled at ``times`` (s): ground-plane ``position`` ``[F, 3]`` (m,
    the clip's frame; its up component is 0) and ``yaw`` ``[F]`` (rad about axis ``up``,
    0 x, 1 y, 2 z; unwrapped). Linear between samples."""

    times: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    up: int = 1

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    def _local(self, t: np.ndarray) -> np.ndarray:
        """``T(t)`` for ``t`` inside ``[start, end]`` (clamped), ``[T, 4, 4]``."""
        t = np.clip(t, self.start, self.end)
        pos = np.stack([np.interp(t, self.times, self.position[:, k]) for k in range(3)], 1)
        m = np.zeros((len(t), 4, 4))
        m[:, :3, :3] = _about(self.up, np.interp(t, self.times, self.yaw))
        m[:, :3, 3] = pos
        m[:, 3, 3] = 1.0
        return m

    def cycle(self) -> np.ndarray:
        """``C = T(end) T(start)^-1``: how far one play of the clip carries the character."""
        a, b = self._local(np.array([self.start, self.end]))
        return b @ np.linalg.inv(a)

    def matrices(self, times, loop: bool = False) -> np.ndarray:
        """``T(t)`` ``[T, 4, 4]`` at ``times`` (s); outside the range it holds the ends, or with
        ``loop`` continues cycle after cycle (``C^k T(t - k P)``)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if not loop or self.end <= self.start:
            return self._local(t)
        period = self.end - self.start
        k = np.floor((t - self.start) / period)
        u = t - k * period
        base = self._local(u)
        c = self.cycle()
        out = np.empty_like(base)
        for kk in np.unique(k):
            sel = k == kk
            out[sel] = np.linalg.matrix_power(c, int(kk)) @ base[sel]
        return out

    def delta(self, t0: float, t1: float, loop: bool = True) -> np.ndarray:
        """``T(t0)^-1 T(t1)`` ``[4, 4]``: the motion from ``t0`` to ``t1`` in the character's frame
        at ``t0`` (what a controller multiplies its world transform by each step)."""
        a, b = self.matrices([t0, t1], loop=loop)
        return np.linalg.inv(a) @ b


def _root_layout(skeleton, root: int):
    a, b = skeleton.dof_start[root], skeleton.dof_start[root + 1]
    dofs = list(range(a, b))
    trans = [d for d in dofs if skeleton.dofs[d].kind == "translate"]
    rots = [d for d in dofs if skeleton.dofs[d].kind == "rotate"]
    t_axes = {_UNITS.get(skeleton.dofs[d].axis) for d in trans}
    r_axes = [_UNITS.get(skeleton.dofs[d].axis) for d in rots]
    if skeleton.parents[root] != -1:
        raise ValidationError(f"root motion: joint {skeleton.joint_names[root]} is not a root")
    if t_axes != {0, 1, 2} or len(trans) != 3 or sorted(r_axes, key=str) != [0, 1, 2] or len(rots) != 3:
        raise ValidationError(
            f"root motion: the root {skeleton.joint_names[root]} needs translations along x, y, z and "
            f"rotations about x, y, z (any order); it has {[skeleton.dofs[d].name for d in dofs]}"
        )
    return trans, rots, r_axes


def _samples(clip, fps):
    if isinstance(clip, BakedClip) and fps is None:
        return clip.start + np.arange(clip.num_frames) / clip.fps, clip.frames.astype(np.float64), clip.fps
    fps = 30.0 if fps is None else float(fps)
    if not fps > 0:
        raise ValidationError(f"fps: must be > 0, got {fps}")
    n = int(np.floor(clip.duration * fps + 1e-9)) + 1
    t = clip.start + np.arange(n) / fps
    return t, clip.evaluate(t).astype(np.float64), fps


def extract_root_motion(skeleton, clip, fps: float | None = None, up: str = "y", root: int = 0):
    """Split ``clip`` into ``(RootTrack, in-place BakedClip)`` (see the module docstring).

    Args:
        skeleton: the clip's skeleton; its ``root`` joint needs DOFs ``tx ty tz``
            and three rotations about x, y, z in any order (a free root: the
            course's, a BVH root).
        clip: any :class:`~warpanim.anim.clip.Animation`; a ``BakedClip`` keeps
            its frames, others are sampled at ``fps`` (default 30) over their range.
        up: the up axis (``"x"``, ``"y"`` or ``"z"``); the ground plane is normal to it.

    The in-place clip has the same frames except the root's DOFs, which
    reproduce ``T(t)^-1 L_root(t)`` (rotation angles unwrapped over time), at the
    same rate, starting at the same time.
    """
    if up not in ("x", "y", "z"):
        raise ValidationError(f"up: 'x', 'y' or 'z', got {up!r}")
    if clip.num_channels != skeleton.num_dofs:
        raise ValidationError(
            f"root motion: the clip has {clip.num_channels} channels, the skeleton {skeleton.num_dofs} DOFs"
        )
    trans, rots, r_axes = _root_layout(skeleton, root)
    u = "xyz".index(up)
    times, frames, rate = _samples(clip, fps)
    # the root's matrix in float64 from its DOFs (FK is float32), as FK composes it
    R = np.repeat(np.eye(3)[None], len(times), 0)
    for d, ax in zip(rots, r_axes):
        R = _about(ax, np.clip(frames[:, d], skeleton.dof_min[d], skeleton.dof_max[d])) @ R
    p = skeleton.offsets[root][None].repeat(len(times), 0)
    for d in trans:
        p[:, _UNITS[skeleton.dofs[d].axis]] += np.clip(frames[:, d], skeleton.dof_min[d], skeleton.dof_max[d])
    q = matrix_to_quat(R)
    yaw = np.unwrap(2.0 * np.arctan2(q[:, u], q[:, 3]))
    ground = p.copy()
    ground[:, u] = 0.0
    track = RootTrack(times, ground, yaw, u)
    # the in-place root: T^-1 L = [R_u(-yaw) R, R_u(-yaw)(p - g)]
    inv = _about(u, -yaw)
    R2 = inv @ R
    p2 = np.einsum("tab,tb->ta", inv, p - ground)
    out = frames.copy()
    for d in trans:
        out[:, d] = p2[:, _UNITS[skeleton.dofs[d].axis]] - skeleton.offsets[root][_UNITS[skeleton.dofs[d].axis]]
    angles = np.unwrap(euler_from_matrix(R2, r_axes), axis=0)
    # keep each angle on the revolution of the original DOF at the first frame
    first = frames[0, rots]
    angles += 2 * np.pi * np.round((first - angles[0]) / (2 * np.pi))
    out[:, rots] = angles
    in_place = BakedClip(out, rate, times[0], name=f"{getattr(clip, 'name', 'clip')}_in_place", device=clip.device)
    return track, in_place


def root_motion_pose(skeleton, in_place, track: RootTrack, times, world=None, loop: bool = False) -> np.ndarray:
    """World matrices ``[T, J, 4, 4]``: ``world T(t) FK(in_place(t))`` (``world`` a 4x4, default
    the identity). With ``loop`` the in-place clip wraps into its range and the track
    continues cycle after cycle, so a walk walks on."""
    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    w = np.eye(4) if world is None else np.asarray(world, dtype=np.float64)
    if w.shape != (4, 4):
        raise ValidationError(f"world: a 4x4 matrix, got shape {w.shape}")
    tc = t
    if loop and track.end > track.start:
        period = track.end - track.start
        tc = track.start + np.mod(t - track.start, period)
    fk = skeleton.fk(in_place.evaluate(tc)).astype(np.float64)
    return np.einsum("ab,tbc,tjcd->tjad", w, track.matrices(t, loop=loop), fk)


class RootMotionPlayer:
    """One character playing an in-place clip while its world transform follows the track.

    ``world`` (4x4, column vectors) is the character controller's transform; each
    :meth:`step` multiplies it by the track's motion over the step
    (:meth:`RootTrack.delta`), so the game may also move or turn it in between.
    """

    def __init__(self, skeleton, in_place, track: RootTrack, world=None, loop: bool = True):
        self.skeleton, self.clip, self.track, self.loop = skeleton, in_place, track, loop
        self.time = track.start
        w = np.eye(4) if world is None else np.asarray(world, dtype=np.float64)
        # the controller's transform at the clip's first frame is world; the track starts there
        self.world = w @ track.matrices([track.start])[0]

    def step(self, dt: float) -> None:
        t1 = self.time + float(dt)
        self.world = self.world @ self.track.delta(self.time, t1, loop=self.loop)
        self.time = t1

    def joint_matrices(self) -> np.ndarray:
        """World matrices ``[J, 4, 4]`` of the joints now: ``world FK(in_place(t))``."""
        t = self.time
        if self.loop and self.track.end > self.track.start:
            t = self.track.start + np.mod(t - self.track.start, self.track.end - self.track.start)
        fk = self.skeleton.fk(self.clip.evaluate([t]))[0].astype(np.float64)
        return np.einsum("ab,jbc->jac", self.world, fk)
