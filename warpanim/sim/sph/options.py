"""The options of an SPH fluid, one dataclass for every solver (WCSPH, PCISPH, DFSPH).

:class:`SPHOptions` holds every setting of the fluid model (support radius, rest density,
viscosities, cohesion, boundary particles, periodic box, smoothing kernel, Verlet skin) and
of the pressure solves (step, tolerances, iterations). It is checked once, when it is
made; a solver takes it as is (``DFSPH(options)``), or takes the same names as keywords
(``DFSPH(h=0.04, spacing=0.02, dt=2e-3, cohesion=1.0)``) or positionally in its historical
order, and :func:`resolve` turns all three into one :class:`SPHOptions`. Options left
``None`` take the solver's default (:attr:`SPHSolver.defaults`); an option that a solver
does not use (``tolerance`` for WCSPH, ``warm_start`` for PCISPH) is refused with an error
that names it and the solvers that do use it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ValidationError
from ...validate import as_float_array, check_scalar, check_vec3
from . import smoothing as KS

# options only the pressure solves use, and which solvers those are
SOLVER_OPTIONS = {
    "dt": ("PCISPH", "DFSPH"),
    "tolerance": ("PCISPH", "DFSPH"),
    "max_iterations": ("PCISPH", "DFSPH"),
    "min_iterations": ("PCISPH", "DFSPH"),
    "divergence_tolerance": ("DFSPH",),
    "warm_start": ("DFSPH",),
}


@dataclass(frozen=True, eq=False)
class SPHOptions:
    """Every option of an SPH fluid and its solver (SI units), checked once when made.

    The fluid model (all solvers):
        h: support radius (m, > 0); about 2x the particle spacing.
        rho0: rest density (kg/m^3; water 1000).
        max_speed: the largest expected speed (m/s, e.g. ``sqrt(2 g H)``). WCSPH takes the
            speed of sound ``c = 10 max_speed`` from it (Tait stiffness ``B = rho0 c^2 / 7``,
            Becker & Teschner 2007); every solver uses c in Monaghan's artificial
            viscosity. ``None``: the solver's default (WCSPH 3, PCISPH and DFSPH 1).
        viscosity: mu (Pa s) of the Laplacian viscosity (Muller, Charypar & Gross 2003 eq. 14).
        alpha: Monaghan's artificial viscosity (dimensionless, 0.1-0.5 typical).
        spacing: the lattice spacing of the particles (m). WCSPH uses it only to warn of
            too few neighbours; PCISPH (its delta, Solenthaler & Pajarola 2009 eq. 8) and
            DFSPH (the floor of its factor, Bender & Koschier 2015 eq. 9) need it.
        skin: the Verlet list's skin, a fraction of h: neighbours within ``h (1 + skin)``,
            rebuilt when a particle has moved half the skin.
        max_neighbors: the Verlet list's first row length (it grows, never drops one).
        boundary: Akinci et al. 2012 boundary particle positions ``[N, 3]`` (m), or None.
        boundary_spacing: accepted and unused (Akinci volumes come from the particles' own sums).
        periodic: ``(lo, hi)`` corners (m) of a periodic box, or None; each side longer than
            ``2 h (1 + skin)``; not with boundary particles.
        cohesion: surface tension gamma (m^4 / (kg s^2)) of Akinci, Akinci & Teschner 2013's
            cohesion force ``-gamma m_i m_j 2 rho0 / (rho_i + rho_j) C(r) r_hat``; 0 is off.
        kernel: ``"cubic"`` (cubic spline), ``"muller"`` (poly6 / spiky) or ``"wendland"``.
        boundary_viscosity: nu_b (m^2/s) of the friction against boundary particles, a
            scalar or one value per boundary particle; 0 is frictionless.

    The pressure solves (``None``: the solver's default; refused by solvers without them):
        dt: the step (s) of PCISPH and DFSPH (required there).
        tolerance: the average relative density error to reach (PCISPH, DFSPH; 1e-3).
        max_iterations, min_iterations: passes per solve (PCISPH 50 and 3, DFSPH 100 and 2).
        divergence_tolerance: DFSPH's average ``drho/dt dt / rho0`` (1e-3).
        warm_start: DFSPH starts its density solve from the last step's (True).
    """

    h: float
    rho0: float = 1000.0
    max_speed: float | None = None
    viscosity: float = 0.01
    alpha: float = 0.2
    spacing: float | None = None
    skin: float = 0.1
    max_neighbors: int = 96
    boundary: Any = None
    boundary_spacing: float | None = None
    periodic: Any = None
    cohesion: float = 0.0
    kernel: str = "cubic"
    boundary_viscosity: Any = 0.0
    dt: float | None = None
    tolerance: float | None = None
    max_iterations: int | None = None
    min_iterations: int | None = None
    divergence_tolerance: float | None = None
    warm_start: bool | None = None

    def __post_init__(self):
        h = check_scalar("h", self.h, positive=True)
        KS.kernel_kind(self.kernel)
        nb = 0
        if self.boundary is not None:
            nb = len(as_float_array("boundary", self.boundary, (None, 3)))
        if np.ndim(self.boundary_viscosity) == 0:
            check_scalar("boundary_viscosity", self.boundary_viscosity, nonnegative=True)
        else:
            nub = as_float_array("boundary_viscosity", self.boundary_viscosity, (nb,))
            if np.any(nub < 0):
                raise ValidationError(f"boundary_viscosity: {int((nub < 0).sum())} negative values (m^2/s)")
        check_scalar("cohesion", self.cohesion, nonnegative=True)
        check_scalar("rho0", self.rho0, positive=True)
        if self.max_speed is not None:
            check_scalar("max_speed", self.max_speed, positive=True)
        check_scalar("viscosity", self.viscosity, nonnegative=True)
        check_scalar("alpha", self.alpha, nonnegative=True)
        skin = check_scalar("skin", self.skin, nonnegative=True) * h
        if int(self.max_neighbors) < 1:
            raise ValidationError(f"max_neighbors: must be >= 1, got {self.max_neighbors}")
        if self.periodic is not None:
            lo, hi = (
                np.asarray(check_vec3(n, c), float) for n, c in zip(("periodic lo", "periodic hi"), self.periodic)
            )
            size = hi - lo
            if np.any(size <= 2.0 * (h + skin)):
                raise ValidationError(
                    f"SPHOptions: periodic box size {size.tolist()} m must exceed 2 (h + skin) = {2 * (h + skin):g} m on every axis"
                )
            if self.boundary is not None:
                raise ValidationError("SPHOptions: a periodic box cannot also have boundary particles")
        if self.spacing is not None:
            check_scalar("spacing", self.spacing, positive=True)
        for name in ("dt", "tolerance", "divergence_tolerance"):
            if getattr(self, name) is not None:
                check_scalar(name, getattr(self, name), positive=True)
        for name, least in (("max_iterations", 1), ("min_iterations", 0)):
            v = getattr(self, name)
            if v is not None and (int(v) != v or v < least):
                raise ValidationError(f"{name}: must be an integer >= {least}, got {v!r}")

    def replace(self, **changes) -> SPHOptions:
        """A copy with ``changes`` (checked again)."""
        unknown = sorted(set(changes) - set(FIELDS))
        if unknown:
            raise ValidationError(f"SPHOptions: unknown option(s) {unknown}; the options are {list(FIELDS)}")
        return dataclasses.replace(self, **changes)

    def given(self) -> dict:
        """The options not left ``None``."""
        return {k: getattr(self, k) for k in FIELDS if getattr(self, k) is not None}


FIELDS = tuple(f.name for f in dataclasses.fields(SPHOptions))


def resolve(solver, args: tuple, kw: dict) -> SPHOptions:
    """The options of ``solver`` (an SPH solver class) built as ``solver(*args, **kw)``.

    ``args`` are the historical positional options (``solver.positional``), or one
    :class:`SPHOptions` (also accepted as ``options=``) that ``kw`` then overrides. Options
    left ``None`` take ``solver.defaults``; one in :data:`SOLVER_OPTIONS` that the solver
    does not use, or a name that is no option, is refused naming it; ``solver.required``
    must be given."""
    name = solver.name
    base = kw.pop("options", None)
    if args and isinstance(args[0], SPHOptions):
        if base is not None:
            raise ValidationError(f"{name}: options given twice (positionally and as options=)")
        base, args = args[0], args[1:]
        if args:
            raise ValidationError(f"{name}: after an SPHOptions give the other options by keyword")
    if base is not None and not isinstance(base, SPHOptions):
        raise ValidationError(f"{name}: options must be an SPHOptions, got {type(base).__name__}")
    if len(args) > len(solver.positional):
        raise ValidationError(
            f"{name}: takes at most {len(solver.positional)} positional options "
            f"({', '.join(solver.positional)}), got {len(args)}"
        )
    given = dict(zip(solver.positional, args))
    twice = sorted(set(given) & set(kw))
    if twice:
        raise ValidationError(f"{name}: option(s) {twice} given both positionally and by keyword")
    given.update(kw)
    unknown = sorted(set(given) - set(FIELDS))
    if unknown:
        raise ValidationError(f"{name}: unknown option(s) {unknown}; the options are {list(FIELDS)}")
    opts = base.replace(**given) if base is not None else SPHOptions(**given)
    for key, users in SOLVER_OPTIONS.items():
        if getattr(opts, key) is not None and name not in users:
            raise ValidationError(
                f"{name}: option {key!r} is not supported by {name}; it belongs to the pressure solve of "
                f"{' and '.join(users)}"
                + (" (WCSPH steps with the system's dt; max_step() is its CFL step)" if key == "dt" else "")
            )
    fill = {k: v for k, v in solver.defaults.items() if getattr(opts, k) is None}
    if fill:
        opts = dataclasses.replace(opts, **fill)
    missing = [k for k in solver.required if getattr(opts, k) is None]
    if missing:
        raise ValidationError(f"{name}: needs option(s) {missing} (m, s)")
    return opts
