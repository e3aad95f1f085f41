"""Time integrators for particles (CSE169 review, "Integration").

Forward Euler is the course's scheme exactly (position from the old
velocity); symplectic Euler updates velocity first and is the default,
because it keeps orbits and springs bounded in energy.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..errors import ValidationError
from ..kernels import particles as K


class FusedPlanes:
    """Plane contacts packed for the integrator kernel: ``planes[p] = (n, offset)``,
    ``params[p] = (restitution, mu_static, mu_dynamic, rest_speed)``."""

    _none: dict = {}

    def __init__(self, planes, device):
        self.count = len(planes)
        rows = np.asarray([(*p.normal, p.offset) for p in planes], dtype=np.float32).reshape(-1, 4)
        pars = np.asarray([p._params() for p in planes], dtype=np.float32).reshape(-1, 4)
        self.planes = wp.array(rows, dtype=wp.vec4, device=device)
        self.params = wp.array(pars, dtype=wp.vec4, device=device)

    @classmethod
    def none(cls, device) -> "FusedPlanes":
        """The empty set (cached per device)."""
        key = str(device)
        if key not in cls._none:
            cls._none[key] = cls([], device)
        return cls._none[key]


class SymplecticEuler:
    """``v += f/m dt; x += v dt`` (semi-implicit Euler)."""

    kernel = K.integrate_symplectic_checked

    def apply(self, model, state, dt: float, status, planes=None) -> None:
        """Integrate, resolve ``planes`` (a :class:`FusedPlanes`, or none), age,
        retire expired particles and NaN-check, in one launch."""
        if planes is None:
            planes = FusedPlanes.none(model.device)
        wp.launch(
            self.kernel,
            model.count,
            inputs=[state.x, state.v, state.f, model.inv_mass, state.alive, dt, state.age, state.lifetime, status, model.radius, planes.planes, planes.params],
            device=model.device,
        )


class ForwardEuler(SymplecticEuler):
    """``x += v dt; v += f/m dt`` (explicit Euler, as the course gives it)."""

    kernel = K.integrate_forward_euler_checked


INTEGRATORS = {"symplectic": SymplecticEuler, "euler": ForwardEuler}


def make_integrator(name: str):
    """Return the integrator called ``name`` (``symplectic`` or ``euler``)."""
    try:
        return INTEGRATORS[name]()
    except KeyError:
        raise ValidationError(f"integrator: unknown {name!r}; choose one of {sorted(INTEGRATORS)}") from None
