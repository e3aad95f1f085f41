"""Time integrators for particles (CSE169 review, "Integration").

Forward Euler is the course's scheme exactly (position from the old
velocity); symplectic Euler updates velocity first and is the default,
because it keeps orbits and springs bounded in energy.
"""

from __future__ import annotations

import warp as wp

from ..errors import ValidationError
from ..kernels import particles as K


class SymplecticEuler:
    """``v += f/m dt; x += v dt`` (semi-implicit Euler)."""

    kernel = K.integrate_symplectic_checked

    def apply(self, model, state, dt: float, status) -> None:
        """Integrate, age, retire expired particles and NaN-check, in one launch."""
        wp.launch(self.kernel, model.count, inputs=[state.x, state.v, state.f, model.inv_mass, state.alive, dt, state.age, state.lifetime, status], device=model.device)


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
