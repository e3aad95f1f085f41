"""Forces and sources of the grid fluid, in the core's slots: smoke buoyancy (a
:class:`~warpanim.sim.core.Force` accumulating into the state's face
accelerations ``fu, fv, fw``) and a smoke source (a
:class:`~warpanim.sim.core.Source` run before the forces each step), plus a
moving sphere obstacle, and :func:`grid_fluid`, which composes a System.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ...errors import ValidationError
from ...kernels.sim.grid import forces as KF
from ...kernels.sim.grid import obstacle as KO
from ...validate import as_float_array, check_scalar
from ..core import Force, Source


class Buoyancy(Force):
    """Smoke buoyancy ``f = (-alpha rho + beta (T - T_amb)) y`` (m/s^2) on the vertical faces
    (Fedkiw, Stam & Jensen 2001, eq. 8): smoke density ``rho`` pulls down, heat lifts."""

    kernel = KF.buoyancy

    def __init__(self, alpha: float = 0.05, beta: float = 1.0, ambient: float = 0.0):
        self.alpha = check_scalar("alpha", alpha, nonnegative=True)
        self.beta = check_scalar("beta", beta, nonnegative=True)
        self.ambient = check_scalar("ambient", ambient)

    def apply(self, model, state) -> None:
        wp.launch(
            KF.buoyancy,
            dim=state.fv.shape,
            device=model.device,
            inputs=[state.density, state.temperature, state.fv, self.alpha, self.beta, self.ambient],
        )


class SmokeSource(Source):
    """Keeps a sphere (a disc on a 2D grid) of ``radius`` m about ``center`` (m, world) at
    density ``density`` and temperature ``temperature`` and, unless ``velocity`` is None,
    its faces at ``velocity`` (m/s; :meth:`set_velocity` changes it between frames)."""

    kernel = KF.inject

    def __init__(self, center, radius: float, density: float = 1.0, temperature: float = 1.0, velocity=None):
        self.center = as_float_array("center", center, (3,))
        self.radius = check_scalar("radius", radius, positive=True)
        self.density = check_scalar("density", density, nonnegative=True)
        self.temperature = check_scalar("temperature", temperature)
        self.velocity = None if velocity is None else as_float_array("velocity", velocity, (3,))

    def bind(self, model, state) -> None:
        super().bind(model, state)
        v = self.velocity if self.velocity is not None else np.zeros(3)
        self._vel = wp.array([v], dtype=wp.vec3, device=model.device)  # read on the device: graphs stay valid

    def set_velocity(self, velocity) -> None:
        """A new source velocity (m/s) from the next step on (host, between frames)."""
        if self.velocity is None:
            raise ValidationError("SmokeSource: built without a velocity; give one to set it later")
        self.velocity = as_float_array("velocity", velocity, (3,))
        self._vel.assign(wp.array([self.velocity], dtype=wp.vec3, device=self._vel.device))

    def apply(self, model, state, dt: float) -> None:
        c = wp.vec3(*(self.center - model.origin))
        wp.launch(
            KF.inject,
            dim=model.shape,
            device=model.device,
            inputs=[
                state.density,
                state.temperature,
                state.u,
                state.v,
                state.w,
                c,
                self.radius,
                self.density,
                self.temperature,
                self._vel,
                int(self.velocity is not None),
                model.dx,
            ],
        )


class SphereObstacle(Source):
    """A solid sphere of ``radius`` m moving at constant ``velocity`` (m/s) from ``center``:
    each step its cells become solid with that velocity (faces then carry it, so the fluid
    is pushed), cells it leaves become fluid. Its centre is a state field (rewinds)."""

    kernel = KO.rasterise_sphere

    def __init__(self, center, radius: float, velocity=(0.0, 0.0, 0.0)):
        self.center0 = as_float_array("center", center, (3,))
        self.radius = check_scalar("radius", radius, positive=True)
        self.velocity = as_float_array("velocity", velocity, (3,))

    def bind(self, model, state) -> None:
        super().bind(model, state)
        self.field = state.unique_name("sphere") + "center"
        arr = state.add(self.field, wp.array([self.center0 - model.origin], dtype=wp.vec3, device=model.device))
        wp.launch(
            KO.rasterise_sphere,
            dim=model.shape,
            device=model.device,
            inputs=[state.solid, state.solid_vel, arr, self.radius, wp.vec3(*self.velocity), model.dx, 0.0],
        )

        self.origin = model.origin
        state.host["moving_solids"] = True  # the solver reclassifies cells every step

    def kernels(self) -> list:
        return [KO.rasterise_sphere, KO.advance_centre]

    def center(self, state) -> np.ndarray:
        """Current center (m, world)."""
        return getattr(state, self.field).numpy()[0] + self.origin

    def centre(self, state) -> np.ndarray:
        """Deprecated spelling of :meth:`center` (goes in the next release)."""
        import warnings

        warnings.warn("SphereObstacle.centre is now center", DeprecationWarning, stacklevel=2)
        return self.center(state)

    def apply(self, model, state, dt: float) -> None:
        c = getattr(state, self.field)
        vel = wp.vec3(*self.velocity)
        wp.launch(
            KO.rasterise_sphere,
            dim=model.shape,
            device=model.device,
            inputs=[state.solid, state.solid_vel, c, self.radius, vel, model.dx, dt],
        )
        wp.launch(KO.advance_centre, dim=1, device=model.device, inputs=[c, vel, dt])
