"""Headless rendering: PNGs show the particles, MP4s have every frame."""

import imageio.v3 as iio
import numpy as np
import pytest

from warpanim.io.usd_cache import UsdCache
from warpanim.render import render_image, render_video
from warpanim.render.stage_geometry import triangulate


def _cache(path, n, frames=3):
    rng = np.random.default_rng(0)
    with UsdCache(path) as cache:
        cache.static_mesh("/World/Ground", [(-2, 0, -2), (2, 0, -2), (2, 0, 2), (-2, 0, 2)], [4], [0, 3, 2, 1])
        tr = cache.points("/World/P")
        for f in range(frames):
            p = rng.uniform(-1, 1, (n, 3)) + [0, 1.2, 0]
            tr.write(f, p, velocities=rng.normal(size=(n, 3)), widths=0.08)
            cache.end_frame(f)


def test_rendered_png_shows_the_particles(tmp_path):
    _cache(tmp_path / "full.usdc", 400)
    _cache(tmp_path / "empty.usdc", 0)
    render_image(tmp_path / "full.usdc", tmp_path / "full.png", frame=1, size=(320, 240))
    render_image(tmp_path / "empty.usdc", tmp_path / "empty.png", frame=1, size=(320, 240))
    full = iio.imread(tmp_path / "full.png").astype(np.float64)
    empty = iio.imread(tmp_path / "empty.png").astype(np.float64)
    assert full.shape == (240, 320, 3)
    changed = np.abs(full - empty).sum(-1) > 30
    assert changed.mean() > 0.02  # particles cover a visible share of the frame
    assert full.std() > 10  # not a flat image
    # particles are coloured by speed: several distinct hues appear
    assert len(np.unique((full[changed] // 32).astype(int), axis=0)) >= 4


def test_rendered_mp4_has_one_frame_per_time_code(tmp_path):
    _cache(tmp_path / "c.usdc", 50, frames=5)
    out = render_video(tmp_path / "c.usdc", tmp_path / "c.mp4", size=(160, 120))
    frames = iio.imread(out, plugin="pyav") if False else list(iio.imiter(out, plugin="FFMPEG"))
    assert len(frames) == 5 and frames[0].shape == (120, 160, 3)


def test_frame_outside_the_range_is_refused(tmp_path):
    from warpanim.errors import ValidationError

    _cache(tmp_path / "c.usdc", 5)
    with pytest.raises(ValidationError, match="--frame 9: outside the file's range 0..2"):
        render_image(tmp_path / "c.usdc", tmp_path / "x.png", frame=9)
    assert not (tmp_path / "x.png").exists()


def test_fan_triangulation_of_mixed_faces():
    tris = triangulate([3, 4, 5], list(range(12)))
    assert len(tris) == 1 + 2 + 3
    assert sorted(map(tuple, tris.tolist()))[:3] == [(0, 1, 2), (3, 4, 5), (3, 5, 6)]
