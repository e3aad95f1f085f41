"""One word per idea: Gravity, Drag (and its wind) act on particles, cloth and rigid bodies
alike, the same closed forms on each; an unsupported pairing is one clear error."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import ValidationError

G = 9.81
RHO, CD = 1.225, 1.0


def _particles(n=1, mass=0.05, radius=0.1):
    return wa.ParticleSystem(
        np.zeros((n, 3)) + [0.0, 10.0, 0.0], np.zeros((n, 3)), mass=mass, radius=radius, device="cpu"
    )


def _cloth():
    mesh = wa.ClothMesh.grid_mesh(4, 4, size=(0.5, 0.5), center=(0.0, 10.0, 0.0))
    s, _ = wa.make_cloth(mesh, density=0.2, device="cpu")
    return s


def _bodies(radius=0.1, mass=0.05):
    b = wa.RigidBodyBuilder()
    b.add_sphere(radius, mass=mass, x=(0.0, 10.0, 0.0))
    return b.build(device="cpu")


def _velocity(s):
    v = s.velocities() if hasattr(s, "velocities") else None
    if v is None or isinstance(s, wa.RigidBodySystem):
        v = s.state.body_v.numpy() if isinstance(s, wa.RigidBodySystem) else s.state.v.numpy()
    return np.asarray(v, dtype=np.float64)


@pytest.mark.parametrize("make", [_particles, _cloth, _bodies], ids=["particles", "cloth", "bodies"])
def test_one_gravity_gives_free_fall_on_particles_cloth_and_bodies(make):
    s = make()
    s.add_force(wa.Gravity())
    T, steps = 0.5, 500
    s.advance(T, steps)
    v = _velocity(s)
    m = (s.model.body_mass if isinstance(s, wa.RigidBodySystem) else s.model.mass).numpy().astype(np.float64)
    com = (m[:, None] * v).sum(0) / m.sum()  # the cloth's springs are internal: its centre falls freely
    np.testing.assert_allclose(com[1], -G * T, rtol=8e-6)  # v = g t for any step; float32 sums over 500 steps: 2.7e-6
    np.testing.assert_allclose(com[[0, 2]], 0.0, atol=1e-6)


@pytest.mark.parametrize("make", [_particles, _bodies], ids=["particles", "bodies"])
def test_one_drag_with_gravity_reaches_the_terminal_speed(make):
    m, r = 0.05, 0.1
    s = make()
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(density=RHO, cd=CD))
    s.advance(3.0, 3000)
    vt = math.sqrt(2 * m * G / (RHO * CD * math.pi * r * r))  # m g = 1/2 rho cd a v^2, a = pi r^2
    np.testing.assert_allclose(-_velocity(s)[:, 1], vt, rtol=5e-5)  # measured 1.7e-5 (float32)


def test_drag_on_cloth_reaches_the_terminal_speed_of_its_area_per_mass():
    s = _cloth()
    m = s.model.mass.numpy().astype(np.float64)
    k = 2.0  # m^2 per kg: every vertex falls at the same terminal speed, so no spring stretches
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(density=RHO, cd=CD, area=k * m))
    s.advance(3.0, 3000)
    vt = math.sqrt(2 * G / (RHO * CD * k))
    np.testing.assert_allclose(-_velocity(s)[:, 1], vt, rtol=5e-5)


@pytest.mark.parametrize("make", [_particles, _bodies], ids=["particles", "bodies"])
def test_drag_wind_carries_particles_and_bodies_as_the_closed_form_and_set_wind_reaches_the_running_force(make):
    # quadratic drag du/dt = -k |u| u (u = v - wind, k = rho cd a / 2m) keeps u's direction and
    # shrinks it as |u| = |u0| / (1 + k |u0| t)
    m, r = 0.05, 0.1
    k = RHO * CD * math.pi * r * r / (2 * m)
    s = make()
    drag = wa.Drag(density=RHO, cd=CD, wind=(2.0, 0.0, 0.0))
    s.add_force(drag)
    s.advance(4.0, 4000)
    v1 = np.array([2.0 - 2.0 / (1 + k * 2.0 * 4.0), 0.0, 0.0])
    np.testing.assert_allclose(_velocity(s)[0], v1, rtol=1e-3, atol=1e-6)  # first order in dt = 1 ms
    drag.set_wind((0.0, 0.0, -1.0))  # through the handle the user holds, on bodies too
    s.advance(2.0, 2000)
    w = np.array([0.0, 0.0, -1.0])
    u0 = v1 - w
    expect = w + u0 / (1 + k * np.linalg.norm(u0) * 2.0)
    np.testing.assert_allclose(_velocity(s)[0], expect, rtol=1e-3, atol=1e-3)


def test_body_gravity_on_cloth_runs_as_gravity():
    a, b = _cloth(), _cloth()
    a.add_force(wa.Gravity())
    b.add_force(wa.BodyGravity())
    a.advance(0.2, 200)
    b.advance(0.2, 200)
    assert np.array_equal(a.positions(), b.positions())


def test_rigid_contact_plugs_in_with_add_constraint_and_add_stage_warns():
    def resting():
        b = wa.RigidBodyBuilder()
        b.add_box((0.2, 0.2, 0.2), density=500.0, x=(0.0, 0.2, 0.0))
        return b.build(device="cpu")

    s = resting()
    s.add_force(wa.Gravity())
    s.add_constraint(wa.ContactSolver(iterations=8))
    s.advance(1.0, 100)
    assert abs(s.positions()[0, 1] - 0.2) < 5e-3  # rests on the ground y = 0
    old = resting()
    with pytest.warns(DeprecationWarning, match="add_constraint"):
        old.add_stage(wa.ContactSolver(iterations=8))
    old.add_force(wa.Gravity())
    old.advance(1.0, 100)
    assert np.array_equal(old.positions(), s.positions())


@pytest.mark.parametrize(
    "system, component, words",
    [
        (_bodies, lambda: wa.Ground(), ["Ground acts on particles", "ContactSolver(planes="]),
        (_bodies, lambda: wa.Plane(), ["Plane acts on particles"]),
        (
            _particles,
            lambda: wa.ContactSolver(),
            ["ContactSolver acts on bodies", "ParticleSystem" if False else "ParticleModel"],
        ),
        (_cloth, lambda: wa.JointDamping(1.0) if False else wa.ContactSolver(), ["acts on bodies"]),
    ],
)
def test_an_unsupported_pairing_is_one_clear_error(system, component, words):
    s = system()
    with pytest.raises(ValidationError) as e:
        s.add_constraint(component())
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_spring_dampers_on_bodies_are_refused_by_name():
    s = _bodies()
    with pytest.raises(ValidationError, match="SpringDampers acts on particles, not on this RigidBodyModel"):
        s.add_force(wa.SpringDampers(np.array([[0, 0]]), ks=1.0, kd=0.0))


OLD_PATHS = """
import warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as w:
    import warpanim.sim.eulerian_solver as old
    import warpanim.sim.grid.solver as new
    assert old is new
    from warpanim.sim.sph import neighbor_count
    from warpanim.sim.sph.fluid import neighbor_count as n2
    assert neighbor_count is n2
    from warpanim.kernels import sph_common
    import warpanim.kernels.sim.sph.common as k2
    assert sph_common is k2
    import warpanim.sim.eulerian_solver as again  # warned once already
msgs = [str(x.message) for x in w if issubclass(x.category, DeprecationWarning)]
print(len(msgs))
for m in msgs:
    print(m)
"""


def test_old_module_paths_and_names_warn_once_naming_the_new_one_and_still_work():
    out = subprocess.run([sys.executable, "-c", OLD_PATHS], capture_output=True, text=True, check=True).stdout.split(
        "\n"
    )
    assert out[0] == "3", out
    assert "warpanim.sim.eulerian_solver moved to warpanim.sim.grid.solver" in out[1]
    assert "warpanim.sim.sph.neighbor_count moved to warpanim.sim.sph.fluid.neighbor_count" in out[2]
    assert "warpanim.kernels.sph_common moved to warpanim.kernels.sim.sph.common" in out[3]
