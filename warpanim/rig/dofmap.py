"""DOF mapping: virtual DOFs drive real DOFs, blend-shape weights and parameters.

(CSE169 review, "DOF mapping": one DOF curls several finger joints; one DOF
bends a joint *and* drives a corrective blend shape; DOFs drive arbitrary
parameters such as a colour.) Outputs are named ``"joint.dof"`` (real DOFs),
``"morph:NAME"`` (blend-shape weights) and ``"param:NAME"``. A driver reads
an input or an earlier output, applies ``gain * x + offset`` or
``gain * curve(x) + offset`` (a piecewise-linear set-driven key), clamps to
``[lo, hi]`` and sets, adds to or multiplies its output; drivers run in the
order added, so later ones can read earlier results (expressions). Undriven
outputs keep their defaults (the skeleton's pose, weight 0, the param's
default). All of it runs in one kernel per evaluation, split over CPU threads by character.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .. import parallel
from ..errors import ValidationError
from ..kernels.rig import dofmap as K

# cost on one core of the build machine (ns): per character, per slot copied and per driver run
SLOT_NS = 1.5
DRIVER_NS = 4.0

_MODES = {"set": K.MODE_SET, "add": K.MODE_ADD, "mul": K.MODE_MUL}


class DofMap:
    """Drivers from ``inputs`` (virtual DOF names) to a skeleton's DOFs, morphs and params."""

    def __init__(self, skeleton, inputs, morphs=(), params=None):
        self.skeleton = skeleton
        self.device = skeleton.device
        self.inputs = list(inputs)
        if len(set(self.inputs)) != len(self.inputs):
            raise ValidationError("DofMap: input names repeat")
        self.morphs = list(morphs)
        params = dict(params or {})
        self.params = list(params)
        self.outputs = (
            list(skeleton.dof_names) + [f"morph:{m}" for m in self.morphs] + [f"param:{p}" for p in self.params]
        )
        self.defaults = np.concatenate(
            [skeleton.pose_dofs(), np.zeros(len(self.morphs)), np.array([float(params[p]) for p in self.params])]
        )
        # inputs and outputs may share names (an identity map): sources look up inputs first
        self._in = {n: i for i, n in enumerate(self.inputs)}
        self._out = {n: len(self.inputs) + i for i, n in enumerate(self.outputs)}
        self.drivers: list[dict] = []
        self.keys_x: list[float] = []
        self.keys_y: list[float] = []
        self._dev = None

    @classmethod
    def identity(cls, skeleton, morphs=(), params=None, extra_inputs=()) -> "DofMap":
        """Each real DOF driven by a virtual DOF of the same name (a pass-through);
        morph ``X`` by input ``w:X``; ``extra_inputs`` are appended for further drivers."""
        m = cls(skeleton, list(skeleton.dof_names) + [f"w:{x}" for x in morphs] + list(extra_inputs), morphs, params)
        for name in skeleton.dof_names:
            m.drive(name, name)
        for x in morphs:
            m.drive(f"morph:{x}", f"w:{x}")
        return m

    @property
    def num_inputs(self) -> int:
        return len(self.inputs)

    def _src(self, name: str) -> int:
        """Slot of a source: an input of that name, else an output (to chain drivers)."""
        if name in self._in:
            return self._in[name]
        if name in self._out:
            return self._out[name]
        raise ValidationError(f"DofMap: unknown source {name!r}")

    def _dst(self, name: str) -> int:
        if name not in self._out:
            raise ValidationError(f"DofMap: unknown output {name!r} (use 'joint.dof', 'morph:NAME' or 'param:NAME')")
        return self._out[name]

    def drive(self, dst, src: str, gain=1.0, offset=0.0, lo=-math.inf, hi=math.inf, mode: str = "set") -> "DofMap":
        """``dst = clamp(gain * src + offset, lo, hi)`` (or added/multiplied with ``mode``).

        ``dst`` may be a list, with ``gain``/``offset`` scalars or one per target.
        """
        return self._add(dst, src, K.OP_LINEAR, gain, offset, lo, hi, mode, None)

    def drive_curve(
        self, dst, src: str, keys, gain=1.0, offset=0.0, lo=-math.inf, hi=math.inf, mode: str = "set"
    ) -> "DofMap":
        """``dst = clamp(gain * curve(src) + offset)``; ``keys`` are ``(x, y)`` with x increasing.

        The curve is piecewise linear between keys and constant beyond them
        (Maya's set-driven key with linear tangents).
        """
        k = np.asarray(keys, dtype=np.float64)
        if k.ndim != 2 or k.shape[1] != 2 or len(k) < 1 or not np.all(np.isfinite(k)):
            raise ValidationError("drive_curve: keys must be finite (x, y) pairs")
        if np.any(np.diff(k[:, 0]) <= 0):
            raise ValidationError("drive_curve: key x values must increase strictly")
        return self._add(dst, src, K.OP_CURVE, gain, offset, lo, hi, mode, k)

    def _add(self, dst, src, op, gain, offset, lo, hi, mode, keys):
        dsts = [dst] if isinstance(dst, str) else list(dst)
        gains = np.broadcast_to(np.asarray(gain, dtype=np.float64), (len(dsts),))
        offs = np.broadcast_to(np.asarray(offset, dtype=np.float64), (len(dsts),))
        if mode not in _MODES:
            raise ValidationError(f"DofMap: mode must be one of {sorted(_MODES)}, got {mode!r}")
        if not (lo <= hi):
            raise ValidationError(f"DofMap: clamp [{lo}, {hi}] is not ordered")
        s = self._src(src)
        start = len(self.keys_x)
        if keys is not None:
            self.keys_x += keys[:, 0].tolist()
            self.keys_y += keys[:, 1].tolist()
        for d, g, o in zip(dsts, gains, offs):
            self.drivers.append(
                dict(
                    src=s,
                    dst=self._dst(d),
                    op=op,
                    mode=_MODES[mode],
                    gain=float(g),
                    offset=float(o),
                    lo=lo,
                    hi=hi,
                    key_start=start,
                    key_count=0 if keys is None else len(keys),
                )
            )
        self._dev = None
        return self

    # -- device -----------------------------------------------------------------
    def _arrays(self):
        if self._dev is None:
            dev = self.device
            dr = self.drivers or [
                dict(src=0, dst=0, op=0, mode=0, gain=0.0, offset=0.0, lo=0.0, hi=0.0, key_start=0, key_count=0)
            ]
            col = lambda k, t: wp.array(np.array([d[k] for d in dr]), dtype=t, device=dev)  # noqa: E731
            cl = lambda k, big: wp.array(np.clip([d[k] for d in dr], -3e38, 3e38), dtype=float, device=dev)  # noqa: E731
            self._dev = dict(
                defaults=wp.array(self.defaults if len(self.defaults) else np.zeros(1), dtype=float, device=dev),
                src=col("src", wp.int32),
                dst=col("dst", wp.int32),
                op=col("op", wp.int32),
                mode=col("mode", wp.int32),
                gain=col("gain", float),
                offset=col("offset", float),
                lo=cl("lo", True),
                hi=cl("hi", True),
                key_start=col("key_start", wp.int32),
                key_count=col("key_count", wp.int32),
                keys_x=wp.array(self.keys_x or [0.0], dtype=float, device=dev),
                keys_y=wp.array(self.keys_y or [0.0], dtype=float, device=dev),
            )
        return self._dev

    def evaluate_device(
        self, inputs: wp.array, dofs: wp.array, morphs: wp.array, params: wp.array, slots: wp.array
    ) -> None:
        """Run the drivers for ``inputs [N, I]`` into the three output groups (device arrays)."""
        d = self._arrays()
        n = inputs.shape[0]
        D, M, P = self.skeleton.num_dofs, len(self.morphs), len(self.params)
        parallel.launch(
            K.evaluate_drivers,
            n,
            [
                inputs,
                d["defaults"],
                d["src"],
                d["dst"],
                d["op"],
                d["mode"],
                d["gain"],
                d["offset"],
                d["lo"],
                d["hi"],
                d["key_start"],
                d["key_count"],
                d["keys_x"],
                d["keys_y"],
                len(self.drivers),
                slots,
                D,
                dofs,
                M,
                morphs,
                P,
                params,
            ],
            device=self.device,
            cost_ns=SLOT_NS * 2 * (self.num_inputs + len(self.outputs)) + DRIVER_NS * len(self.drivers),
        )

    def evaluate(self, inputs):
        """``(dofs [N, D], morph_weights [N, M], params [N, P])`` as numpy."""
        x = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
        if x.shape[1] != self.num_inputs:
            raise ValidationError(f"inputs: expected shape (N, {self.num_inputs}), got {x.shape}")
        n = x.shape[0]
        dev = self.device
        slots = wp.empty((n, self.num_inputs + len(self.outputs)), dtype=float, device=dev)
        D, M, P = self.skeleton.num_dofs, len(self.morphs), len(self.params)
        dofs = wp.zeros((n, max(1, D)), dtype=float, device=dev)
        mw = wp.zeros((n, max(1, M)), dtype=float, device=dev)
        pr = wp.zeros((n, max(1, P)), dtype=float, device=dev)
        self.evaluate_device(wp.array(x, dtype=float, device=dev), dofs, mw, pr, slots)
        return dofs.numpy()[:, :D], mw.numpy()[:, :M], pr.numpy()[:, :P]
