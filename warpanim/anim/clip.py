"""Clips: channels for all of a character's DOFs over a time range, evaluated in batch.

Every clip implements one protocol, :class:`Animation`, which is all that
:class:`~warpanim.anim.player.Player`, :class:`ClipSet` and the state
machine use: ``num_channels``, ``range`` (``start``, ``end``, ``duration``),
``evaluate(times, derivative=False)`` and ``evaluate_device(times, out)``,
``bake(fps)``, and :meth:`Animation.channel_tables`, the clip described as
keyed channels for the batched channel kernel (:mod:`warpanim.kernels.anim.channel`).

:class:`Clip` is keyframe channels (cubic Hermite spans). :class:`BakedClip`
is a uniformly sampled ``[frames, channels]`` array with linear
interpolation between frames, as games store animation and as
:func:`warpanim.io.usd_anim.read_usd_anim` reads a ``UsdSkelAnimation``
back; its channels are linear spans (cubic coefficients ``(0, 0, p1 - p0, p0)``)
on uniform keys, so the same kernel evaluates both kinds, and a
:class:`ClipSet` mixing them plays every character's own clip in one launch.
A baked clip finds its span from ``(t - start) * fps`` rather than a search.

Times outside a clip's range follow its channels' extrapolation rules (a
baked clip's are ``constant`` unless given); a looping ``Player`` or a
looping state wraps the clock into the range first, so any clip cycles there.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import parallel
from ..device import resolve_device
from ..errors import ValidationError
from ..kernels.anim import channel as K
from .channel import EXTRAPOLATIONS, Channel, fold_time

# channel evaluation cost per channel on one core of the build machine (ns): 10k characters x
# 72 channels (wasp_walk) in 5.1-5.5 ms
CHANNEL_NS = 7.5


@dataclass
class ChannelTables:
    """One clip's channels as the channel kernel reads them (host float64 / int).

    ``K`` keys over all channels, ``C`` channels; channel ``c``'s keys are
    ``key_time[first[c] : first[c] + count[c]]`` and span ``s`` of it is row
    ``first[c] + s`` of ``coef`` (``(a, b, c, d)`` in ``u = (t - t_s) * inv_dt``;
    a channel's last row is unused).
    """

    key_time: np.ndarray  # [K]
    coef: np.ndarray  # [K, 4]
    inv_dt: np.ndarray  # [K]
    first: np.ndarray  # [C] int
    count: np.ndarray  # [C] int
    modes: np.ndarray  # [C, 2] int, EXTRAPOLATIONS indices before / after
    uniform: np.ndarray  # [C] int, 1 where the keys are evenly spaced (span from time, no search)
    ends: np.ndarray  # [C, 6]: t_first, t_last, p_first, p_last, slope before, slope after


class Animation(ABC):
    """The clip protocol: ``num_channels`` values over ``range = (start, end)`` seconds.

    Subclasses give :attr:`num_channels`, :attr:`range` and
    :meth:`channel_tables`, and set ``name`` and ``device``; evaluation,
    packing for the device and baking come from here, so every clip plays in
    a :class:`~warpanim.anim.player.Player`, a :class:`ClipSet` and a state
    machine alike.
    """

    name: str = "clip"
    device: wp.context.Device

    @property
    @abstractmethod
    def num_channels(self) -> int: ...

    @property
    @abstractmethod
    def range(self) -> tuple[float, float]: ...

    @abstractmethod
    def channel_tables(self) -> ChannelTables:
        """This clip's channels for the batched kernel (see :class:`ChannelTables`)."""

    @property
    def start(self) -> float:
        return self.range[0]

    @property
    def end(self) -> float:
        return self.range[1]

    @property
    def duration(self) -> float:
        return self.range[1] - self.range[0]

    # -- device packing ----------------------------------------------------------
    def edited(self) -> None:
        """Call after editing the clip so its device arrays are rebuilt."""
        self.__dict__.pop("_packs", None)

    def pack(self, device=None) -> "ClipSet":
        """This clip alone as a :class:`ClipSet` on ``device`` (default the clip's), cached."""
        dev = self.device if device is None else resolve_device(device)
        packs = self.__dict__.setdefault("_packs", {})
        if str(dev) not in packs:
            packs[str(dev)] = ClipSet([self], device=dev)
        return packs[str(dev)]

    @property
    def packed(self) -> "ClipSet":
        return self.pack()

    # -- evaluation ----------------------------------------------------------------
    def evaluate_device(
        self, times: wp.array, out: wp.array, derivatives: wp.array | None = None, span_cache: wp.array | None = None
    ) -> wp.array:
        """``out[n, c]`` = channel c at ``times[n]`` (device arrays on the clip's device; one launch).

        ``derivatives`` (same shape) receives d/dt; ``span_cache`` (``[N, C]`` int32)
        remembers each channel's span between calls so forward play skips the search.
        """
        clip_of = self.__dict__.get("_zeros")
        if clip_of is None or clip_of.shape[0] != times.shape[0] or clip_of.device != times.device:
            clip_of = self.__dict__["_zeros"] = wp.zeros(times.shape[0], dtype=wp.int32, device=times.device)
        return self.pack(times.device).evaluate_device(times, clip_of, out, derivatives, span_cache)

    def evaluate(self, times, derivative: bool = False) -> np.ndarray:
        """``[T, num_channels]`` values (or d/dt) at a 1-D array of times (s).

        Runs the batched device kernel, so it returns exactly (bit for bit) what a
        :class:`~warpanim.anim.player.Player` or :class:`ClipSet` gives at those times.
        """
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(t)):
            raise ValidationError(f"{self.name}: times are not finite")
        if np.any(np.abs(t) > np.finfo(np.float32).max):
            raise ValidationError(f"{self.name}: times overflow float32, the device precision")
        dev = self.device
        tw = wp.array(t, dtype=float, device=dev)
        out = wp.empty((len(t), self.num_channels), dtype=float, device=dev)
        der = wp.empty((len(t), self.num_channels), dtype=float, device=dev) if derivative else None
        self.evaluate_device(tw, out, der)
        return (der if derivative else out).numpy()

    def bake(self, fps: float, samples_per_frame: int = 8) -> "BakedClip":
        """Sample at ``fps`` over the range; ``baked.max_error`` is the largest deviation
        of the linear interpolation from this clip (checked at sub-frame samples)."""
        if not fps > 0:
            raise ValidationError(f"fps: must be > 0, got {fps}")
        t0, t1 = self.range
        nf = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
        times = t0 + np.arange(nf) / fps
        baked = BakedClip(self.evaluate(times), fps, t0, name=self.name, device=self.device)
        dense = np.linspace(t0, times[-1], (nf - 1) * samples_per_frame + 1)
        baked.max_error = float(np.abs(baked.evaluate(dense) - self.evaluate(dense)).max()) if nf > 1 else 0.0
        return baked


