"""Bad input is refused when a system is built or stepped, naming the array and index."""

import numpy as np
import pytest

import warpanim as wa
from warpanim.errors import SimulationError, ValidationError


def _x(n=4):
    return np.zeros((n, 3))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(mass=[1.0, 0.0, 1.0, 1.0]), r"mass\[1\]: not positive"),
        (dict(mass=[1.0, 1.0, -2.0, 1.0]), r"mass\[2\]: not positive"),
        (dict(mass=[1.0, 1.0]), r"mass: shape \(2,\) cannot broadcast"),
        (dict(radius=[0.1, 0.1, -0.1, 0.1]), r"radius\[2\]: negative"),
        (dict(velocities=np.zeros((3, 3))), r"velocities: expected shape \(4, 3\), got \(3, 3\)"),
        (dict(velocities=[[0, 0, 0]] * 3 + [[0, np.inf, 0]]), r"velocities\[3\]: not finite"),
        (dict(velocities=[[0, 0, 0]] * 2 + [[1e39, 0, 0]] * 2), r"velocities\[2\]: .* overflows float32"),
        (dict(pinned=[True, False]), r"pinned: expected shape \(4,\)"),
        (dict(integrator="rk9"), r"integrator: unknown 'rk9'"),
    ],
)
def test_bad_particle_arrays_are_refused_naming_array_and_index(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        wa.ParticleSystem(_x(), device="cpu", **kwargs)


def test_nan_position_is_refused_with_its_index():
    x = _x(5)
    x[3, 1] = np.nan
    with pytest.raises(ValidationError, match=r"positions\[3\]: not finite"):
        wa.ParticleSystem(x, device="cpu")


def test_positions_must_be_n_by_3():
    with pytest.raises(ValidationError, match=r"positions: expected shape \(N, 3\), got \(4, 2\)"):
        wa.ParticleSystem(np.zeros((4, 2)), device="cpu")


@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan")])
def test_nonpositive_or_nan_dt_is_refused(dt):
    s = wa.ParticleSystem(_x(), device="cpu")
    with pytest.raises(ValidationError, match="dt"):
        s.step(dt)
    with pytest.raises(ValidationError, match="dt"):
        s.advance(dt, substeps=2)
    assert s.step_count == 0  # nothing ran


def test_spring_pairs_out_of_range_or_degenerate_are_refused():
    s = wa.ParticleSystem(_x(), device="cpu")
    with pytest.raises(ValidationError, match=r"pairs\[1\]: index \[2, 4\] out of range \[0, 4\)"):
        s.add_force(wa.SpringDampers([[0, 1], [2, 4]], ks=1.0))
    with pytest.raises(ValidationError, match=r"pairs\[0\]: both ends are particle 3"):
        s.add_force(wa.SpringDampers([[3, 3]], ks=1.0))
    with pytest.raises(ValidationError, match=r"ks\[1\]: negative"):
        s.add_force(wa.SpringDampers([[0, 1], [1, 2]], ks=[1.0, -1.0]))
    assert s.forces == []


def test_bad_contact_and_emitter_parameters_are_refused():
    with pytest.raises(ValidationError, match="restitution"):
        wa.Ground(restitution=1.5)
    with pytest.raises(ValidationError, match="normal: zero vector"):
        wa.Plane(normal=(0, 0, 0))
    with pytest.raises(ValidationError, match="lo"):
        wa.Box((0, 0, 0), (1, -1, 1))
    with pytest.raises(ValidationError, match="rate"):
        wa.Emitter(rate=0.0)
    s = wa.ParticleSystem.empty(10, device="cpu")
    with pytest.raises(ValidationError, match=r"slots: \(5, 10\) outside the system's 10 slots"):
        s.add_emitter(wa.Emitter(slots=(5, 10)))


def test_blow_up_stops_with_an_error_naming_the_step_and_particle():
    # particle 2 overflows float32 on its 4th step: x = k * 1e38 > 3.4e38 at k = 4
    v = np.zeros((5, 3))
    v[2, 0] = 1e38
    s = wa.ParticleSystem(_x(5), v, device="cpu")
    s.add_force(wa.Gravity())
    with pytest.raises(SimulationError, match=r"non-finite at step 3: particle 2") as info:
        s.advance(10.0, substeps=10)
    assert info.value.step == 3 and info.value.index == 2


def test_coincident_bodies_without_softening_report_the_first_bad_particle():
    x = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0]], dtype=float)
    s = wa.ParticleSystem(x, device="cpu")
    s.add_force(wa.NBodyGravity(G=1.0, softening=0.0))
    with pytest.raises(SimulationError) as info:
        s.step(0.01)
    assert info.value.step == 0 and info.value.index == 1
