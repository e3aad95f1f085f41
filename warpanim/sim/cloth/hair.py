"""Hair: strands as particle chains with stretch and bending springs.

(CSE169 review, "Hair" as spring-mass chains.) Strand s has ``segments + 1``
particles from its root along ``direction``; stretch springs join
neighbours, bending springs skip one particle. Roots are pinned (kinematic)
and follow a moving surface through :class:`~warpanim.sim.particles.colliders.PinTargets`.
"""

from __future__ import annotations

import numpy as np

from ...errors import ValidationError
from ...validate import as_float_array, check_scalar
from ..particles.forces import SpringDampers
from ..particles.system import ParticleSystem


def make_hair(
    roots,
    directions,
    length: float,
    segments: int = 12,
    mass: float = 1e-4,
    ks=(200.0, 2.0),
    kd=(0.05, 0.005),
    radius: float = 0.002,
    device=None,
    requires_grad: bool = False,
):
    """Strands from ``roots [S, 3]`` along ``directions [S, 3]``.

    Args:
        length: strand length m; segments: springs per strand (>= 2).
        mass: kg per strand, spread over its particles.
        ks, kd: ``(stretch, bend)`` stiffness N/m and damping N s/m.
        requires_grad: state and spring parameters with gradients, for
            :meth:`~warpanim.sim.core.System.rollout` under a ``wp.Tape``.

    Returns ``(system, springs, root_index [S])``; particle ``s * (segments + 1) + k``
    is the k-th of strand s.
    """
    r = as_float_array("roots", roots, (None, 3))
    d = as_float_array("directions", directions, (len(r), 3))
    n = np.linalg.norm(d, axis=1)
    if np.any(n < 1e-12):
        raise ValidationError(f"directions[{int(np.flatnonzero(n < 1e-12)[0])}]: zero vector")
    d = d / n[:, None]
    length = check_scalar("length", length, positive=True)
    segments = int(segments)
    if segments < 2:
        raise ValidationError("segments: needs at least 2 (bending springs skip one particle)")
    S, P = len(r), segments + 1
    u = np.linspace(0, length, P)
    x = (r[:, None, :] + u[None, :, None] * d[:, None, :]).reshape(-1, 3)
    base = (np.arange(S) * P)[:, None]
    stretch = np.stack([(base + np.arange(segments)).ravel(), (base + np.arange(1, P)).ravel()], 1)
    bend = np.stack([(base + np.arange(segments - 1)).ravel(), (base + np.arange(2, P)).ravel()], 1)
    pinned = np.zeros(S * P, dtype=bool)
    pinned[np.arange(S) * P] = True
    system = ParticleSystem(
        x,
        mass=check_scalar("mass", mass, positive=True) / P,
        radius=radius,
        pinned=pinned,
        device=device,
        strands=(S, P),
        requires_grad=requires_grad,
    )
    pairs = np.concatenate([stretch, bend])
    kind = np.concatenate([np.zeros(len(stretch), int), np.ones(len(bend), int)])
    springs = system.add_force(
        SpringDampers(pairs, ks=np.asarray(ks, float)[kind], kd=np.asarray(kd, float)[kind], kind=kind)
    )
    return system, springs, np.arange(S) * P
