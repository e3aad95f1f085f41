"""One device-to-host copy per frame for the USD writers.

A writer names the device arrays a frame needs (joint-local matrices, skinned
points and normals, blend-shape weights); :meth:`HostBlock.gather` packs them
with one small kernel each into one float32 device buffer, copies that buffer
to the host once, and returns numpy views of it, already shaped as USD wants
them (joint translations, ``(i, j, k, real)`` quaternions, points). On the
CPU device the "copy" is a view of the buffer, valid until the next gather.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels.rig import skeleton as skel_kernels
from ..kernels.rig import skin as skin_kernels


def _rows(name: str, arr, dtype, first: int, count: int, device) -> None:
    if not isinstance(arr, wp.array) or arr.dtype != dtype or arr.ndim != 2:
        raise ValidationError(
            f"{name}: expected a 2-d Warp array of {dtype.__name__}, got {getattr(arr, 'dtype', type(arr))!r} {getattr(arr, 'shape', '')}"
        )
    if arr.device != device:
        raise ValidationError(f"{name}: on {arr.device}, the writer's device is {device}")
    if not (0 <= first and first + count <= arr.shape[0]):
        raise ValidationError(f"{name}: rows {first}..{first + count - 1} but the array has {arr.shape[0]}")


class JointSamples:
    """UsdSkel joint samples of rows ``first .. first + count`` of local matrices ``[N, J]`` (mat44):
    a view pair ``(translations [count, J, 3], rotations [count, J, 4])``."""

    def __init__(self, local: wp.array, first: int = 0, count: int | None = None, name: str = "local"):
        count = local.shape[0] - first if count is None else count
        self.local, self.first, self.count, self.name = local, int(first), int(count), name
        self.joints = local.shape[1] if isinstance(local, wp.array) and local.ndim == 2 else 0
        self.size = 7 * self.count * self.joints

    def check(self, device) -> None:
        _rows(self.name, self.local, wp.mat44, self.first, self.count, device)

    def pack(self, out: wp.array, offset: int) -> None:
        n = self.count * self.joints
        wp.launch(
            skel_kernels.joint_samples,
            (self.count, self.joints),
            inputs=[self.local, self.first],
            outputs=[out, offset, offset + 3 * n],
            device=out.device,
        )

    def view(self, host: np.ndarray, offset: int):
        n = self.count * self.joints
        t = host[offset : offset + 3 * n].reshape(self.count, self.joints, 3)
        q = host[offset + 3 * n : offset + 7 * n].reshape(self.count, self.joints, 4)
        return t, q


class Vec3Rows:
    """Rows ``first .. first + count`` of a ``[N, V]`` vec3 array (points, normals): a ``[count, V, 3]`` view."""

    def __init__(self, src: wp.array, first: int = 0, count: int | None = None, name: str = "points"):
        if isinstance(src, wp.array) and src.ndim == 1:
            src = src.reshape((1, src.shape[0]))
        count = src.shape[0] - first if count is None else count
        self.src, self.first, self.count, self.name = src, int(first), int(count), name
        self.width = src.shape[1] if isinstance(src, wp.array) and src.ndim == 2 else 0
        self.size = 3 * self.count * self.width

    def check(self, device) -> None:
        _rows(self.name, self.src, wp.vec3, self.first, self.count, device)

    def pack(self, out: wp.array, offset: int) -> None:
        wp.launch(
            skin_kernels.pack_vec3,
            (self.count, self.width),
            inputs=[self.src, self.first],
            outputs=[out, offset],
            device=out.device,
        )

    def view(self, host: np.ndarray, offset: int):
        return host[offset : offset + self.size].reshape(self.count, self.width, 3)


class FloatRows:
    """The first ``cols`` columns of rows ``first .. first + count`` of a ``[N, C]`` float array
    (blend-shape weights): a ``[count, cols]`` view."""

    def __init__(self, src: wp.array, cols: int, first: int = 0, count: int | None = None, name: str = "morph_weights"):
        count = src.shape[0] - first if count is None else count
        self.src, self.cols, self.first, self.count, self.name = src, int(cols), int(first), int(count), name
        self.size = self.count * self.cols

    def check(self, device) -> None:
        _rows(self.name, self.src, wp.float32, self.first, self.count, device)
        if self.src.shape[1] < self.cols:
            raise ValidationError(f"{self.name}: {self.src.shape[1]} columns, {self.cols} needed")

    def pack(self, out: wp.array, offset: int) -> None:
        wp.launch(
            skin_kernels.pack_floats,
            (self.count, self.cols),
            inputs=[self.src, self.first, self.cols],
            outputs=[out, offset],
            device=out.device,
        )

    def view(self, host: np.ndarray, offset: int):
        return host[offset : offset + self.size].reshape(self.count, self.cols)


class HostBlock:
    """A reusable float32 device buffer that a frame's arrays are packed into and copied out of once.

    ``copies`` counts the device-to-host copies made (one per :meth:`gather`).
    """

    def __init__(self, device):
        self.device = wp.get_device(device)
        self._buf: wp.array | None = None
        self.copies = 0

    def gather(self, parts) -> list:
        """Pack ``parts`` (:class:`JointSamples`, :class:`Vec3Rows`, :class:`FloatRows`), copy once,
        and return each part's numpy view, in order."""
        for p in parts:
            p.check(self.device)
        total = sum(p.size for p in parts)
        if self._buf is None or self._buf.shape[0] < total:
            self._buf = wp.empty(max(1, total), dtype=float, device=self.device)
        offset = 0
        for p in parts:
            if p.size:
                p.pack(self._buf, offset)
            offset += p.size
        host = self._buf[: max(1, total)].numpy()  # the frame's one device-to-host copy (a view on the CPU)
        self.copies += 1
        views, offset = [], 0
        for p in parts:
            views.append(p.view(host, offset))
            offset += p.size
        return views