class ClipSet:
    """Several clips (any :class:`Animation`) with the same number of channels, packed for one launch."""

    def __init__(self, clips, device=None):
        clips = list(clips)
        if not clips:
            raise ValidationError("ClipSet: no clips")
        for i, c in enumerate(clips):
            if not isinstance(c, Animation):
                raise ValidationError(f"ClipSet: clip {i} is a {type(c).__name__}, not a Clip or BakedClip")
        C = clips[0].num_channels
        for i, c in enumerate(clips):
            if c.num_channels != C:
                raise ValidationError(f"ClipSet: clip {i} ({c.name}) has {c.num_channels} channels, clip 0 has {C}")
        self.clips = clips
        self.num_channels = C
        self.device = resolve_device(device if device is not None else clips[0].device)
        self._pack()

    def _pack(self) -> None:
        tabs = [c.channel_tables() for c in self.clips]
        key_base = np.cumsum([0] + [len(t.key_time) for t in tabs[:-1]])
        first = np.concatenate([t.first + b for t, b in zip(tabs, key_base)])
        info_i = np.column_stack(
            [
                first,
                np.concatenate([t.count for t in tabs]),
                np.concatenate([t.modes for t in tabs]),
                np.concatenate([t.uniform for t in tabs]),
            ]
        )
        dev = self.device
        self._d = dict(
            channel_base=wp.array(np.arange(len(self.clips)) * self.num_channels, dtype=wp.int32, device=dev),
            info_i=wp.array(info_i.astype(np.int32), dtype=K.vec5i, device=dev),
            info_f=wp.array(np.concatenate([t.ends for t in tabs]), dtype=K.vec6, device=dev),
            key_time=wp.array(np.concatenate([t.key_time for t in tabs]), dtype=float, device=dev),
            coef=wp.array(np.concatenate([t.coef for t in tabs]), dtype=wp.vec4, device=dev),
            inv_dt=wp.array(np.concatenate([t.inv_dt for t in tabs]), dtype=float, device=dev),
        )
        self._no_cache = wp.zeros((1, 1), dtype=wp.int32, device=dev)

    def evaluate_device(
        self,
        times: wp.array,
        clip_of: wp.array,
        out: wp.array,
        derivatives: wp.array | None = None,
        span_cache: wp.array | None = None,
    ) -> wp.array:
        """Values ``out[n, c]`` of clip ``clip_of[n]`` at ``times[n]`` (device arrays; one launch)."""
        d = self._d
        n = times.shape[0]
        C = self.num_channels
        block = 1 if self.device.is_cuda else C
        blocks = (C + block - 1) // block
        parallel.launch(
            K.evaluate_channels,
            n * blocks,
            [
                times,
                clip_of,
                d["channel_base"],
                d["info_i"],
                d["info_f"],
                d["key_time"],
                d["coef"],
                d["inv_dt"],
                int(span_cache is not None),
                span_cache if span_cache is not None else self._no_cache,
                int(derivatives is not None),
                block,
                blocks,
                out,
                derivatives if derivatives is not None else out,
            ],
            device=self.device,
            cost_ns=CHANNEL_NS * block,
        )
        return out


