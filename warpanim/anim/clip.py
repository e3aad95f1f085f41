"""Clips: channels for all of a character's DOFs over a time range, evaluated in batch.

:class:`Clip` packs its channels into flat device arrays (rebuilt after an
edit) and evaluates ``[instances x channels]`` in one launch at per-instance
times. :class:`ClipSet` packs several clips with the same channel count so a
crowd or a state machine evaluates every character's own clip in one launch.
:class:`BakedClip` is a uniformly sampled ``[frames, channels]`` array with
linear interpolation between frames, as games store animation.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..device import resolve_device
from ..errors import ValidationError
from ..kernels import channel as K
from .channel import EXTRAPOLATIONS, Channel


class ClipSet:
    """Several clips with the same number of channels, packed for one launch."""

    def __init__(self, clips, device=None):
        clips = list(clips)
        if not clips:
            raise ValidationError("ClipSet: no clips")
        C = clips[0].num_channels
        for i, c in enumerate(clips):
            if c.num_channels != C:
                raise ValidationError(f"ClipSet: clip {i} has {c.num_channels} channels, clip 0 has {C}")
        self.clips = clips
        self.num_channels = C
        self.device = resolve_device(device if device is not None else clips[0].device)
        self._pack()

    def _pack(self) -> None:
        chans = [ch for c in self.clips for ch in c.channels]
        counts = np.array([ch.num_keys for ch in chans], dtype=np.int32)
        start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32)
        times = np.concatenate([ch.times for ch in chans])
        values = np.concatenate([ch.values for ch in chans])
        coef = np.zeros((len(times), 4))
        for ch, s in zip(chans, start):
            coef[s : s + len(ch.coef)] = ch.coef
        inv_dt = np.zeros(len(times))
        for ch, s in zip(chans, start):
            if ch.num_keys > 1:
                inv_dt[s : s + ch.num_keys - 1] = 1.0 / np.diff(ch.times)
        info_i = np.stack([start, counts, [EXTRAPOLATIONS.index(ch.extrapolate[0]) for ch in chans], [EXTRAPOLATIONS.index(ch.extrapolate[1]) for ch in chans]], 1)
        info_f = np.array([[ch.times[0], ch.times[-1], ch.values[0], ch.values[-1], ch.v_in[0], ch.v_out[-1]] for ch in chans])
        dev = self.device
        self._d = dict(
            channel_base=wp.array(np.arange(len(self.clips)) * self.num_channels, dtype=wp.int32, device=dev),
            info_i=wp.array(info_i.astype(np.int32), dtype=wp.vec4i, device=dev),
            info_f=wp.array(info_f, dtype=K.vec6, device=dev),
            key_time=wp.array(times, dtype=float, device=dev),
            coef=wp.array(coef, dtype=wp.vec4, device=dev),
            inv_dt=wp.array(inv_dt, dtype=float, device=dev),
        )

    def evaluate_device(self, times: wp.array, clip_of: wp.array, out: wp.array, derivatives: wp.array | None = None, span_cache: wp.array | None = None) -> wp.array:
        """Values ``out[n, c]`` of clip ``clip_of[n]`` at ``times[n]`` (device arrays; one launch)."""
        d = self._d
        n = times.shape[0]
        C = self.num_channels
        block = 1 if self.device.is_cuda else C
        blocks = (C + block - 1) // block
        wp.launch(
            K.evaluate_channels,
            n * blocks,
            inputs=[
                times, clip_of, d["channel_base"], d["info_i"], d["info_f"], d["key_time"], d["coef"], d["inv_dt"],
                int(span_cache is not None), span_cache if span_cache is not None else wp.zeros((1, 1), dtype=wp.int32, device=self.device),
                int(derivatives is not None),
                block,
                blocks,
            ],
            outputs=[out, derivatives if derivatives is not None else out],
            device=self.device,
        )
        return out


class Clip:
    """Channels for a character's DOFs (root translation + joint DOFs) over ``range`` (s)."""

    def __init__(self, channels, time_range=None, name: str = "clip", device=None):
        self.channels = [c if isinstance(c, Channel) else Channel(c) for c in channels]
        if not self.channels:
            raise ValidationError(f"{name}: a clip needs at least one channel")
        self.name = name
        if time_range is None:
            lo = min(c.range[0] for c in self.channels)
            hi = max(c.range[1] for c in self.channels)
            time_range = (lo, hi)
        self.range = (float(time_range[0]), float(time_range[1]))
        if not self.range[0] <= self.range[1]:
            raise ValidationError(f"{name}: range {self.range} is not ordered")
        self.device = resolve_device(device)
        self._set = None

    @property
    def num_channels(self) -> int:
        return len(self.channels)

    @property
    def duration(self) -> float:
        return self.range[1] - self.range[0]

    def edited(self) -> None:
        """Call after editing channels so the device arrays are rebuilt."""
        self._set = None

    @property
    def packed(self) -> ClipSet:
        if self._set is None:
            self._set = ClipSet([self], device=self.device)
        return self._set

    def evaluate(self, times, derivative: bool = False) -> np.ndarray:
        """``[T, num_channels]`` values (or time derivatives) at a 1-D array of times (s)."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(t)):
            raise ValidationError("times: not finite")
        dev = self.device
        tw = wp.array(t, dtype=float, device=dev)
        zero = wp.zeros(len(t), dtype=wp.int32, device=dev)
        out = wp.empty((len(t), self.num_channels), dtype=float, device=dev)
        der = wp.empty((len(t), self.num_channels), dtype=float, device=dev) if derivative else None
        self.packed.evaluate_device(tw, zero, out, der)
        return (der if derivative else out).numpy()

    def bake(self, fps: float, samples_per_frame: int = 8) -> "BakedClip":
        """Sample at ``fps`` over the range; ``baked.max_error`` is the largest deviation
        of the linear interpolation from the curves (checked at sub-frame samples)."""
        if not fps > 0:
            raise ValidationError(f"fps: must be > 0, got {fps}")
        t0, t1 = self.range
        nf = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
        times = t0 + np.arange(nf) / fps
        baked = BakedClip(self.evaluate(times), fps, t0, name=self.name)
        dense = np.linspace(t0, times[-1], (nf - 1) * samples_per_frame + 1)
        baked.max_error = float(np.abs(baked.evaluate(dense) - self.evaluate(dense)).max()) if nf > 1 else 0.0
        return baked


class BakedClip:
    """Uniform samples ``frames [F, C]`` at ``fps`` from ``start`` (s); linear between frames,
    constant beyond the ends."""

    def __init__(self, frames, fps: float, start: float = 0.0, name: str = "baked"):
        f = np.asarray(frames, dtype=np.float64)
        if f.ndim != 2 or len(f) == 0:
            raise ValidationError(f"{name}: frames must be [F, C], got {f.shape}")
        if not np.all(np.isfinite(f)):
            raise ValidationError(f"{name}: frames are not finite")
        self.frames, self.fps, self.start, self.name = f, float(fps), float(start), name
        self.max_error = 0.0

    @property
    def num_channels(self) -> int:
        return self.frames.shape[1]

    @property
    def range(self) -> tuple[float, float]:
        return self.start, self.start + (len(self.frames) - 1) / self.fps

    def evaluate(self, times) -> np.ndarray:
        x = (np.asarray(times, dtype=np.float64).reshape(-1) - self.start) * self.fps
        x = np.clip(x, 0, len(self.frames) - 1)
        i = np.minimum(np.floor(x).astype(int), len(self.frames) - 2) if len(self.frames) > 1 else np.zeros(len(x), int)
        u = (x - i)[:, None]
        if len(self.frames) == 1:
            return np.repeat(self.frames, len(x), axis=0)
        return (1 - u) * self.frames[i] + u * self.frames[i + 1]
