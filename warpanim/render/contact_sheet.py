"""A sweep's contact sheet: one frame of every job's USD file, tiled into one labelled PNG.

``warpanim render DIR --grid --out sheet.png`` renders the last (``--first``:
the first, ``--frame T``: time code T) frame of each ``DIR/*.usdc`` with the
ordinary renderer (:func:`warpanim.render.view.make_renderer`, each file framed
by its own bounds), in the order of ``DIR/manifest.json`` when there is one
(labelled with each job's parameters), else by file name.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import ValidationError
from ..io.atomic import commit, temp_sibling

LABEL_H = 16  # px: the label strip at the top of a tile


def sheet_entries(folder) -> list[tuple[Path, str]]:
    """``(usd path, label)`` of each complete job in ``folder`` (manifest order), else each ``*.usdc``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValidationError(f"{folder}: not a folder (--grid renders a sweep's folder)")
    man = folder / "manifest.json"
    entries = []
    if man.is_file():
        try:
            jobs = json.loads(man.read_text())["jobs"]
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ValidationError(f"{man}: not a warpanim sweep manifest ({exc})") from None
        for j in jobs:
            p = folder / Path(j["output"]).name
            if j.get("status") in ("done", "skipped") and p.is_file():
                label = " ".join(f"{k}={_short(v)}" for k, v in (j.get("params") or {}).items()) or j["id"]
                entries.append((p, label))
    else:
        for p in sorted(folder.glob("*.usdc")):
            if not p.name.startswith(".") and not p.stem.endswith(".partial"):
                entries.append((p, p.stem))
    if not entries:
        raise ValidationError(f"{folder}: no complete .usdc files to put on a contact sheet")
    return entries


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return ",".join(_short(x) for x in v)
    return str(v)


def _label(tile: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(tile)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, tile.shape[1], LABEL_H - 1], fill=(0, 0, 0))
    draw.text((4, 2), text, fill=(235, 235, 235))
    return np.asarray(img)


def render_contact_sheet(
    folder, out, frame: float | str = "last", tile=(320, 180), columns: int | None = None, labels: bool = True
) -> Path:
    """Render one frame of each job in ``folder`` into the PNG ``out``; returns ``out``.

    ``frame``: ``"last"``, ``"first"`` or a time code (refused when outside a
    file's range). ``tile``: (width, height) px of each job's picture;
    ``columns`` defaults to ceil(sqrt(jobs)). Written atomically.
    """
    import imageio.v3 as iio

    from .view import make_renderer

    entries = sheet_entries(folder)
    n = len(entries)
    cols = columns or math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    w, h = tile
    sheet = np.zeros((rows * h, cols * w, 3), np.uint8)
    for k, (path, label) in enumerate(entries):
        r = make_renderer(path, (w, h))
        try:
            t = {"last": r.t1, "first": r.t0}.get(frame, frame)
            t = float(t)
            if not (r.t0 <= t <= r.t1):
                raise ValidationError(f"--frame {frame}: outside {path.name}'s range {r.t0:g}..{r.t1:g}")
            img = r.render(t)
        finally:
            r.close()
        if labels:
            img = _label(img, label)
        y, x = divmod(k, cols)
        sheet[y * h : (y + 1) * h, x * w : (x + 1) * w] = img
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(out)
    iio.imwrite(tmp, sheet, extension=".png")
    commit(tmp, out)
    return out
