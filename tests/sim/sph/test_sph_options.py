"""One SPH model, three solvers: the options dataclass, refusals by name, DFSPH's cohesion,
and components that reach the fluid only through its public surface."""

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.sim.coupling import sph_rigid
from warpanim.sim.particles.system import ParticleSystem
from warpanim.sim.sph import smoothing as KS
from warpanim.sim.sph.fluid import XSPH, calibrated_mass, fluid_box_boundary, lattice

D = 0.05
H = 2 * D
DT = 2e-3
SOLVERS = {"wcsph": wa.WCSPH, "pcisph": wa.PCISPH, "dfsph": wa.DFSPH}
# the options each run changes from its defaults (every one works with every solver)
CHANGES = {
    "cohesion": {"cohesion": 2.0},
    "friction": {"viscosity": 0.1, "boundary_viscosity": 0.02},
    "list": {"skin": 0.3, "max_neighbors": 8, "alpha": 0.05},
    "kernel": {"kernel": "wendland", "rho0": 998.0, "max_speed": 2.0},
}


def _dam(make_solver, kernel="cubic", steps=5):
    """A 6 x 4 x 6 block in a box of boundary particles, stepped ``steps`` times."""
    x = lattice((0, 0, 0), (6 * D, 4 * D, 6 * D), D)
    x[:, 0] += 0.01 * np.sin(7 * x[:, 1])  # off the lattice: every force is nonzero
    s = ParticleSystem(x, mass=calibrated_mass(D, H, 1000.0, kernel), radius=0.5 * D, device="cpu")
    s.add_force(wa.Gravity((0.0, -9.81, 0.0)))
    fluid = s.set_solver(make_solver())
    for _ in range(steps):
        s.step(DT)
    return {"x": s.positions(), "v": s.velocities(), "rho": fluid.rho.numpy(), "p": fluid.p.numpy()}


def _walls():
    return fluid_box_boundary((0, 0, 0), (6 * D, 8 * D, 6 * D), D)[0]


def _same(a, b) -> bool:
    return all(np.array_equal(a[k], b[k]) for k in a)


def _solver_args(name):
    return {} if name == "wcsph" else {"spacing": D, "dt": DT}


@pytest.mark.parametrize("change", list(CHANGES))
@pytest.mark.parametrize("name", list(SOLVERS))
def test_an_option_gives_the_same_bits_through_the_dataclass_as_through_keywords(name, change):
    cls, walls, opts = SOLVERS[name], _walls(), CHANGES[change]
    kernel = opts.get("kernel", "cubic")
    common = {"h": H, "boundary": walls, **_solver_args(name)}
    by_keyword = _dam(lambda: cls(**common, **opts), kernel)
    by_options = _dam(lambda: cls(wa.SPHOptions(**common, **opts)), kernel)
    by_options_kw = _dam(lambda: cls(wa.SPHOptions(**common), **opts), kernel)  # options, then changes
    assert _same(by_keyword, by_options) and _same(by_keyword, by_options_kw)
    # and the option is used: the run differs from the defaults' (same kernel and mass)
    base = {k: v for k, v in opts.items() if k == "kernel"}
    default = _dam(lambda: cls(wa.SPHOptions(**common, **base)), kernel)
    assert not _same(by_keyword, default)
    assert np.isfinite(by_keyword["x"]).all() and np.abs(by_keyword["x"] - default["x"]).max() > 0


@pytest.mark.parametrize(
    "name, opts",
    [
        ("pcisph", {"tolerance": 1e-4, "min_iterations": 5, "max_iterations": 20}),
        ("dfsph", {"tolerance": 1e-4, "min_iterations": 4, "max_iterations": 30}),
        ("dfsph", {"divergence_tolerance": 1e-5, "warm_start": False}),
    ],
)
def test_a_pressure_solve_option_gives_the_same_bits_through_the_dataclass(name, opts):
    cls, common = SOLVERS[name], {"h": H, "boundary": _walls(), **_solver_args(name)}
    by_keyword = _dam(lambda: cls(**common, **opts))
    assert _same(by_keyword, _dam(lambda: cls(wa.SPHOptions(**common, **opts))))
    assert not _same(by_keyword, _dam(lambda: cls(wa.SPHOptions(**common))))


