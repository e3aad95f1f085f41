"""A text summary of a USD file: prims, point and face counts, time range."""

from __future__ import annotations

from pathlib import Path

from pxr import Usd, UsdGeom

from ..errors import ValidationError


def describe(path) -> str:
    """Summarise the stage at ``path`` (raises :class:`ValidationError` if unreadable)."""
    if not Path(path).is_file():
        raise ValidationError(f"{path}: no such file")
    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise ValidationError(f"{path}: USD could not open it")
    t0, t1 = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    fps = stage.GetTimeCodesPerSecond()
    lines = [
        f"{path}",
        f"  time codes {t0:g}..{t1:g} at {fps:g} per second ({(t1 - t0) / fps:.3f} s)",
        f"  upAxis {UsdGeom.GetStageUpAxis(stage)}, metersPerUnit {UsdGeom.GetStageMetersPerUnit(stage):g}",
    ]
    data = stage.GetRootLayer().customLayerData
    if data.get("warpanim:partial"):
        lines.append(f"  PARTIAL: {data.get('warpanim:error', 'run did not finish')}")
    for prim in stage.Traverse():
        kind = prim.GetTypeName() or "(untyped)"
        extra = ""
        if prim.IsA(UsdGeom.PointBased):
            attr = UsdGeom.PointBased(prim).GetPointsAttr()
            samples = attr.GetNumTimeSamples()
            t = Usd.TimeCode(t1) if samples else Usd.TimeCode.Default()
            pts = attr.Get(t)
            extra = f"  points {len(pts) if pts is not None else 0}"
            if samples:
                extra += f" (at {t1:g}), {samples} time samples"
            if prim.IsA(UsdGeom.Mesh):
                faces = UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get(t)
                extra += f", faces {len(faces) if faces is not None else 0}"
        lines.append(f"  {prim.GetPath()}  [{kind}]{extra}")
    return "\n".join(lines)
