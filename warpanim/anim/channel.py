"""Keyframe channels: cubic Hermite spans with tangent and extrapolation rules.

(CSE169 review, "Keyframe animation"; FORMATS.md, ``.anim``.) A span from
``(t0, p0, v0)`` to ``(t1, p1, v1)`` with ``u = (t - t0) / (t1 - t0)`` is
``x = a u^3 + b u^2 + c u + d`` where ``[a b c d]^T = H [p0 p1 (t1-t0)v0 (t1-t0)v1]^T``
and ``H = [[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]]``.
Coefficients are computed when the channel is built or edited, never when
it is evaluated; an edit recomputes only the spans it affects.

Tangent rules: ``flat`` (0), ``linear`` (slope to the neighbouring key on
that side), ``smooth`` (``(p_next - p_prev) / (t_next - t_prev)``, linear at
the first and last key), or a number. Extrapolation before the first and
after the last key: ``constant``, ``linear`` (along the end key's own
tangent), ``cycle``, ``cycle_offset`` (each repeat shifted by
``last - first`` value) and ``bounce`` (every other repeat mirrored in time).
A channel with one key is constant.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ValidationError

HERMITE = np.array([[2.0, -2.0, 1.0, 1.0], [-3.0, 3.0, -2.0, -1.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
TANGENTS = ("flat", "linear", "smooth")
EXTRAPOLATIONS = ("constant", "linear", "cycle", "cycle_offset", "bounce")


def fold_time(t: np.ndarray, t0: float, t1: float, before: str, after: str):
    """Map times into ``[t0, t1]`` by the extrapolation rules (host, float64; ``t1 > t0``).

    Returns ``(tm, mode, repeats, sign)``: the time to evaluate inside the range,
    the rule that applied (-1 inside the range, else its index in
    :data:`EXTRAPOLATIONS`), how many whole ranges ``t`` lies past ``t0``
    (``cycle_offset`` shifts by that many ``last - first``), and -1 where a
    ``bounce`` runs backwards (the derivative's sign). ``constant`` and
    ``linear`` clamp ``tm``; the caller replaces their values.
    """
    L = t1 - t0
    mode = np.where(t < t0, EXTRAPOLATIONS.index(before), np.where(t > t1, EXTRAPOLATIONS.index(after), -1))
    r = np.floor((t - t0) / L)
    u = (t - t0) - r * L
    back = (mode == EXTRAPOLATIONS.index("bounce")) & ((r % 2) == 1)
    tm = np.where(mode >= EXTRAPOLATIONS.index("cycle"), np.where(back, t1 - u, t0 + u), np.clip(t, t0, t1))
    return tm, mode, r, np.where(back, -1.0, 1.0)


def _rule(rule, where: str):
    if isinstance(rule, str):
        if rule not in TANGENTS:
            raise ValidationError(f"{where}: unknown tangent rule {rule!r}; use flat, linear, smooth or a number")
        return rule
    try:
        v = float(rule)
    except (TypeError, ValueError):
        raise ValidationError(f"{where}: unknown tangent rule {rule!r}") from None
    if not math.isfinite(v):
        raise ValidationError(f"{where}: tangent {v} is not finite")
    return v


class Channel:
    """One animated value: keys ``(time s, value, tangent_in, tangent_out)``.

    Args:
        keys: iterable of ``(time, value)`` or ``(time, value, tin, tout)``.
        extrapolate: ``(before, after)`` rules (default constant, constant).
        name: used in error messages.
    """

    def __init__(self, keys, extrapolate=("constant", "constant"), name: str = "channel"):
        self.name = name
        rows = [tuple(k) for k in keys]
        if not rows:
            raise ValidationError(f"{name}: a channel needs at least one key")
        self.times = np.array([float(r[0]) for r in rows])
        self.values = np.array([float(r[1]) for r in rows])
        self.tin = [_rule(r[2] if len(r) > 2 else "smooth", f"{name} key {i} tangent_in") for i, r in enumerate(rows)]
        self.tout = [_rule(r[3] if len(r) > 3 else "smooth", f"{name} key {i} tangent_out") for i, r in enumerate(rows)]
        self.set_extrapolation(*extrapolate, _update=False)
        self._check()
        self._recompute(0, len(rows))

    # -- validation and coefficients --------------------------------------------
    def _check(self) -> None:
        if not np.all(np.isfinite(self.times)) or not np.all(np.isfinite(self.values)):
            k = int(np.flatnonzero(~(np.isfinite(self.times) & np.isfinite(self.values)))[0])
            raise ValidationError(f"{self.name} key {k}: time and value must be finite")
        bad = np.flatnonzero(np.diff(self.times) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise ValidationError(
                f"{self.name} key {k}: time {self.times[k]:g} is not after key {k - 1}'s time {self.times[k - 1]:g} (times must increase strictly)"
            )

    def _slope(self, k: int, side: str) -> float:
        rule = self.tin[k] if side == "in" else self.tout[k]
        t, p, n = self.times, self.values, len(self.times)
        if not isinstance(rule, str):
            return rule
        if rule == "flat" or n == 1:
            return 0.0
        if rule == "smooth" and 0 < k < n - 1:
            return (p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1])
        # linear (and smooth at the ends): the neighbour on this side, else the other side
        if (side == "in" and k > 0) or k == n - 1:
            return (p[k] - p[k - 1]) / (t[k] - t[k - 1])
        return (p[k + 1] - p[k]) / (t[k + 1] - t[k])

    def _recompute(self, k0: int, k1: int) -> None:
        """Recompute slopes of keys ``[k0, k1)`` and coefficients of the spans they touch."""
        n = len(self.times)
        if not hasattr(self, "v_in") or len(self.v_in) != n:
            self.v_in = np.zeros(n)
            self.v_out = np.zeros(n)
            self.coef = np.zeros((max(n - 1, 0), 4))
            k0, k1 = 0, n
        k0, k1 = max(0, k0), min(n, k1)
        for k in range(k0, k1):
            self.v_in[k] = self._slope(k, "in")
            self.v_out[k] = self._slope(k, "out")
        self.recomputed_spans = list(range(max(0, k0 - 1), min(n - 1, k1)))
        for s in self.recomputed_spans:
            dt = self.times[s + 1] - self.times[s]
            g = np.array([self.values[s], self.values[s + 1], dt * self.v_out[s], dt * self.v_in[s + 1]])
            self.coef[s] = HERMITE @ g

    # -- editing ---------------------------------------------------------------
    def set_extrapolation(self, before: str, after: str, _update: bool = True) -> None:
        for r in (before, after):
            if r not in EXTRAPOLATIONS:
                raise ValidationError(
                    f"{self.name}: unknown extrapolation {r!r}; use one of {', '.join(EXTRAPOLATIONS)}"
                )
        self.extrapolate = (before, after)

    def insert_key(self, time: float, value: float, tin="smooth", tout="smooth") -> int:
        """Insert a key; returns its index. Only the neighbouring spans are recomputed."""
        k = int(np.searchsorted(self.times, time))
        if k < len(self.times) and self.times[k] == time:
            raise ValidationError(f"{self.name}: a key already sits at time {time:g} (key {k})")
        self.times = np.insert(self.times, k, float(time))
        self.values = np.insert(self.values, k, float(value))
        self.tin.insert(k, _rule(tin, f"{self.name} key {k} tangent_in"))
        self.tout.insert(k, _rule(tout, f"{self.name} key {k} tangent_out"))
        self.v_in = np.insert(self.v_in, k, 0.0)
        self.v_out = np.insert(self.v_out, k, 0.0)
        self.coef = (
            np.insert(self.coef, min(k, len(self.coef)), 0.0, axis=0) if len(self.times) > 1 else np.zeros((0, 4))
        )
        self._recompute(k - 1, k + 2)
        return k

    def delete_key(self, k: int) -> None:
        if len(self.times) == 1:
            raise ValidationError(f"{self.name}: cannot delete the only key")
        self.times = np.delete(self.times, k)
        self.values = np.delete(self.values, k)
        del self.tin[k], self.tout[k]
        self.v_in = np.delete(self.v_in, k)
        self.v_out = np.delete(self.v_out, k)
        self.coef = np.delete(self.coef, min(k, len(self.coef) - 1), axis=0)
        self._recompute(k - 1, k + 1)

    def move_key(self, k: int, time: float | None = None, value: float | None = None) -> None:
        """Change a key's time and/or value; times must stay strictly increasing."""
        old = (self.times[k], self.values[k])
        if time is not None:
            self.times[k] = float(time)
        if value is not None:
            self.values[k] = float(value)
        try:
            self._check()
        except ValidationError:
            self.times[k], self.values[k] = old
            raise
        self._recompute(k - 1, k + 2)

    def set_tangents(self, k: int, tin=None, tout=None) -> None:
        if tin is not None:
            self.tin[k] = _rule(tin, f"{self.name} key {k} tangent_in")
        if tout is not None:
            self.tout[k] = _rule(tout, f"{self.name} key {k} tangent_out")
        self._recompute(k, k + 1)

    # -- evaluation (host, float64) ---------------------------------------------
    @property
    def num_keys(self) -> int:
        return len(self.times)

    @property
    def range(self) -> tuple[float, float]:
        return float(self.times[0]), float(self.times[-1])

    def evaluate(self, times, derivative: bool = False) -> np.ndarray:
        """Values (or d/dt) at ``times`` in float64 numpy.

        The batched device path is :meth:`warpanim.anim.clip.Clip.evaluate`;
        this host path is the convenient edge and the reference for the kernel.
        """
        t = np.asarray(times, dtype=np.float64)
        n = len(self.times)
        if n == 1:
            return np.zeros_like(t) if derivative else np.full_like(t, self.values[0])
        t0, t1 = self.range
        tm, mode, r, sign = fold_time(t, t0, t1, *self.extrapolate)
        before = t < t0
        shift = np.where(mode == EXTRAPOLATIONS.index("cycle_offset"), r * (self.values[-1] - self.values[0]), 0.0)
        s = np.clip(np.searchsorted(self.times, tm, side="right") - 1, 0, n - 2)
        a, b, c, d = (self.coef[s, i] for i in range(4))
        dt = self.times[s + 1] - self.times[s]
        uu = (tm - self.times[s]) / dt
        if derivative:
            val = sign * ((3 * a * uu + 2 * b) * uu + c) / dt
            val = np.where(mode == 0, 0.0, val)
            return np.where(mode == 1, np.where(before, self.v_in[0], self.v_out[-1]), val)
        val = ((a * uu + b) * uu + c) * uu + d + shift
        lin = np.where(before, self.values[0] + self.v_in[0] * (t - t0), self.values[-1] + self.v_out[-1] * (t - t1))
        val = np.where(mode == 1, lin, val)
        return np.where(mode == 0, np.where(before, self.values[0], self.values[-1]), val)