@pytest.mark.parametrize("name", list(SOLVERS))
def test_a_periodic_box_gives_the_same_bits_through_the_dataclass_for_every_solver(name):
    lo, hi = np.zeros(3), np.full(3, 6 * D)
    x = lattice(lo, hi, D)
    v = np.random.default_rng(2).normal(0.0, 0.05, x.shape)  # m/s: a stirred lattice (PCISPH's delta wants one)
    dt = 5e-4  # under WCSPH's CFL step (0.6 ms at max_speed 3)
    kw = {"h": H, "periodic": (lo, hi), "cohesion": 1.0, **({} if name == "wcsph" else {"spacing": D, "dt": dt})}

    def run(solver):
        s = ParticleSystem(x, velocities=v, mass=calibrated_mass(D, H, 1000.0), radius=0.5 * D, device="cpu")
        s.add_constraint(wa.PeriodicBox(lo, hi))
        fluid = s.set_solver(solver)
        for _ in range(10):
            s.step(dt)
        return {"x": s.positions(), "v": s.velocities(), "rho": fluid.rho.numpy()}

    by_keyword = run(SOLVERS[name](**kw))
    assert _same(by_keyword, run(SOLVERS[name](wa.SPHOptions(**kw))))
    # the images fill every face: within 1% of rho0 (measured 0.4%, 0.15%, 0.04%)
    assert np.abs(by_keyword["rho"] / 1000.0 - 1.0).max() < 0.01


@pytest.mark.parametrize("name", list(SOLVERS))
def test_the_historical_positional_order_still_gives_the_same_bits(name):
    walls = _walls()
    if name == "wcsph":  # h, rho0, max_speed, viscosity, alpha, spacing
        old = lambda: wa.SPHFluid(H, 1000.0, 2.0, 0.05, 0.1, D, boundary=walls)  # noqa: E731
    elif name == "pcisph":  # h, spacing, dt, rho0, max_speed, viscosity, alpha, tolerance
        old = lambda: wa.PCISPHFluid(H, D, DT, 1000.0, 2.0, 0.05, 0.1, 1e-3, boundary=walls)  # noqa: E731
    else:  # h, spacing, dt, rho0, max_speed, viscosity, alpha, tolerance, divergence_tolerance
        old = lambda: wa.DFSPHFluid(H, D, DT, 1000.0, 2.0, 0.05, 0.1, 1e-3, 1e-3, boundary=walls)  # noqa: E731
    opts = wa.SPHOptions(h=H, max_speed=2.0, viscosity=0.05, alpha=0.1, spacing=D, boundary=walls)
    new = (lambda: SOLVERS[name](opts)) if name == "wcsph" else (lambda: SOLVERS[name](opts, dt=DT))
    assert _same(_dam(old), _dam(new))


def test_make_fluid_builds_any_solver_from_the_same_options():
    x = lattice((0, 0, 0), (6 * D, 4 * D, 6 * D), D)
    s, fluid = wa.make_fluid(x, D, boundary=_walls(), cohesion=1.0, solver=wa.DFSPH, dt=DT, device="cpu")
    assert type(fluid) is wa.DFSPH and fluid.options.cohesion == 1.0 and fluid.dt == DT
    assert fluid.options.max_speed == 3.0 and fluid.tolerance == 1e-3  # make_fluid's, then DFSPH's defaults
    with pytest.raises(ValidationError, match="'tolerance' is not supported by WCSPH"):
        wa.make_fluid(x, D, tolerance=1e-3, device="cpu")


