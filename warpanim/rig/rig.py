"""A rig: DOF mapping -> FK -> blend shapes -> smooth skinning, on the device.

The course's layered rig (CSE169 review, "Rigging"):
``DOF values -> DOF mapping -> skeleton FK -> shape interpolation -> skinning``.
Four launches per evaluation for any number of instances N: drivers, FK,
``W B^-1`` per joint, and one fused morph + skin kernel over N x V vertices.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .. import parallel
from ..errors import ValidationError
from ..kernels.rig import skin as skin_kernels


class Rig:
    """Ties a skeleton, a skin (with its blend shapes) and an optional :class:`DofMap`.

    Without a DOF map the inputs are the skeleton's DOFs followed by one
    weight per blend shape.
    """

    def __init__(self, skeleton, skin=None, dofmap=None):
        if skin is not None and skin.skeleton is not skeleton:
            raise ValidationError("Rig: the skin is bound to a different skeleton")
        if dofmap is not None:
            if dofmap.skeleton is not skeleton:
                raise ValidationError("Rig: the DOF map drives a different skeleton")
            if skin is not None and dofmap.morphs and len(dofmap.morphs) != skin.num_morphs:
                raise ValidationError(
                    f"Rig: the DOF map drives {len(dofmap.morphs)} morphs, the skin has {skin.num_morphs}"
                )
        self.skeleton, self.skin, self.dofmap = skeleton, skin, dofmap
        self.device = skeleton.device
        self._buffers: dict = {}

    @property
    def num_inputs(self) -> int:
        if self.dofmap is not None:
            return self.dofmap.num_inputs
        return self.skeleton.num_dofs + (self.skin.num_morphs if self.skin is not None else 0)

    def _bufs(self, n: int) -> dict:
        b = self._buffers.get(n)
        if b is None:
            dev, sk = self.device, self.skeleton
            J, D = sk.num_joints, sk.num_dofs
            M = max(1, self.skin.num_morphs if self.skin is not None else 0)
            V = self.skin.num_vertices if self.skin is not None else 0
            P = max(1, len(self.dofmap.params)) if self.dofmap is not None else 1
            slots = self.dofmap.num_inputs + len(self.dofmap.outputs) if self.dofmap is not None else 1
            b = dict(
                dofs=wp.zeros((n, max(1, D)), dtype=float, device=dev),
                morphs=wp.zeros((n, M), dtype=float, device=dev),
                params=wp.zeros((n, P), dtype=float, device=dev),
                slots=wp.zeros((n, slots), dtype=float, device=dev),
                local=wp.zeros((n, J), dtype=wp.mat44, device=dev),
                world=wp.zeros((n, J), dtype=wp.mat44, device=dev),
                mats=wp.zeros((n, J), dtype=skin_kernels.mat34, device=dev),
                points=wp.zeros((n, V), dtype=wp.vec3, device=dev),
                normals=wp.zeros((n, V), dtype=wp.vec3, device=dev),
            )
            self._buffers = {n: b}  # keep one batch size's buffers
        return b

    def evaluate_device(self, inputs: wp.array) -> dict:
        """Evaluate ``inputs [N, num_inputs]`` (device); returns the device buffers
        ``dofs, morphs, params, local, world, points, normals`` (reused across calls).

        ``local`` and ``world`` (``[N, J]`` mat44, ``W = W_parent L``) come from
        one FK pass; :class:`~warpanim.io.usd_skel_tracks.SkelTrack` and
        :class:`~warpanim.io.usd_tracks.MeshTrack` write these buffers to USD
        in one device-to-host copy per frame.

        With ``inputs.requires_grad`` the evaluation is differentiable: it runs the kernels
        of :mod:`warpanim.kernels.rig.grad` (FK, blend shapes, linear blend skinning) into
        fresh arrays with gradients (``dofs``, ``local``, ``world``, ``mats``, ``points``,
        ``normals``), so under a ``wp.Tape`` a loss of ``["points"]`` carries its gradient
        back to ``inputs.grad``. A DOF map or dual-quaternion skinning has no
        differentiable form yet and raises :class:`~warpanim.errors.GradientError`.
        """
        if inputs.requires_grad:
            return self._evaluate_tape(inputs)
        n = inputs.shape[0]
        b = self._bufs(n)
        sk = self.skeleton
        if self.dofmap is not None:
            self.dofmap.evaluate_device(inputs, b["dofs"], b["morphs"], b["params"], b["slots"])
            dofs, morphs = b["dofs"], b["morphs"]
        else:
            D = sk.num_dofs
            wp.copy(b["dofs"], inputs) if self.num_inputs == D else _split(inputs, D, b["dofs"], b["morphs"])
            dofs, morphs = b["dofs"], b["morphs"]
        sk.fk_device(dofs, b["world"], b["local"])
        if self.skin is not None:
            self.skin.skinning_matrices(b["world"], b["mats"])
            self.skin.deform_device(b["mats"], morphs, b["points"], b["normals"])
        return b

    def _evaluate_tape(self, inputs: wp.array) -> dict:
        from ..errors import GradientError

        if self.dofmap is not None:
            raise GradientError("Rig.evaluate_device: a DOF map has no differentiable form yet; drive the DOFs")
        if inputs.ndim != 2 or inputs.shape[1] != self.num_inputs:
            raise ValidationError(f"inputs: expected shape (N, {self.num_inputs}), got {inputs.shape}")
        world, local = self.skeleton.fk_tape(inputs)
        out = dict(dofs=inputs, local=local, world=world)
        if self.skin is not None:
            points, normals, mats = self.skin.deform_tape(world, inputs, self.skeleton.num_dofs)
            out.update(mats=mats, points=points, normals=normals)
        return out

    def evaluate(self, inputs):
        """``(points [N, V, 3], normals [N, V, 3])`` numpy for ``inputs [N, num_inputs]``."""
        x = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
        if x.shape[1] != self.num_inputs:
            raise ValidationError(f"inputs: expected shape (N, {self.num_inputs}), got {x.shape}")
        if not np.all(np.isfinite(x)):
            n, k = np.argwhere(~np.isfinite(x))[0]
            raise ValidationError(f"inputs[{n}, {k}]: not finite")
        b = self.evaluate_device(wp.array(x, dtype=float, device=self.device))
        return b["points"].numpy(), b["normals"].numpy()

    def params(self, inputs) -> np.ndarray:
        """The DOF map's parameter outputs ``[N, P]`` for ``inputs``."""
        if self.dofmap is None:
            return np.zeros((len(np.atleast_2d(inputs)), 0))
        return self.dofmap.evaluate(inputs)[2]


def _split(inputs, d, dofs, morphs):
    """Copy the first ``d`` columns to ``dofs`` and the rest to ``morphs`` (no DOF map)."""
    from ..kernels.rig import dofmap as K

    n = inputs.shape[0]
    parallel.launch(K.split_outputs, (n, d), [inputs, 0, dofs], device=inputs.device, cost_ns=1.5)
    m = inputs.shape[1] - d
    if m:
        parallel.launch(K.split_outputs, (n, m), [inputs, d, morphs], device=inputs.device, cost_ns=1.5)
