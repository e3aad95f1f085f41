"""The showcase look: a sky gradient, a checkered ground, directional-light shadows and a camera
that follows the action.

A file asks for it with ``customLayerData["warpanim:render"] = {"style": "showcase",
"follow": [prim paths], "ground": path}`` (see :func:`warpanim.io.usd_walker.set_render_hints`);
:func:`warpanim.render.view.render_image` / ``render_video`` then use :class:`ShowcaseRenderer`.
The camera looks at the smoothed centroid of the followed prims' points (a Gaussian over
``follow_smoothing`` s), from ``view_angle`` off their direction of travel, far enough to frame
them and the spread between them. The ground draws only within a radius of the target, so that
pyrender's directional shadow map (sized to the scene's bounds) stays sharp.
"""

from __future__ import annotations

import numpy as np

from .view import STYLES, StageRenderer, _look_at

SKY_TOP = np.array([0.23, 0.42, 0.75])
SKY_HORIZON = np.array([0.86, 0.90, 0.95])


def render_hints(stage) -> dict | None:
    d = stage.GetRootLayer().customLayerData.get("warpanim:render")
    if not d or d.get("style") != "showcase":
        return None
    return {
        "follow": [str(p) for p in d.get("follow", [])],
        "captions": [str(p) for p in d.get("captions", [])],
        "ground": str(d.get("ground", "/World/Ground")),
    }


def checker_texture(size: int = 256, squares: int = 2, line: float = 0.012):
    """RGB uint8 ``[size, size, 3]``: ``squares`` x ``squares`` checker with thin grid lines (one texture tile)."""
    u = (np.arange(size) + 0.5) / size
    U, V = np.meshgrid(u, u)
    cell = ((U * squares).astype(int) + (V * squares).astype(int)) % 2
    a, b = np.array([0.60, 0.64, 0.55]), np.array([0.50, 0.55, 0.46])
    img = np.where(cell[..., None] == 0, a, b)
    fu, fv = (U * squares) % 1.0, (V * squares) % 1.0
    edge = (np.minimum(fu, 1 - fu) < line * squares) | (np.minimum(fv, 1 - fv) < line * squares)
    img = np.where(edge[..., None], img * 0.72, img)
    return (img * 255).astype(np.uint8)


def sky(size, pitch: float, yfov: float):
    """The sky ``[H, W, 3]`` (float) for a camera pitched ``pitch`` rad down with vertical field of
    view ``yfov``: horizon colour at the horizon, deepening toward the zenith by elevation."""
    w, h = size
    row = (np.arange(h) + 0.5) / h
    elev = -pitch + np.arctan((1.0 - 2.0 * row) * np.tan(0.5 * yfov))
    t = np.clip(elev / 0.2, 0.0, 1.0) ** 0.6
    img = SKY_HORIZON * (1 - t[:, None]) + SKY_TOP * t[:, None]
    return np.broadcast_to(img[:, None, :], (h, w, 3)).astype(np.float32)


def _with_bounds(mesh):
    """Fill a pyrender Mesh's cached bounds from its primitives (pyrender 0.1.45's own
    ``Mesh.bounds`` uses ``np.infty``, gone in NumPy 2; shadows need the scene bounds)."""
    b = np.array([p.bounds for p in mesh.primitives])
    mesh._bounds = np.stack([b[:, 0].min(0), b[:, 1].max(0)])
    return mesh


