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


def describe(path, depth: int | None = None) -> str:
    """Every prim of the stage at ``path``, one line each (``warpanim info --tree``), to ``depth``
    levels below the root when given (raises :class:`ValidationError` if unreadable)."""
    from .usd_cache import _tf_message

    stage = open_stage(path)
    try:
        return _describe(stage, path, depth)
    except Tf.ErrorException as exc:  # a truncated crate file can open and fail on first read
        raise ValidationError(f"{path}: USD cannot read it ({_tf_message(exc)})") from None


def summarize(path, largest: int = 10) -> str:
    """A short summary of the stage at ``path`` (``warpanim info``): time range, prim counts by
    type, and the ``largest`` prims by point count, whatever the file's size."""
    from .usd_cache import _tf_message

    stage = open_stage(path)
    try:
        return _summarize(stage, path, largest)
    except Tf.ErrorException as exc:  # a truncated crate file can open and fail on first read
        raise ValidationError(f"{path}: USD cannot read it ({_tf_message(exc)})") from None


def _header(stage, path) -> list[str]:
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
    return lines


def _prim_line(prim, t1) -> tuple[str, int]:
    """``(line, point count)`` of one prim."""
    kind = prim.GetTypeName() or "(untyped)"
    extra, n = "", 0
    if prim.IsA(UsdGeom.PointBased):
        attr = UsdGeom.PointBased(prim).GetPointsAttr()
        samples = attr.GetNumTimeSamples()
        t = Usd.TimeCode(t1) if samples else Usd.TimeCode.Default()
        pts = attr.Get(t)
        n = len(pts) if pts is not None else 0
        extra = f"  points {n}"
        if samples:
            extra += f" (at {t1:g}), {samples} time samples"
        if prim.IsA(UsdGeom.Mesh):
            faces = UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get(t)
            extra += f", faces {len(faces) if faces is not None else 0}"
    return f"  {prim.GetPath()}  [{kind}]{extra}", n


def _describe(stage, path, depth=None) -> str:
    lines = _header(stage, path)
    t1 = stage.GetEndTimeCode()
    for prim in stage.Traverse():
        if depth is not None and prim.GetPath().pathElementCount > depth:
            continue
        lines.append(_prim_line(prim, t1)[0])
    return "\n".join(lines)


def _summarize(stage, path, largest) -> str:
    from collections import Counter

    lines = _header(stage, path)
    t1 = stage.GetEndTimeCode()
    counts: Counter = Counter()
    sized = []
    for prim in stage.Traverse():
        counts[prim.GetTypeName() or "(untyped)"] += 1
        if prim.IsA(UsdGeom.PointBased):
            sized.append(prim)
    total = sum(counts.values())
    lines.append(f"  {total} prims: " + ", ".join(f"{n} {kind}" for kind, n in counts.most_common()))
    rows = sorted((_prim_line(p, t1) for p in sized), key=lambda r: -r[1])
    if rows:
        shown = rows[:largest]
        lines.append(f"  the largest {len(shown)} of {len(rows)} point-based prims:")
        lines.extend(line for line, _ in shown)
    lines.append("  (warpanim info --tree [DEPTH] lists every prim)")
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