@pytest.mark.parametrize(
    "build, needle",
    [
        (lambda: wa.WCSPH(h=H, tolerance=1e-3), "WCSPH: option 'tolerance' is not supported by WCSPH"),
        (lambda: wa.SPHFluid(wa.SPHOptions(h=H, dt=1e-3)), "WCSPH: option 'dt' is not supported by WCSPH"),
        (lambda: wa.PCISPH(H, D, DT, warm_start=False), "PCISPH: option 'warm_start' is not supported by PCISPH"),
        (lambda: wa.PCISPHFluid(H, D, DT, divergence_tolerance=1e-3), "option 'divergence_tolerance' is not"),
        (lambda: wa.DFSPH(H, D, DT, stiffness=3.0), r"DFSPH: unknown option\(s\) \['stiffness'\]"),
        (lambda: wa.PCISPH(h=H, spacing=D), r"PCISPH: needs option\(s\) \['dt'\]"),
        (lambda: wa.DFSPH(h=H, dt=DT), r"DFSPH: needs option\(s\) \['spacing'\]"),
        (lambda: wa.DFSPH(H, D, DT, h=H), r"option\(s\) \['h'\] given both positionally and by keyword"),
        (lambda: wa.SPHOptions(h=H, max_iterations=0), "max_iterations: must be an integer >= 1"),
        (lambda: wa.SPHOptions(h=H).replace(viscosity=-1.0), "viscosity: must be >= 0"),
        (lambda: wa.SPHOptions(h=H).replace(visc=1.0), r"unknown option\(s\) \['visc'\]"),
    ],
)
def test_an_option_a_solver_does_not_take_is_refused_by_name(build, needle):
    with pytest.raises(ValidationError, match=needle):
        build()


def test_the_solvers_signatures_list_their_options_and_no_refused_one():
    w = inspect.signature(wa.WCSPH).parameters
    assert list(w)[:3] == ["h", "rho0", "max_speed"] and w["max_speed"].default == 3.0 and "dt" not in w
    d = inspect.signature(wa.DFSPH).parameters
    assert list(d)[:3] == ["h", "spacing", "dt"] and d["cohesion"].kind is inspect.Parameter.KEYWORD_ONLY
    assert d["max_iterations"].default == 100 and "warm_start" not in inspect.signature(wa.PCISPH).parameters