class Clip(Animation):
    """Keyframe channels for a character's DOFs (root translation + joint DOFs) over ``range`` (s)."""

    def __init__(self, channels, time_range=None, name: str = "clip", device=None):
        self.channels = [c if isinstance(c, Channel) else Channel(c) for c in channels]
        if not self.channels:
            raise ValidationError(f"{name}: a clip needs at least one channel")
        self.name = name
        if time_range is None:
            lo = min(c.range[0] for c in self.channels)
            hi = max(c.range[1] for c in self.channels)
            time_range = (lo, hi)
        self._range = (float(time_range[0]), float(time_range[1]))
        if not self._range[0] <= self._range[1]:
            raise ValidationError(f"{name}: range {self._range} is not ordered")
        self.device = resolve_device(device)

    @property
    def num_channels(self) -> int:
        return len(self.channels)

    @property
    def range(self) -> tuple[float, float]:
        return self._range

    @range.setter
    def range(self, value) -> None:
        self._range = (float(value[0]), float(value[1]))

    def channel_tables(self) -> ChannelTables:
        chans = self.channels
        count = np.array([ch.num_keys for ch in chans], dtype=np.int64)
        first = np.concatenate([[0], np.cumsum(count)[:-1]])
        coef = np.zeros((int(count.sum()), 4))
        inv_dt = np.zeros(int(count.sum()))
        for ch, s in zip(chans, first):
            coef[s : s + len(ch.coef)] = ch.coef
            if ch.num_keys > 1:
                inv_dt[s : s + ch.num_keys - 1] = 1.0 / np.diff(ch.times)
        return ChannelTables(
            key_time=np.concatenate([ch.times for ch in chans]),
            coef=coef,
            inv_dt=inv_dt,
            first=first,
            count=count,
            modes=np.array([[EXTRAPOLATIONS.index(r) for r in ch.extrapolate] for ch in chans]),
            uniform=np.zeros(len(chans), dtype=np.int64),
            ends=np.array(
                [[ch.times[0], ch.times[-1], ch.values[0], ch.values[-1], ch.v_in[0], ch.v_out[-1]] for ch in chans]
            ),
        )


