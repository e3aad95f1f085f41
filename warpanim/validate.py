"""Input checks run once when a system is built; each names the array and index.

A host object calls these in its constructor and then only launches kernels,
so the per-step path never re-checks (validate once at build time, then only launch).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ValidationError

FLOAT32_MAX = float(np.finfo(np.float32).max)


def _first_bad(mask: np.ndarray) -> int:
    flat = np.flatnonzero(mask.reshape(mask.shape[0], -1).any(axis=1)) if mask.ndim > 1 else np.flatnonzero(mask)
    return int(flat[0])


def as_float_array(name: str, value, shape: tuple, *, broadcast: bool = False) -> np.ndarray:
    """Return ``value`` as a float64 array of ``shape``, refusing NaN and inf.

    ``shape`` entries of ``None`` match any length. With ``broadcast`` a
    scalar (or shorter array) is broadcast to ``shape``, whose entries must
    then all be ints.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: not a numeric array ({exc})") from None
    if broadcast:
        try:
            arr = np.broadcast_to(arr, shape).copy()
        except ValueError:
            raise ValidationError(f"{name}: shape {arr.shape} cannot broadcast to {shape}") from None
    check_shape(name, arr, shape)
    bad = ~np.isfinite(arr)
    if bad.any():
        i = _first_bad(bad)
        raise ValidationError(f"{name}[{i}]: not finite ({arr[i]})")
    big = np.abs(arr) > FLOAT32_MAX
    if big.any():
        i = _first_bad(big)
        raise ValidationError(f"{name}[{i}]: {arr[i]} overflows float32, the device precision")
    return arr


def as_index_array(name: str, value, shape: tuple, upper: int) -> np.ndarray:
    """Return ``value`` as an int32 array of ``shape`` with entries in ``[0, upper)``."""
    arr = np.asarray(value)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.equal(np.mod(arr, 1), 0)):
            raise ValidationError(f"{name}: indices must be integers, got dtype {arr.dtype}")
    arr = arr.astype(np.int64).reshape(arr.shape)
    check_shape(name, arr, shape)
    bad = (arr < 0) | (arr >= upper)
    if bad.any():
        i = _first_bad(bad)
        raise ValidationError(f"{name}[{i}]: index {arr[i].tolist()} out of range [0, {upper})")
    return arr.astype(np.int32)


def check_shape(name: str, arr: np.ndarray, shape: tuple) -> None:
    """Refuse ``arr`` unless its shape matches ``shape`` (None is a wildcard)."""
    ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape))
    if not ok:
        dims = ["N" if s is None else str(s) for s in shape]
        want = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
        raise ValidationError(f"{name}: expected shape {want}, got {arr.shape}")


def check_positive(name: str, arr: np.ndarray, *, allow_zero: bool = False) -> None:
    """Refuse entries <= 0 (or < 0 with ``allow_zero``), naming the first."""
    bad = arr < 0 if allow_zero else arr <= 0
    if bad.any():
        i = _first_bad(bad)
        word = "negative" if allow_zero else "not positive"
        raise ValidationError(f"{name}[{i}]: {word} ({arr[i]})")


def check_scalar(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, optionally > 0 or >= 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValidationError(f"{name}: not finite ({v})")
    if positive and v <= 0:
        raise ValidationError(f"{name}: must be > 0, got {v}")
    if nonnegative and v < 0:
        raise ValidationError(f"{name}: must be >= 0, got {v}")
    return v


def check_vec3(name: str, value) -> tuple[float, float, float]:
    """Return ``value`` as a finite 3-tuple."""
    arr = as_float_array(name, value, (3,))
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def unit_vec3(name: str, value) -> tuple[float, float, float]:
    """Return ``value`` normalised; refuse a zero vector."""
    arr = np.asarray(check_vec3(name, value))
    n = float(np.linalg.norm(arr))
    if n < 1e-12:
        raise ValidationError(f"{name}: zero vector has no direction")
    arr = arr / n
    return (float(arr[0]), float(arr[1]), float(arr[2]))
