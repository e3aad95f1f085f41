"""The SPH smoothing kernels on the host (float64 numpy), for calibration and tests.

The same kernels as :mod:`warpanim.kernels.sim.sph.common` (support radius h, 3D):

- ``"muller"``: poly6 for W (densities) and the spiky gradient for grad W (pressure),
  Müller, Charypar & Gross 2003 eqs. 20-21;
- ``"cubic"``: the cubic spline, SPlisHSPlasH's default (Koschier et al. 2019 eq. 5;
  ``SPHKernels.h`` ``CubicKernel``), W and grad W of the same kernel;
- ``"wendland"``: Wendland C2 (Koschier et al. 2019; ``WendlandQuinticC2Kernel``).

A fluid picks one by name (``kernel=``); the device kernels take the id :data:`KINDS`.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import ValidationError

KINDS = {"muller": 0, "cubic": 1, "wendland": 2}


def kernel_kind(name: str) -> int:
    """The device id of a kernel name (``"cubic"``, ``"wendland"`` or ``"muller"``)."""
    if name not in KINDS:
        raise ValidationError(f"SPH kernel: {name!r} is not one of {sorted(KINDS)}")
    return KINDS[name]


def w(name: str, r, h: float) -> np.ndarray:
    """The density kernel W(r) (1/m^3) of ``name`` at distances r (m)."""
    r = np.asarray(r, float)
    q = r / h
    if name == "muller":
        return np.where(r < h, 315.0 / (64.0 * math.pi * h**9) * np.maximum(h * h - r * r, 0.0) ** 3, 0.0)
    if name == "cubic":
        k = 8.0 / (math.pi * h**3)
        a = np.maximum(1.0 - q, 0.0)
        return np.where(q <= 0.5, k * (6.0 * q**3 - 6.0 * q**2 + 1.0), np.where(q < 1.0, 2.0 * k * a**3, 0.0))
    if name == "wendland":
        a = np.maximum(1.0 - q, 0.0)
        return np.where(q < 1.0, 21.0 / (2.0 * math.pi * h**3) * a**4 * (1.0 + 4.0 * q), 0.0)
    kernel_kind(name)
    raise AssertionError


def dw(name: str, r, h: float) -> np.ndarray:
    """dW/dr (1/m^4) of the pressure kernel of ``name`` (spiky for ``"muller"``)."""
    r = np.asarray(r, float)
    q = r / h
    a = np.maximum(1.0 - q, 0.0)
    if name == "muller":
        return np.where(r < h, -45.0 / (math.pi * h**6) * np.maximum(h - r, 0.0) ** 2, 0.0)
    if name == "cubic":
        l = 48.0 / (math.pi * h**3)  # noqa: E741
        return np.where(q <= 0.5, l * q * (3.0 * q - 2.0) / h, np.where(q < 1.0, -l * a * a / h, 0.0))
    if name == "wendland":
        return np.where(q < 1.0, -210.0 / (math.pi * h**4) * q * a**3, 0.0)
    kernel_kind(name)
    raise AssertionError


def dw_density(name: str, r, h: float) -> np.ndarray:
    """dW/dr of the density kernel (poly6's own for ``"muller"``, which PCISPH's delta needs)."""
    if name == "muller":
        r = np.asarray(r, float)
        return np.where(r < h, -945.0 / (32.0 * math.pi * h**9) * (h * h - r * r) ** 2 * r, 0.0)
    return dw(name, r, h)


def lattice_offsets(spacing: float, h: float) -> np.ndarray:
    """Offsets (m) of an interior lattice particle's neighbours within h, itself included."""
    r = int(math.ceil(h / spacing))
    o = np.arange(-r, r + 1) * spacing
    X, Y, Z = np.meshgrid(o, o, o, indexing="ij")
    d = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
    return d[np.linalg.norm(d, axis=1) < h]