def _cohesion_reference(x, m, rho, gamma, rho0, h):
    """Akinci, Akinci & Teschner 2013 eq. 1 with eq. 4's K_ij, in float64."""
    d = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(d, axis=2)
    q = (h - r) ** 3 * r**3
    c = np.where(2 * r <= h, 2 * q - h**6 / 64, q) * 32 / (np.pi * h**9)
    c = np.where((r > 0) & (r < h), c, 0.0)
    k = 2 * rho0 / (rho[:, None] + rho[None, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(r > 0, gamma * m * m * k * c / r, 0.0)
    return -(w[:, :, None] * d).sum(1)


def test_dfsph_cohesion_is_wcsphs_cohesion_force_on_a_static_drop():
    """From rest, with no other force, viscosity or boundary and the pressure solves held
    to zero passes (their tolerances wide open), one DFSPH step moves every particle by
    exactly the cohesion impulse dt F_i / m_i of WCSPH's cohesion force (Akinci 2013)."""
    gamma = 3.0
    x = lattice((0, 0, 0), (5 * D, 5 * D, 5 * D), D)
    m = calibrated_mass(D, H, 1000.0)

    def system(solver):
        s = ParticleSystem(x, mass=m, radius=0.5 * D, device="cpu")
        return s, s.set_solver(solver)

    opts = wa.SPHOptions(h=H, spacing=D, cohesion=gamma, viscosity=0.0, alpha=0.0)
    sw, wc = system(wa.WCSPH(opts))
    wc.update_density(sw.model, sw.state)
    sw.state.f.zero_()
    wc.non_pressure_forces(sw.model, sw.state)
    f = sw.state.f.numpy().astype(np.float64)
    ref = _cohesion_reference(x, m, wc.rho.numpy().astype(np.float64), gamma, 1000.0, H)
    np.testing.assert_allclose(f, ref, rtol=1e-4, atol=1e-5 * np.abs(ref).max())
    assert np.abs(f.sum(0)).max() < 1e-5 * np.abs(f).sum()  # pairwise opposite: no net force
    c = x.mean(0)
    corner = np.argmax(np.linalg.norm(x - c, axis=1))
    assert f[corner] @ (x[corner] - c) < 0  # the corner is pulled in

    wide = dict(tolerance=1e9, divergence_tolerance=1e9, min_iterations=0, warm_start=False)
    sd, df = system(wa.DFSPH(opts, dt=DT, **wide))
    sd.step(DT)
    assert df.iterations == 0 and df.divergence_iterations == 0
    v = sd.velocities().astype(np.float64)
    np.testing.assert_allclose(v, DT * f / m, rtol=1e-5, atol=1e-6 * np.abs(DT * f / m).max())
    assert np.abs(v).max() > 1e-4  # a real impulse (m/s)
    without = system(wa.DFSPH(opts.replace(cohesion=0.0), dt=DT, **wide))[0]
    without.step(DT)
    assert np.abs(without.velocities()).max() == 0.0


def _private_access_outside_self(tree) -> list[str]:
    """``X._name`` where X is not ``self`` (dunders excepted), as ``line: source``."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if not (isinstance(node.value, ast.Name) and node.value.id == "self"):
                out.append(f"{node.lineno}: {ast.unparse(node)}")
    return out


def test_xsph_and_rigid_boundary_use_only_the_fluids_public_surface():
    xsph = ast.parse(inspect.getsource(XSPH))
    assert _private_access_outside_self(xsph) == []
    rigid = ast.parse(Path(sph_rigid.__file__).read_text())
    assert _private_access_outside_self(rigid) == []
    # the fluid's old boundary arrays are not used there: the bodies write fluid.boundary's
    # x and v and call its refresh() (grid and volumes); no grid is rebuilt by hand
    names = {n.attr for n in ast.walk(rigid) if isinstance(n, ast.Attribute)}
    assert {"bgrid", "xb", "vb", "build"}.isdisjoint(names) and {"boundary", "refresh"} <= names


def test_the_verlet_list_and_boundary_are_named_state_fields_and_one_boundary_object():
    walls = _walls()
    x = lattice((0, 0, 0), (6 * D, 4 * D, 6 * D), D)
    s, fluid = wa.make_fluid(x, D, boundary=walls, solver=wa.PCISPH, dt=DT, device="cpu")
    s.step(DT)
    assert set(fluid.fields) <= set(s.state.fields)
    nl = fluid.neighbors(s.state)
    assert nl.nbr is getattr(s.state, fluid.fields.nbr)
    xr = nl.x_ref.numpy().astype(np.float64)  # where the list was built: its rows are every other
    r = np.linalg.norm(xr[:, None] - xr[None], axis=2)  # particle within h + skin (a brute force)
    np.testing.assert_array_equal(nl.count.numpy(), (r < fluid.h + fluid.skin).sum(1) - 1)
    b = fluid.boundary
    assert isinstance(b, wa.SPHBoundary) and b.count == len(walls) and fluid.xb is b.x
    psi = b.psi.numpy().astype(np.float64)
    # an interior wall particle's volume: rho0 / sum_k W over its own square lattice (d / 2)
    o = np.arange(-4, 5) * (D / 2)
    X, Z = np.meshgrid(o, o, indexing="ij")
    flat = 1000.0 / KS.w("cubic", np.hypot(X, Z), H).sum()
    centre = np.argmin(np.linalg.norm(walls - [3 * D, walls[:, 1].min(), 3 * D], axis=1))  # mid-floor
    assert np.isclose(psi[centre], flat, rtol=1e-4)
    b.move(walls + np.array([0.0, 1e-3, 0.0]))
    assert fluid.moving_boundary and np.allclose(b.psi.numpy(), psi, rtol=1e-5)  # a rigid shift keeps psi
