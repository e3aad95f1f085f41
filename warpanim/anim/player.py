"""An animation player for N characters, each with its own time and speed (a VCR).

play, stop (pause + rewind), pause, rewind, seek, speed (slow motion, fast,
reverse) and looping, per instance or for all. :meth:`Player.update` steps
every clock in one launch; :meth:`Player.pose` evaluates the clip at every
instance's time into a ``[N, channels]`` device array, with a cached span
index per channel so forward play skips the binary search. The clip is any
:class:`~warpanim.anim.clip.Animation` (a keyframe ``Clip`` or a ``BakedClip``).

Everything that changes lives in :attr:`Player.state` (a :class:`PlayerState`:
time, speed, playing and loop flags per instance), which copies and assigns
back for rewind: replaying the same calls from an assigned copy gives
bit-identical poses. The span cache is left out: it only speeds the search,
and the span it leads to is the one the search would find.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .. import parallel
from ..errors import ValidationError
from ..kernels.anim import blend as K
from .clip import Animation


class PlayerState:
    """Per-instance clocks of a :class:`Player`: ``time`` (s), ``speed``, ``playing``, ``loop`` mode."""

    _fields = ("time", "speed", "playing", "loop")

    def __init__(self, time: wp.array, speed: wp.array, playing: wp.array, loop: wp.array):
        self.time, self.speed, self.playing, self.loop = time, speed, playing, loop

    def copy(self) -> "PlayerState":
        """A deep copy on the same device (for rewind and comparison)."""
        return PlayerState(*(wp.clone(getattr(self, f)) for f in self._fields))

    def assign(self, other: "PlayerState") -> None:
        """Copy ``other``'s values into this state's arrays in place (keeps graphs valid)."""
        if other.time.shape != self.time.shape:
            raise ValidationError(f"PlayerState.assign: {other.time.shape[0]} instances into {self.time.shape[0]}")
        for f in self._fields:
            wp.copy(getattr(self, f), getattr(other, f))


class Player:
    """Plays one clip (a :class:`~warpanim.anim.clip.Clip` or ``BakedClip``) for ``count`` instances.

    Args:
        loop: ``True`` wraps at the ends (default), ``False`` stops there,
            ``"extrapolate"`` lets the clock run on so the channels'
            extrapolation rules apply (a walk with ``cycle_offset`` walks on;
            a ``BakedClip`` holds its end frames unless given other rules).
    """

    def __init__(self, clip, count: int = 1, loop: bool = True, device=None):
        if not isinstance(clip, Animation):
            raise ValidationError(f"Player: clip is a {type(clip).__name__}, not a Clip or BakedClip")
        self.clip = clip
        self.count = int(count)
        if self.count < 1:
            raise ValidationError(f"count: must be >= 1, got {count}")
        self.device = clip.device if device is None else wp.get_device(device)
        n, dev = self.count, self.device
        self.state = PlayerState(
            time=wp.full(n, clip.range[0], dtype=float, device=dev),
            speed=wp.ones(n, dtype=float, device=dev),
            playing=wp.zeros(n, dtype=wp.int32, device=dev),
            loop=wp.full(n, self._mode(loop), dtype=wp.int32, device=dev),
        )
        self._pose = wp.zeros((n, clip.num_channels), dtype=float, device=dev)
        self._cache = wp.zeros((n, clip.num_channels), dtype=wp.int32, device=dev)

    # the clocks, as arrays of the state
    time = property(lambda self: self.state.time)
    speed = property(lambda self: self.state.speed)
    playing = property(lambda self: self.state.playing)
    loop = property(lambda self: self.state.loop)

    def _set(self, arr, value, which) -> None:
        host = arr.numpy()
        idx = slice(None) if which is None else np.asarray(which)
        host[idx] = value
        arr.assign(host)

    # -- the VCR ---------------------------------------------------------------
    def play(self, which=None) -> None:
        self._set(self.playing, 1, which)

    def pause(self, which=None) -> None:
        self._set(self.playing, 0, which)

    def stop(self, which=None) -> None:
        """Pause and rewind."""
        self.pause(which)
        self.rewind(which)

    def rewind(self, which=None) -> None:
        self._set(self.time, self.clip.range[0], which)

    def seek(self, t, which=None) -> None:
        """Jump to time ``t`` (s; scalar or per selected instance)."""
        t = np.asarray(t, dtype=np.float64)
        if not np.all(np.isfinite(t)):
            raise ValidationError("seek: time is not finite")
        self._set(self.time, t, which)

    def set_speed(self, s, which=None) -> None:
        """Playback rate: 1 normal, 0.25 slow motion, 2 fast, -1 reverse."""
        s = np.asarray(s, dtype=np.float64)
        if not np.all(np.isfinite(s)):
            raise ValidationError("speed: not finite")
        self._set(self.speed, s, which)

    @staticmethod
    def _mode(loop) -> int:
        if loop == "extrapolate":
            return K.LOOP_FREE
        if isinstance(loop, bool):
            return K.LOOP_WRAP if loop else K.LOOP_NONE
        raise ValidationError(f"loop: True, False or 'extrapolate', got {loop!r}")

    def set_loop(self, loop, which=None) -> None:
        self._set(self.loop, self._mode(loop), which)

    # -- per frame ---------------------------------------------------------------
    def update(self, dt: float) -> None:
        """Advance every playing clock by ``speed * dt`` seconds (one launch)."""
        if not dt >= 0:
            raise ValidationError(f"dt: must be >= 0, got {dt}")
        t0, t1 = self.clip.range
        parallel.launch(
            K.advance_time,
            self.count,
            [self.time, self.speed, self.playing, self.loop, t0, t1, float(dt)],
            device=self.device,
            cost_ns=2.0,  # per clock, one core of the build machine
        )

    def pose(self) -> wp.array:
        """The ``[N, channels]`` pose at every instance's time (device array, reused)."""
        self.clip.evaluate_device(self.time, self._pose, span_cache=self._cache)
        return self._pose

    def times(self) -> np.ndarray:
        return self.time.numpy()
