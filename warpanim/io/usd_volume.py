"""Grid-fluid fields in USD: a ``UsdVol.Volume`` prim carrying the dense grids.

No well-kept PyPI package writes OpenVDB here (``pip download openvdb`` /
``pyopenvdb``: no distribution), so instead of an ``OpenVDBAsset`` field the
volume holds its dense grids inline, time-sampled, as custom attributes
(documented, read back by :func:`read_volume` and ``warpanim render``):

- ``warpanim:dims`` (int3, cells ``nx, ny, nz``), ``warpanim:spacing`` (float, m),
  ``warpanim:origin`` (float3, m: the grid's min corner, world frame);
- ``warpanim:field:NAME`` (float[], ``nx * ny * nz`` values in C order of
  ``[nx, ny, nz]``, i.e. z fastest) per field (``density``, ``temperature``, ...);
- the prim's ``extent`` is the grid's box.

DCC tools that cannot read these get the isosurface mesh and the point set the
smoke scenes write beside the volume (UsdGeom, which Blender imports).
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Sdf, Usd, UsdVol, Vt

from ..errors import ValidationError
from .usd_math import extent_value
from .usd_tracks import check_finite

PREFIX = "warpanim:field:"


class VolumeTrack:
    """A ``UsdVol.Volume`` at ``path`` with time-sampled dense fields."""

    def __init__(self, stage: Usd.Stage, path: str, shape, spacing: float, origin=(0.0, 0.0, 0.0), fields=("density",)):
        self.path = path
        self.shape = tuple(int(s) for s in shape)
        self.prim = UsdVol.Volume.Define(stage, path)
        p = self.prim.GetPrim()
        p.CreateAttribute("warpanim:dims", Sdf.ValueTypeNames.Int3, custom=True).Set(Gf.Vec3i(*self.shape))
        p.CreateAttribute("warpanim:spacing", Sdf.ValueTypeNames.Float, custom=True).Set(float(spacing))
        o = np.asarray(origin, dtype=np.float64)
        p.CreateAttribute("warpanim:origin", Sdf.ValueTypeNames.Float3, custom=True).Set(Gf.Vec3f(*o.tolist()))
        hi = o + np.asarray(self.shape) * spacing
        self.prim.CreateExtentAttr().Set(extent_value(o, hi, 0.0))
        self.attrs = {f: p.CreateAttribute(PREFIX + f, Sdf.ValueTypeNames.FloatArray, custom=True) for f in fields}

    def write(self, frame: int, **fields) -> None:
        """Write one frame of each named field (arrays of the grid's shape)."""
        for name, a in fields.items():
            if name not in self.attrs:
                raise ValidationError(f"{self.path}: no field {name!r} (defined: {sorted(self.attrs)})")
            a = np.ascontiguousarray(a, dtype=np.float32)
            if a.shape != self.shape:
                raise ValidationError(f"{self.path}.{name}: expected shape {self.shape}, got {a.shape}")
            check_finite(name, self.path, frame, a.reshape(-1, 1))
            self.attrs[name].Set(Vt.FloatArray.FromNumpy(a.ravel()), Usd.TimeCode(frame))


def find_volumes(stage: Usd.Stage) -> list[str]:
    """Paths of the volumes written by :class:`VolumeTrack`."""
    return [str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdVol.Volume) and p.HasAttribute("warpanim:dims")]


def read_volume(stage: Usd.Stage, path: str, frame: float) -> dict:
    """``{"dims", "spacing", "origin", "fields": {name: [nx, ny, nz] float32}}`` at ``frame``."""
    p = stage.GetPrimAtPath(path)
    if not p or not p.HasAttribute("warpanim:dims"):
        raise ValidationError(f"{path}: not a warpanim volume")
    dims = tuple(p.GetAttribute("warpanim:dims").Get())
    out = {
        "dims": dims,
        "spacing": float(p.GetAttribute("warpanim:spacing").Get()),
        "origin": np.asarray(p.GetAttribute("warpanim:origin").Get(), dtype=np.float64),
        "fields": {},
    }
    for a in p.GetAttributes():
        n = a.GetName()
        if n.startswith(PREFIX):
            v = a.Get(Usd.TimeCode(frame))
            if v is not None:
                out["fields"][n[len(PREFIX) :]] = np.asarray(v, dtype=np.float32).reshape(dims)
    return out