class BakedClip(Animation):
    """Uniform samples ``frames [F, C]`` at ``fps`` from ``start`` (s), linear between frames.

    Args:
        extrapolate: ``(before, after)`` rules for every channel, as for a
            :class:`~warpanim.anim.channel.Channel`; default constant (the end
            frames hold). ``linear`` continues the end spans' slopes.
    """

    def __init__(
        self,
        frames,
        fps: float,
        start: float = 0.0,
        name: str = "baked",
        extrapolate=("constant", "constant"),
        device=None,
    ):
        f = np.asarray(frames, dtype=np.float64)
        if f.ndim != 2 or len(f) == 0 or f.shape[1] == 0:
            raise ValidationError(f"{name}: frames must be [F, C] with F, C >= 1, got {f.shape}")
        if not np.all(np.isfinite(f)):
            raise ValidationError(f"{name}: frames are not finite")
        if not (np.isfinite(fps) and fps > 0):
            raise ValidationError(f"{name}: fps must be > 0, got {fps}")
        if not np.isfinite(start):
            raise ValidationError(f"{name}: start {start} is not finite")
        self.frames, self.fps, self.name = f, float(fps), name
        self._start = float(start)
        self.set_extrapolation(*extrapolate)
        self.device = resolve_device(device)
        self.max_error = 0.0

    def set_extrapolation(self, before: str, after: str) -> None:
        for r in (before, after):
            if r not in EXTRAPOLATIONS:
                raise ValidationError(
                    f"{self.name}: unknown extrapolation {r!r}; use one of {', '.join(EXTRAPOLATIONS)}"
                )
        self.extrapolate = (before, after)
        self.edited()

    @property
    def num_channels(self) -> int:
        return self.frames.shape[1]

    @property
    def num_frames(self) -> int:
        return self.frames.shape[0]

    @property
    def range(self) -> tuple[float, float]:
        return self._start, self._start + (len(self.frames) - 1) / self.fps

    def _end_slopes(self) -> tuple[np.ndarray, np.ndarray]:
        f = self.frames
        if len(f) == 1:
            return np.zeros(f.shape[1]), np.zeros(f.shape[1])
        return (f[1] - f[0]) * self.fps, (f[-1] - f[-2]) * self.fps

    def channel_tables(self) -> ChannelTables:
        f = self.frames.T  # [C, F]: channel-major, as the kernel's key blocks
        C, F = f.shape
        t0, t1 = self.range
        coef = np.zeros((C, F, 4))
        coef[:, :-1, 2] = f[:, 1:] - f[:, :-1]
        coef[:, :-1, 3] = f[:, :-1]
        inv_dt = np.zeros((C, F))
        inv_dt[:, :-1] = self.fps
        s0, s1 = self._end_slopes()
        return ChannelTables(
            key_time=np.tile(self._start + np.arange(F) / self.fps, C),
            coef=coef.reshape(-1, 4),
            inv_dt=inv_dt.reshape(-1),
            first=np.arange(C) * F,
            count=np.full(C, F),
            modes=np.tile([EXTRAPOLATIONS.index(r) for r in self.extrapolate], (C, 1)),
            uniform=np.ones(C, dtype=np.int64),
            ends=np.column_stack([np.full(C, t0), np.full(C, t1), f[:, 0], f[:, -1], s0, s1]),
        )

    def interpolate(self, times, derivative: bool = False) -> np.ndarray:
        """``[T, C]`` values (or d/dt) in float64 numpy: the host reference for the kernel."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        f, F = self.frames, len(self.frames)
        if F == 1:
            return np.zeros((len(t), f.shape[1])) if derivative else np.repeat(f, len(t), axis=0)
        t0, t1 = self.range
        tm, mode, r, sign = fold_time(t, t0, t1, *self.extrapolate)
        before = (t < t0)[:, None]
        i = np.clip(np.floor((tm - t0) * self.fps).astype(int), 0, F - 2)
        u = ((tm - t0) * self.fps - i)[:, None]
        span = f[i + 1] - f[i]
        s0, s1 = self._end_slopes()
        m = mode[:, None]
        if derivative:
            val = sign[:, None] * span * self.fps
            val = np.where(m == 0, 0.0, val)
            return np.where(m == 1, np.where(before, s0, s1), val)
        shift = np.where(m == EXTRAPOLATIONS.index("cycle_offset"), r[:, None] * (f[-1] - f[0]), 0.0)
        val = f[i] + u * span + shift
        lin = np.where(before, f[0] + s0 * (t - t0)[:, None], f[-1] + s1 * (t - t1)[:, None])
        val = np.where(m == 1, lin, val)
        return np.where(m == 0, np.where(before, f[0], f[-1]), val)
