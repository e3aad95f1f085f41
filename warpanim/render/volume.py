"""Images of grid-fluid volumes: ray-marched densities (a Warp kernel,
:mod:`warpanim.kernels.render.volume`) for 3D grids and colour-mapped slices
(matplotlib colour maps) for 2D grids, from arrays or from the ``UsdVol.Volume``
prims of :mod:`warpanim.io.usd_volume`; PNG frames or an MP4 (imageio-ffmpeg).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import warp as wp

from ..device import resolve_device
from ..errors import ValidationError
from ..io.atomic import commit, temp_sibling
from ..kernels.render import volume as K


def raymarch(
    density,
    dx: float,
    origin=(0.0, 0.0, 0.0),
    temperature=None,
    size=(480, 360),
    eye=None,
    target=None,
    yfov: float = 0.7,
    sigma: float = 40.0,
    t_scale: float = 1.0,
    background=(0.08, 0.09, 0.12),
    device=None,
) -> np.ndarray:
    """An ``[H, W, 3]`` uint8 image of a density grid ``[nx, ny, nz]`` (cells of ``dx`` m from
    ``origin``), seen from ``eye`` (m, default: in front, raised) towards ``target``
    (default: the grid's centre); Y up."""
    dev = resolve_device(device)
    rho = np.ascontiguousarray(density, dtype=np.float32)
    if rho.ndim != 3:
        raise ValidationError(f"density: expected a 3D grid, got shape {rho.shape}")
    temp = np.zeros_like(rho) if temperature is None else np.ascontiguousarray(temperature, dtype=np.float32)
    o = np.asarray(origin, dtype=np.float64)
    ext = np.asarray(rho.shape) * dx
    centre = o + 0.5 * ext
    tgt = centre if target is None else np.asarray(target, dtype=np.float64)
    e = centre + np.array([0.3, 0.15, 1.15]) * ext.max() if eye is None else np.asarray(eye, dtype=np.float64)
    fwd = tgt - e
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    w, h = size
    img = wp.zeros((h, w), dtype=wp.vec3, device=dev)
    wp.launch(
        K.raymarch,
        dim=(h, w),
        device=dev,
        inputs=[
            wp.array(rho, dtype=float, device=dev),
            wp.array(temp, dtype=float, device=dev),
            wp.vec3(*o),
            float(dx),
            wp.vec3(*e),
            wp.vec3(*fwd),
            wp.vec3(*right),
            wp.vec3(*up),
            float(np.tan(0.5 * yfov)),
            float(sigma),
            float(t_scale),
            wp.vec3(*background),
            img,
        ],
    )
    return (np.clip(img.numpy(), 0.0, 1.0) ** (1 / 2.2) * 255 + 0.5).astype(np.uint8)


def slice_image(field, cmap: str = "viridis", vmin=None, vmax=None, scale: int = 1) -> np.ndarray:
    """An ``[H, W, 3]`` uint8 image of a 2D field ``[nx, ny]`` (x right, y up) through a
    matplotlib colour map; ``scale`` repeats each cell."""
    import matplotlib

    a = np.asarray(field, dtype=np.float64)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim != 2:
        raise ValidationError(f"slice: expected a 2D field, got shape {a.shape}")
    lo = np.nanmin(a) if vmin is None else vmin
    hi = np.nanmax(a) if vmax is None else vmax
    u = np.clip((a - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    rgb = matplotlib.colormaps[cmap](u.T[::-1])[..., :3]  # rows top-down: y up
    if scale > 1:
        rgb = rgb.repeat(scale, 0).repeat(scale, 1)
    return (rgb * 255 + 0.5).astype(np.uint8)


def volume_frame(
    stage,
    path: str,
    frame: float,
    size=(480, 360),
    field: str | None = None,
    cmap: str = "magma",
    vmax=None,
    device=None,
) -> np.ndarray:
    """Render a warpanim volume prim at ``frame``: a 2D grid as a slice of ``field`` (default its
    first), a 3D grid ray-marched (``density``, tinted by ``temperature`` when present)."""
    from ..io.usd_volume import read_volume

    v = read_volume(stage, path, frame)
    if not v["fields"]:
        raise ValidationError(f"{path}: no field samples at frame {frame:g}")
    nx, ny, nz = v["dims"]
    if nz == 1:
        name = field or next(iter(v["fields"]))
        a = v["fields"][name][:, :, 0]
        scale = max(1, min(size[0] // nx, size[1] // ny))
        return slice_image(a, cmap=cmap, vmin=0.0 if a.min() >= 0 else None, vmax=vmax, scale=scale)
    f = v["fields"]
    rho = f.get(field or "density", next(iter(f.values())))
    return raymarch(rho, v["spacing"], v["origin"], temperature=f.get("temperature"), size=size, device=device)


def render_volume(
    usd,
    out,
    frame: float | None = None,
    size=(480, 360),
    field: str | None = None,
    fps: float | None = None,
    progress: bool = False,
) -> Path:
    """Render the first warpanim volume of ``usd`` to ``out`` (``.png``: one frame, default the
    last; ``.mp4``: every frame)."""
    import imageio
    import imageio.v3 as iio
    from pxr import Usd

    from ..io.usd_volume import find_volumes

    stage = Usd.Stage.Open(str(usd))
    vols = find_volumes(stage)
    if not vols:
        raise ValidationError(f"{usd}: no warpanim volume (UsdVol.Volume with warpanim:dims)")
    t0, t1 = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(out)
    if out.suffix.lower() == ".png":
        t = t1 if frame is None else float(frame)
        iio.imwrite(tmp, volume_frame(stage, vols[0], t, size, field), extension=".png")
    else:
        times = np.arange(t0, t1 + 0.5)
        if progress:
            from tqdm import tqdm

            times = tqdm(times, desc="render", unit="frame")
        writer = imageio.get_writer(
            tmp,
            format="FFMPEG",
            fps=fps or stage.GetTimeCodesPerSecond() or 24.0,
            codec="libx264",
            quality=8,
            macro_block_size=2,
            pixelformat="yuv420p",
        )
        try:
            for t in times:
                writer.append_data(volume_frame(stage, vols[0], float(t), size, field))
        except BaseException:
            writer.close()
            tmp.unlink(missing_ok=True)
            raise
        writer.close()
    commit(tmp, out)
    return out


def has_volume(usd) -> bool:
    """True when ``usd`` holds a warpanim volume prim (False for a file that is missing or
    unreadable: the mesh renderer then reports it)."""
    from pxr import Tf, Usd

    from ..io.usd_volume import find_volumes

    if not Path(usd).is_file():
        return False
    try:
        stage = Usd.Stage.Open(str(usd))
    except Tf.ErrorException:
        return False
    return bool(stage and find_volumes(stage))