class ShowcaseRenderer(StageRenderer):
    """A :class:`StageRenderer` with the showcase look (see the module docstring)."""

    def __init__(self, path, size=(960, 540), yfov: float = 0.75, view_angle: float = 1.0, follow_smoothing=0.8):
        super().__init__(path, size, yfov)
        from pxr import Usd, UsdGeom

        pr = self.pyrender
        hints = render_hints(self.stage) or {"follow": [], "captions": [], "ground": "/World/Ground"}
        self.captions = []
        for c in hints["captions"]:
            prim_path, _, attr = c.partition(".")
            prim = self.stage.GetPrimAtPath(prim_path)
            if prim and prim.GetAttribute(attr):
                self.captions.append((prim.GetName(), prim.GetAttribute(attr)))
        self.yfov = yfov
        # lights kept from frame to frame: pyrender allocates a light's shadow map once
        self.sun = pr.DirectionalLight(color=(1.0, 0.95, 0.85), intensity=3.0)
        # the sky's fill: a point light (pyrender shadows every directional light, at 36 taps a pixel)
        self.fill = pr.PointLight(color=(0.55, 0.65, 1.0), intensity=1.0)
        # droplets as icosahedra: the shadow pass draws every one of them again
        import trimesh

        self.sphere = trimesh.creation.icosphere(subdivisions=0, radius=1.0)
        fps = self.stage.GetTimeCodesPerSecond() or 24.0
        self.times = np.arange(self.t0, self.t1 + 0.5)
        # the followed prims' centroids over time
        prims = [self.stage.GetPrimAtPath(p) for p in hints["follow"]]
        prims = [p for p in prims if p and p.IsA(UsdGeom.PointBased)]
        cents, spreads, sizes = [], [], []
        xf = UsdGeom.XformCache()
        for t in self.times:
            xf.SetTime(Usd.TimeCode(float(t)))
            cs, ext = [], []
            for p in prims:
                pts = np.asarray(UsdGeom.PointBased(p).GetPointsAttr().Get(Usd.TimeCode(float(t))) or [], float)
                if len(pts):
                    m = np.array(xf.GetLocalToWorldTransform(p)).T
                    pts = pts @ m[:3, :3].T + m[:3, 3]
                    cs.append(pts.mean(0))
                    ext.append(np.ptp(pts, 0).max())
            if cs:
                cs = np.array(cs)
                cents.append(cs.mean(0))
                spreads.append(np.linalg.norm(cs - cs.mean(0), axis=1).max())
                sizes.append(max(ext))
            else:
                lo, hi = self._bounds
                cents.append(0.5 * (lo + hi))
                spreads.append(0.5 * np.linalg.norm(hi - lo))
                sizes.append(1.0)
        cents, spreads = np.array(cents), np.array(spreads)
        sig = max(follow_smoothing * fps, 1e-3)
        k = np.exp(-0.5 * (np.arange(-int(3 * sig), int(3 * sig) + 1) / sig) ** 2)
        k /= k.sum()

        def smooth(a):
            pad = len(k) // 2
            ap = np.concatenate([np.repeat(a[:1], pad, 0), a, np.repeat(a[-1:], pad, 0)])
            return np.stack([np.convolve(ap[:, i], k, mode="valid") for i in range(a.shape[1])], 1)

        self.target = smooth(cents)
        vel = np.gradient(self.target, axis=0)
        heading = np.arctan2(vel[:, 0], vel[:, 2])
        heading = np.unwrap(np.where(np.hypot(vel[:, 0], vel[:, 2]) > 1e-4, heading, 0.0))
        self.heading = smooth(heading[:, None])[:, 0]
        body = float(np.percentile(sizes, 90))
        self.distance = smooth((2.0 * body + 1.3 * spreads + 0.6)[:, None])[:, 0]
        self.view_angle = view_angle
        # the ground: static, cropped around the target each frame
        g = self.stage.GetPrimAtPath(hints["ground"])
        self.ground = None
        if g and g.IsA(UsdGeom.Mesh):
            from ..io.usd_mesh import triangulate
            from ..rig.skin import vertex_normals

            mesh = UsdGeom.Mesh(g)
            gp = np.asarray(mesh.GetPointsAttr().Get(), float)
            tris = triangulate(mesh.GetFaceVertexCountsAttr().Get(), mesh.GetFaceVertexIndicesAttr().Get())
            self.ground = (gp, tris, vertex_normals(gp, tris), gp[tris].mean(1))
            self.ground_path = str(g.GetPath())
            tex = pr.Texture(
                source=checker_texture(), source_channels="RGB", sampler=pr.Sampler(wrapS=10497, wrapT=10497)
            )
            self.ground_material = pr.MetallicRoughnessMaterial(
                baseColorTexture=tex, metallicFactor=0.0, roughnessFactor=0.95
            )

    @property
    def _bounds(self):
        from .stage_geometry import bounds

        return bounds(self.stage)

    def camera_at(self, time: float) -> np.ndarray:
        i = int(np.clip(round(time - self.t0), 0, len(self.times) - 1))
        tgt = self.target[i]
        az = self.heading[i] + self.view_angle
        d = self.distance[i]
        eye = tgt + d * np.array([np.sin(az) * 0.96, 0.24, np.cos(az) * 0.96])
        return _look_at(eye, tgt + [0.0, 0.04 * d, 0.0]), tgt, d

    def _mesh_node(self, g):
        import trimesh

        pr = self.pyrender
        if not len(g.triangles):
            return None
        tm = trimesh.Trimesh(g.points, g.triangles, process=False)
        mat = pr.MetallicRoughnessMaterial(
            baseColorFactor=(*g.color, 1.0), metallicFactor=0.05, roughnessFactor=0.5, doubleSided=True
        )
        return pr.Mesh.from_trimesh(tm, material=mat, smooth=len(g.triangles) > 2)

    def _ground_node(self, tgt, radius):
        pr = self.pyrender
        gp, tris, gn, gc = self.ground
        keep = np.hypot(gc[:, 0] - tgt[0], gc[:, 2] - tgt[2]) < radius
        if not keep.any():
            return None
        t = tris[keep]
        used, inv = np.unique(t.reshape(-1), return_inverse=True)
        prim = pr.Primitive(
            positions=gp[used].astype(np.float32),
            normals=gn[used].astype(np.float32),
            texcoord_0=(gp[used][:, [0, 2]] / 2.0).astype(np.float32),
            indices=inv.reshape(-1, 3).astype(np.uint32),
            material=self.ground_material,
        )
        return pr.Mesh([prim])

    def render(self, time: float) -> np.ndarray:
        from .stage_geometry import CurvesGeom, PointsGeom, frame_geometry

        pr = self.pyrender
        pose, tgt, d = self.camera_at(time)
        scene = pr.Scene(bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=(0.22, 0.24, 0.3))
        for g in frame_geometry(self.stage, time):
            if isinstance(g, PointsGeom):
                for node in self._points_nodes(g):
                    scene.add(_with_bounds(node))
            elif isinstance(g, CurvesGeom):
                node = self._curves_node(g)
                if node is not None:
                    scene.add(_with_bounds(node))
            elif self.ground is not None and g.path == self.ground_path:
                continue
            else:
                node = self._mesh_node(g)
                if node is not None:
                    scene.add(_with_bounds(node))
        if self.ground is not None:
            node = self._ground_node(tgt, 3.2 * d)
            if node is not None:
                scene.add(_with_bounds(node))
        cam = pr.PerspectiveCamera(yfov=self.yfov, aspectRatio=self.size[0] / self.size[1], znear=0.05, zfar=60 * d)
        scene.add(cam, pose=pose)
        sun = _look_at(tgt + np.array([3.0, 7.0, 2.0]), tgt)
        scene.add(self.sun, pose=sun)
        self.fill.intensity = 6.0 * d * d
        scene.add(self.fill, pose=_look_at(tgt + d * np.array([-1.0, 1.2, -0.8]), tgt))
        flags = pr.RenderFlags.RGBA | pr.RenderFlags.SHADOWS_DIRECTIONAL
        color, depth = self.renderer.render(scene, flags=flags)
        rgb = color[..., :3].astype(np.float32) / 255.0
        a = color[..., 3:4].astype(np.float32) / 255.0
        # aerial perspective: far ground fades into the horizon colour, hiding the cropped edge
        fog = (1.0 - np.exp(-((depth / (1.7 * d)) ** 2)))[..., None].astype(np.float32)
        rgb = rgb * (1 - fog) + SKY_HORIZON.astype(np.float32) * fog
        look = -pose[:3, 2]
        out = rgb * a + sky(self.size, -np.arcsin(np.clip(look[1], -1, 1)), self.yfov) * (1 - a)
        img = np.ascontiguousarray((np.clip(out, 0, 1) * 255).astype(np.uint8))
        return self._caption(img, time) if self.captions else img

    def _caption(self, img, time: float):
        """Each caption attribute's value at ``time`` ("Hexapod: tripod") in the top-left corner."""
        from PIL import Image, ImageDraw, ImageFont  # pillow comes with imageio
        from pxr import Usd

        lines = [f"{name}: {str(attr.Get(Usd.TimeCode(time)) or '').replace('_', ' ')}" for name, attr in self.captions]
        h = self.size[1]
        font = ImageFont.load_default(size=max(12, h // 24))
        im = Image.fromarray(img)
        draw = ImageDraw.Draw(im, "RGBA")
        pad, step = h // 40, int(h / 24 * 1.35)
        width = max(draw.textlength(t, font=font) for t in lines)
        draw.rounded_rectangle(
            (pad, pad, 3 * pad + width, 2 * pad + step * len(lines)), radius=pad, fill=(20, 28, 40, 140)
        )
        for k, t in enumerate(lines):
            draw.text((2 * pad, 1.5 * pad + k * step), t, font=font, fill=(245, 245, 240, 255))
        return np.asarray(im)


STYLES["showcase"] = ShowcaseRenderer
