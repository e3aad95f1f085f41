"""Walkers on a USD stage: skinned creatures, the terrain, the showcase render hints."""

from __future__ import annotations

import numpy as np
from pxr import Vt

from ..rig.rig import Rig


class WalkerTrack:
    """A skinned creature driven by a :class:`~warpanim.gait.walker.Walker` (one instance),
    written as UsdSkel with a baked mesh (``/World/<name>`` and ``/World/<name>Baked``)."""

    def __init__(self, cache, walker, skin, name: str, color=None, instance: int = 0):
        self.walker, self.instance = walker, instance
        self.rig = Rig(walker.skeleton, skin)
        self.track = cache.skel(f"/World/{name}", walker.skeleton, skin, baked=True, color=color)
        self.name = name
        self.gait_attr = cache.attribute(f"/World/{name}", "warpanim:gait")

    @property
    def baked_path(self) -> str:
        return f"/World/{self.name}Baked"

    @property
    def gait_caption(self) -> str:
        return f"/World/{self.name}.warpanim:gait"

    def write(self, frame: int) -> None:
        w = self.walker
        self.track.write_rig(frame, self.rig.evaluate_device(w.dofs), instance=self.instance)
        self.gait_attr.write(frame, w.gait_names()[self.instance])


def write_terrain(cache, terrain, path: str = "/World/Ground", stride: int = 1, color=(0.45, 0.5, 0.42)):
    """The heightfield as a static triangle mesh (``warpanim:checker`` tiles it in the showcase)."""
    pts, tris, _ = terrain.mesh(stride)
    return cache.static_mesh(path, pts, np.full(len(tris), 3), tris.reshape(-1), color=color)


def set_render_hints(cache, follow, style: str = "showcase", captions=(), **extra) -> None:
    """Tell :mod:`warpanim.render` how to draw this file: the showcase look, following ``follow``
    (prim paths whose points the camera tracks), with ``captions`` (``"/prim.attribute"`` paths of
    time-sampled strings, e.g. each walker's ``warpanim:gait``) written in a corner."""
    layer = cache.stage.GetRootLayer()
    data = dict(layer.customLayerData)
    data["warpanim:render"] = {
        "style": style,
        "follow": Vt.StringArray(list(follow)),
        "captions": Vt.StringArray(list(captions)),
        **extra,
    }
    layer.customLayerData = data
