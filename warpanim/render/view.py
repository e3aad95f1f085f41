"""Render a USD file headless to a PNG frame or an MP4 video (pyrender).

Points draw as instanced low-poly spheres sized by their widths and
coloured by speed; meshes draw with their display colour. The default camera
frames the animated points' bounds over the whole time range from a raised
three-quarter view. Outputs are written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ValidationError
from ..io.atomic import commit, temp_sibling
from .gl import ensure_platform
from .stage_geometry import CurvesGeom, MeshGeom, PointsGeom, bounds, frame_geometry, open_stage, time_range

# speed ramp: deep blue -> cyan -> white -> amber
_RAMP = np.array([[0.10, 0.25, 0.85], [0.15, 0.70, 0.95], [0.92, 0.95, 1.00], [1.00, 0.70, 0.25]])
_BINS = 8


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValidationError(f"--size {text}: expected WxH, e.g. 1280x720") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValidationError(f"--size {text}: each side must be within 16..8192")
    return w, h


def _ramp(u: float) -> np.ndarray:
    x = np.clip(u, 0, 1) * (len(_RAMP) - 1)
    i = min(int(x), len(_RAMP) - 2)
    return _RAMP[i] + (x - i) * (_RAMP[i + 1] - _RAMP[i])


def _look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = eye - target
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


class StageRenderer:
    """Renders frames of one stage with a fixed camera and colour scale."""

    def __init__(self, path, size=(960, 540), yfov: float = 0.7):
        ensure_platform()
        import pyrender
        import trimesh

        self.pyrender = pyrender
        self.stage = open_stage(path)
        self.t0, self.t1 = time_range(self.stage)
        self.size = size
        lo, hi = bounds(self.stage)
        center = 0.5 * (lo + hi)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
        aspect = size[0] / size[1]
        dist = radius / np.sin(0.5 * yfov * min(1.0, aspect)) * 0.95
        view = np.array([0.55, 0.42, 1.0])
        view /= np.linalg.norm(view)
        self.camera_pose = _look_at(center + dist * view, center)
        self.camera = pyrender.PerspectiveCamera(yfov=yfov, aspectRatio=aspect, znear=dist * 0.02, zfar=dist * 10)
        self.sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
        self.vmax = self._speed_scale()
        self.renderer = pyrender.OffscreenRenderer(*size)

    def _speed_scale(self) -> float:
        speeds = []
        for t in np.linspace(self.t0, self.t1, 6):
            for g in frame_geometry(self.stage, float(t)):
                if isinstance(g, PointsGeom) and g.velocities is not None and len(g.velocities):
                    speeds.append(np.linalg.norm(g.velocities, axis=1))
        return float(np.percentile(np.concatenate(speeds), 95)) if speeds else 1.0

    def _points_nodes(self, g: PointsGeom):
        pr = self.pyrender
        if not len(g.points):
            return []
        if g.velocities is not None:
            bin_of = np.minimum(
                (np.linalg.norm(g.velocities, axis=1) / max(self.vmax, 1e-9) * _BINS).astype(int), _BINS - 1
            )
        else:
            bin_of = np.zeros(len(g.points), dtype=int)
        nodes = []
        for b in np.unique(bin_of):
            sel = bin_of == b
            poses = np.tile(np.eye(4), (int(sel.sum()), 1, 1))
            r = 0.5 * g.widths[sel]
            poses[:, 0, 0] = poses[:, 1, 1] = poses[:, 2, 2] = r
            poses[:, :3, 3] = g.points[sel]
            col = _ramp((b + 0.5) / _BINS)
            mat = pr.MetallicRoughnessMaterial(baseColorFactor=(*col, 1.0), metallicFactor=0.0, roughnessFactor=0.45)
            nodes.append(pr.Mesh.from_trimesh(self.sphere, material=mat, poses=poses, smooth=True))
        return nodes

    def _mesh_node(self, g: MeshGeom):
        import trimesh

        pr = self.pyrender
        if not len(g.triangles):
            return None
        tm = trimesh.Trimesh(g.points, g.triangles, process=False)
        mat = pr.MetallicRoughnessMaterial(
            baseColorFactor=(*g.color, 1.0), metallicFactor=0.0, roughnessFactor=0.8, doubleSided=True
        )
        return pr.Mesh.from_trimesh(tm, material=mat, smooth=len(g.triangles) > 2)

    def _curves_node(self, g: CurvesGeom):
        """Curves as GL line segments (hair)."""
        pr = self.pyrender
        if not len(g.points) or not len(g.counts):
            return None
        starts = np.concatenate([[0], np.cumsum(g.counts)[:-1]])
        seg = np.concatenate(
            [np.stack([s + np.arange(c - 1), s + np.arange(1, c)], 1) for s, c in zip(starts, g.counts) if c > 1]
        )
        pos = g.points[seg.reshape(-1)].astype(np.float32)
        col = np.tile(np.array([*g.color, 1.0], np.float32), (len(pos), 1))
        prim = pr.Primitive(positions=pos, color_0=col, mode=1)
        return pr.Mesh([prim])

    def render(self, time: float) -> np.ndarray:
        """RGB uint8 image ``[H, W, 3]`` of the stage at ``time``."""
        pr = self.pyrender
        scene = pr.Scene(bg_color=(0.05, 0.06, 0.09, 1.0), ambient_light=(0.25, 0.25, 0.28))
        for g in frame_geometry(self.stage, time):
            if isinstance(g, PointsGeom):
                for node in self._points_nodes(g):
                    scene.add(node)
            elif isinstance(g, CurvesGeom):
                node = self._curves_node(g)
                if node is not None:
                    scene.add(node)
            else:
                node = self._mesh_node(g)
                if node is not None:
                    scene.add(node)
        scene.add(self.camera, pose=self.camera_pose)
        scene.add(pr.DirectionalLight(color=np.ones(3), intensity=3.5), pose=_look_at((3, 6, 4), (0, 0, 0)))
        scene.add(pr.DirectionalLight(color=(0.6, 0.7, 1.0), intensity=1.2), pose=_look_at((-4, 3, -2), (0, 0, 0)))
        color, _ = self.renderer.render(scene)
        return np.ascontiguousarray(color[..., :3])

    def close(self) -> None:
        self.renderer.delete()


STYLES: dict = {}
"""Renderer classes by style name; a file asks for one in ``customLayerData["warpanim:render"]["style"]``
(``warpanim.render.showcase`` registers ``"showcase"``)."""


def make_renderer(usd, size=(960, 540)) -> StageRenderer:
    """The renderer a file asks for (its ``warpanim:render`` style, see :data:`STYLES`), else :class:`StageRenderer`."""
    stage = open_stage(usd)
    hints = stage.GetRootLayer().customLayerData.get("warpanim:render") or {}
    return STYLES.get(hints.get("style"), StageRenderer)(usd, size)


def render_image(usd, out, frame: float | None = None, size=(960, 540)) -> Path:
    """Render one frame (default: the last) of ``usd`` to the PNG ``out``."""
    import imageio.v3 as iio

    out = Path(out)
    r = make_renderer(usd, size)
    try:
        t = r.t1 if frame is None else float(frame)
        if not (r.t0 <= t <= r.t1):
            raise ValidationError(f"--frame {frame}: outside the file's range {r.t0:g}..{r.t1:g}")
        img = r.render(t)
    finally:
        r.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(out)
    iio.imwrite(tmp, img, extension=".png")
    commit(tmp, out)
    return out


def render_video(usd, out, size=(960, 540), fps: float | None = None, progress: bool = False) -> Path:
    """Render every frame of ``usd`` to the H.264 MP4 ``out`` (ffmpeg via imageio)."""
    import imageio

    out = Path(out)
    r = make_renderer(usd, size)
    fps = fps or r.stage.GetTimeCodesPerSecond() or 24.0
    times = np.arange(r.t0, r.t1 + 0.5)
    if progress:
        from tqdm import tqdm

        times = tqdm(times, desc="render", unit="frame")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(out)
    writer = imageio.get_writer(
        tmp, format="FFMPEG", fps=fps, codec="libx264", quality=8, macro_block_size=2, pixelformat="yuv420p"
    )
    try:
        for t in times:
            writer.append_data(r.render(float(t)))
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    finally:
        r.close()
    writer.close()
    commit(tmp, out)
    return out
