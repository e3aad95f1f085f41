"""A text summary of a USD file: prims, point and face counts, time range."""

from __future__ import annotations

from pathlib import Path

from pxr import Tf, Usd, UsdGeom

from ..errors import ValidationError

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def open_stage(path) -> Usd.Stage:
    """Open the USD file at ``path``; a missing, unreadable, non-USD or truncated file is a
    :class:`ValidationError` naming the file (never a ``Tf.ErrorException``)."""
    from .usd_cache import _tf_message

    p = Path(path)
    if p.is_dir():
        raise ValidationError(f"{p}: is a directory, not a USD file")
    if not p.is_file():
        raise ValidationError(f"{p}: no such file")
    if p.suffix.lower() not in USD_SUFFIXES:
        raise ValidationError(f"{p}: not a USD file (expected {', '.join(USD_SUFFIXES)})")
    try:
        with p.open("rb") as fh:
            fh.read(1)
        stage = Usd.Stage.Open(str(p))
    except OSError as exc:
        raise ValidationError(f"{p}: cannot read it ({exc.strerror or exc})") from None
    except Tf.ErrorException as exc:
        raise ValidationError(f"{p}: USD cannot read it ({_tf_message(exc)})") from None
    if stage is None:
        raise ValidationError(f"{p}: USD cannot read it")
    return stage


def describe(path) -> str:
    """Summarise the stage at ``path`` (raises :class:`ValidationError` if unreadable)."""
    from .usd_cache import _tf_message

    stage = open_stage(path)
    try:
        return _describe(stage, path)
    except Tf.ErrorException as exc:  # a truncated crate file can open and fail on first read
        raise ValidationError(f"{path}: USD cannot read it ({_tf_message(exc)})") from None


def _describe(stage, path) -> str:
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


def layer_summary(path) -> tuple[dict, float] | None:
    """``(customLayerData, endTimeCode)`` of the USD file at ``path``, read without composing
    a stage; None when USD cannot open it (a sweep's resume check: warpanim.batch)."""
    from pxr import Sdf

    try:
        layer = Sdf.Layer.OpenAsAnonymous(str(path))
    except Tf.ErrorException:
        return None
    if layer is None:
        return None
    return dict(layer.customLayerData), float(layer.endTimeCode)
