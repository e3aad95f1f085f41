"""Gaits: the period, the duty factor and each leg's phase offset (CSE169 review, "Locomotion").

A gait is a cycle of period ``T`` (s). Leg ``i`` is at phase
``phi_i(t) = frac(t / T - offset_i)``: it touches down when ``phi_i = 0``,
stays on the ground (stance) while ``phi_i < duty`` and swings through the air
for the rest of the cycle. The duty factor is the stance fraction of the cycle,
strictly between 0 and 1.

Presets (offsets are fractions of the cycle at which each foot touches down;
L/R left/right, F/H fore/hind, hexapod legs 1 front to 3 back):

=============  ======  ================================================  =====
gait           legs    touch-down offsets                                duty
=============  ======  ================================================  =====
walk           4       LH 0, LF 0.25, RH 0.5, RF 0.75 (lateral sequence)  0.75
trot           4       LF 0, RH 0 / RF 0.5, LH 0.5 (diagonal pairs)       0.5
pace           4       LF 0, LH 0 / RF 0.5, RH 0.5 (lateral pairs)        0.5
canter         4       LH 0, RH 0.3, LF 0.3, RF 0.6 (three beats)         0.4
rotary_gallop  4       LH 0, RH 0.1, RF 0.5, LF 0.6 (LH-RH-RF-LF)         0.3
tripod         6       L1 L3 R2 0 / R1 R3 L2 0.5                          1/2
ripple         6       L3 0, L2 1/3, L1 2/3; R3 1/2, R2 5/6, R1 1/6       2/3
wave           6       L3 0, L2 1/6, L1 2/6, R3 3/6, R2 4/6, R1 5/6       5/6
biped_walk     2       L 0, R 0.5                                         0.6
biped_run      2       L 0, R 0.5                                         0.35
=============  ======  ================================================  =====

Quadruped numbers are Hildebrand's footfall conventions (the walk is the one
the issue gives); the hexapod ones are the insect gaits: the tripod always
has 3 feet down, the ripple 4 and the back-to-front wave 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ValidationError

QUADRUPED_LEGS = ("LF", "RF", "LH", "RH")
HEXAPOD_LEGS = ("L1", "L2", "L3", "R1", "R2", "R3")
BIPED_LEGS = ("L", "R")


@dataclass
class Gait:
    """A gait: ``period`` (s), ``duty`` (stance fraction, in (0, 1)), ``offsets`` (one per leg, in
    cycles: the phase at which that leg touches down), for legs named ``legs``."""

    name: str
    period: float
    duty: float
    legs: tuple
    offsets: np.ndarray = field(default=None)
    swing_height: float = 1.0  # swing apex as a fraction of the walker's step height

    def __post_init__(self):
        self.legs = tuple(self.legs)
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValidationError(f"gait {self.name}: period {self.period} s must be > 0")
        if not (math.isfinite(self.duty) and 0.0 < self.duty < 1.0):
            raise ValidationError(f"gait {self.name}: duty factor {self.duty} must be strictly between 0 and 1")
        o = np.asarray(self.offsets, dtype=np.float64).reshape(-1)
        if o.shape != (len(self.legs),):
            raise ValidationError(f"gait {self.name}: {o.size} offsets for {len(self.legs)} legs")
        if not np.all(np.isfinite(o)):
            raise ValidationError(f"gait {self.name}: offsets must be finite")
        self.offsets = np.mod(o, 1.0)

    @property
    def num_legs(self) -> int:
        return len(self.legs)

    def offset(self, leg: str) -> float:
        return float(self.offsets[self.legs.index(leg)])

    def phase(self, t) -> np.ndarray:
        """Leg phases ``[..., L]`` in [0, 1) at times ``t`` (s); 0 is touch-down."""
        t = np.asarray(t, dtype=np.float64)[..., None]
        return np.mod(t / self.period - self.offsets, 1.0)

    def stance(self, t) -> np.ndarray:
        """Which feet are on the ground ``[..., L]`` (bool) at times ``t``."""
        return self.phase(t) < self.duty

    def stride_length(self, speed: float) -> float:
        """Distance the body covers in one cycle at ``speed`` m/s (m); a stance foot sweeps ``duty`` of it."""
        return speed * self.period

    def blend(self, other: "Gait", w: float) -> "Gait":
        """The gait ``w`` of the way from this one to ``other`` (same legs): period and duty
        linearly, each offset along the shorter way round the cycle."""
        if other.legs != self.legs:
            raise ValidationError(f"blend {self.name} -> {other.name}: the legs differ ({self.legs} vs {other.legs})")
        w = float(np.clip(w, 0.0, 1.0))
        d = np.mod(other.offsets - self.offsets + 0.5, 1.0) - 0.5
        return Gait(
            f"{self.name}>{other.name}",
            (1 - w) * self.period + w * other.period,
            (1 - w) * self.duty + w * other.duty,
            self.legs,
            self.offsets + w * d,
            (1 - w) * self.swing_height + w * other.swing_height,
        )

    def with_legs(self, legs) -> "Gait":
        """The same gait for legs named differently (in the preset's order)."""
        if len(legs) != self.num_legs:
            raise ValidationError(f"gait {self.name}: {len(legs)} legs given, the gait has {self.num_legs}")
        return Gait(self.name, self.period, self.duty, tuple(legs), self.offsets.copy(), self.swing_height)


def _q(name, period, duty, **off):
    return Gait(name, period, duty, QUADRUPED_LEGS, [off[k] for k in QUADRUPED_LEGS])


def _h(name, period, duty, **off):
    return Gait(name, period, duty, HEXAPOD_LEGS, [off[k] for k in HEXAPOD_LEGS])


def presets() -> dict[str, Gait]:
    """Fresh copies of every preset, by name (see the module's table)."""
    return {
        "walk": _q("walk", 1.2, 0.75, LH=0.0, LF=0.25, RH=0.5, RF=0.75),
        "trot": _q("trot", 0.7, 0.5, LF=0.0, RH=0.0, RF=0.5, LH=0.5),
        "pace": _q("pace", 0.7, 0.5, LF=0.0, LH=0.0, RF=0.5, RH=0.5),
        "canter": _q("canter", 0.6, 0.4, LH=0.0, RH=0.3, LF=0.3, RF=0.6),
        "rotary_gallop": _q("rotary_gallop", 0.45, 0.3, LH=0.0, RH=0.1, RF=0.5, LF=0.6),
        "tripod": _h("tripod", 0.8, 1.0 / 2.0, L1=0.0, L3=0.0, R2=0.0, R1=0.5, R3=0.5, L2=0.5),
        "ripple": _h("ripple", 1.0, 2.0 / 3.0, L3=0.0, L2=1 / 3, L1=2 / 3, R3=0.5, R2=5 / 6, R1=1 / 6),
        "wave": _h("wave", 1.5, 5.0 / 6.0, L3=0.0, L2=1 / 6, L1=2 / 6, R3=3 / 6, R2=4 / 6, R1=5 / 6),
        "biped_walk": Gait("biped_walk", 1.0, 0.6, BIPED_LEGS, [0.0, 0.5]),
        "biped_run": Gait("biped_run", 0.6, 0.35, BIPED_LEGS, [0.0, 0.5]),
    }


def preset(name: str, legs=None) -> Gait:
    """The preset ``name`` (``walk``, ``trot``, ``tripod``...), optionally renamed to ``legs``."""
    p = presets()
    if name not in p:
        raise ValidationError(f"unknown gait {name!r}; presets: {', '.join(p)}")
    return p[name] if legs is None else p[name].with_legs(legs)
