"""SPH: kernel normalisation, rest density, neighbour search, conservation, walls, bad input."""

import math
import warnings

import numpy as np
import pytest
import warp as wp

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.kernels.sim.sph import common as K
from warpanim.sim.sph.fluid import SPHFluid, calibrated_mass, lattice, make_fluid
from warpanim.sim.sph.neighbors import neighbor_lists

H = 0.1


def _samples(r):
    rw = wp.array(r, dtype=float, device="cpu")
    out = [wp.zeros(len(r), dtype=float, device="cpu") for _ in range(3)]
    wp.launch(K.kernel_samples, len(r), inputs=[rw, H], outputs=out, device="cpu")
    return [o.numpy().astype(np.float64) for o in out]


def test_each_kernel_integrates_to_one_over_its_support():
    r = (np.arange(20000) + 0.5) / 20000 * H
    dr = H / 20000
    w, g, lap = _samples(r)
    shell = 4 * np.pi * r**2 * dr
    assert (w * shell).sum() == pytest.approx(1.0, abs=2e-4)  # poly6
    # the spiky kernel W = 15/(pi h^6) (h - r)^3 has this gradient: integrate W = -int_r^h dW
    spiky = np.cumsum(g[::-1])[::-1] * -dr
    assert (spiky * shell).sum() == pytest.approx(1.0, abs=2e-3)
    ref = 45 / (np.pi * H**6) * (H - r) ** 2
    np.testing.assert_allclose(-g, ref, rtol=1e-5, atol=1e-6 * ref.max())  # float32 near r = h
    # viscosity kernel W = 15/(2 pi h^3)(-r^3/2h^3 + r^2/h^2 + h/2r - 1); its Laplacian is 45/(pi h^6)(h - r)
    wv = 15 / (2 * np.pi * H**3) * (-(r**3) / (2 * H**3) + r**2 / H**2 + H / (2 * r) - 1)
    assert (wv * shell).sum() == pytest.approx(1.0, abs=2e-3)
    ref = 45 / (np.pi * H**6) * (H - r)
    np.testing.assert_allclose(lap, ref, rtol=1e-5, atol=1e-6 * ref.max())


def test_pressure_gradients_are_antisymmetric():
    rng = np.random.default_rng(0)
    d = rng.normal(0, 0.04, (200, 3))

    @wp.kernel
    def grads(d: wp.array(dtype=wp.vec3), h: float, a: wp.array(dtype=wp.vec3), b: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        r = wp.length(d[i])
        a[i] = K.spiky_grad(d[i], r, h)
        b[i] = K.spiky_grad(-d[i], r, h)

    a = wp.zeros(200, dtype=wp.vec3, device="cpu")
    b = wp.zeros(200, dtype=wp.vec3, device="cpu")
    wp.launch(grads, 200, inputs=[wp.array(d, dtype=wp.vec3, device="cpu"), H], outputs=[a, b], device="cpu")
    np.testing.assert_allclose(a.numpy(), -b.numpy(), atol=1e-6)


def test_resting_interior_lattice_has_the_rest_density():
    d = 0.05
    x = lattice((0, 0, 0), (0.6, 0.6, 0.6), d)
    s, fluid = make_fluid(x, d, device="cpu")
    fluid.update_density(s.model, s.state)
    interior = np.all(np.abs(x - 0.3) < 0.3 - fluid.h, axis=1)
    rho = fluid.rho.numpy()[interior]
    assert interior.sum() > 20 and np.abs(rho / 1000.0 - 1).max() < 0.01


@pytest.mark.parametrize("method", ["hashgrid", "spatialhash"])
def test_neighbour_sets_from_both_hash_structures_equal_brute_force(method):
    x = np.random.default_rng(1).uniform(-1, 1, (1500, 3)) * [1, 0.5, 2]
    h = 0.15
    st, nb = neighbor_lists(x, h, method, device="cpu")
    rs, rn = neighbor_lists(x, h, "brute", device="cpu")
    for i in range(len(x)):
        assert set(nb[st[i] : st[i + 1]].tolist()) == set(rn[rs[i] : rs[i + 1]].tolist())


def test_momentum_is_conserved_without_gravity_or_walls():
    d = 0.05
    x = lattice((0, 0, 0), (0.4, 0.4, 0.4), d) + np.random.default_rng(2).normal(0, 0.005, (512, 3))
    s, fluid = make_fluid(x, d, max_speed=2.0, device="cpu")
    v = np.random.default_rng(3).normal(0, 0.5, x.shape)
    s.state.v.assign(v.astype(np.float32))
    m = s.model.mass_host[0]
    p0 = m * v.sum(0)
    dt = fluid.max_step()
    for _ in range(100):
        s.step(dt)
    p1 = m * s.velocities().astype(np.float64).sum(0)
    assert np.abs(p1 - p0).max() < 1e-4 * m * np.abs(v).sum()
    assert not np.allclose(s.velocities(), v, atol=0.05)  # the fluid did push


def test_a_periodic_lattice_is_at_rest_density_everywhere():
    # no free surface in a periodic box: every particle has a full neighbourhood
    d = 0.05
    x = lattice((0, 0, 0), (0.4, 0.4, 0.4), d)
    s, fluid = make_fluid(x, d, periodic=((0, 0, 0), (0.4, 0.4, 0.4)), device="cpu")
    fluid.update_density(s.model, s.state)
    rho = fluid.rho.numpy()
    assert np.abs(rho / 1000.0 - 1.0).max() < 1e-4
    # the same lattice without the periodic box reads low at its faces
    s2, fluid2 = make_fluid(x, d, device="cpu")
    fluid2.update_density(s2.model, s2.state)
    assert fluid2.rho.numpy().min() < 0.7 * 1000.0


def test_momentum_is_conserved_in_a_closed_periodic_box_without_gravity():
    d = 0.05
    lo, hi = (0, 0, 0), (0.4, 0.4, 0.4)
    rng = np.random.default_rng(4)
    x = lattice(lo, hi, d) + rng.normal(0, 0.004, (512, 3))
    s, fluid = make_fluid(x, d, max_speed=2.0, periodic=(lo, hi), device="cpu")
    # random motion (which the viscosity damps within 0.1 s) on a uniform drift (which it
    # cannot): the drift carries the particles within 0.11 m of the +x face across it
    v = rng.normal(0, 0.5, x.shape) + np.array([0.6, 0.0, 0.0])
    s.state.v.assign(v.astype(np.float32))
    m = s.model.mass_host[0]
    p0 = m * v.sum(0)
    dt = fluid.max_step()
    wrapped = 0
    for _ in range(20):
        s.advance(10 * dt, 10)
        p = s.positions()
        assert p.min() >= 0.0 and p.max() < 0.4  # always inside the box
    disp = np.abs(s.positions() - x)
    wrapped = int((disp > 0.2).any(1).sum())  # particles that crossed a face and came back in
    p1 = m * s.velocities().astype(np.float64).sum(0)
    assert wrapped > 64  # more than one whole layer (measured: cubic 140, Müller 143, Wendland 134)
    assert np.abs(p1 - p0).max() < 1e-4 * m * np.abs(v).sum()
    assert not np.allclose(s.velocities(), v, atol=0.05)  # the fluid did push
    rho = fluid.rho.numpy()
    assert np.abs(rho / 1000.0 - 1.0).max() < 0.05  # still a full-density fluid: no gaps at the faces


def test_xsph_smooths_velocity_noise_and_keeps_momentum():
    from warpanim.sim.sph.fluid import XSPH

    d = 0.05
    lo, hi = (0, 0, 0), (0.4, 0.4, 0.4)
    rng = np.random.default_rng(7)
    x = lattice(lo, hi, d)
    v = rng.normal(0, 0.3, x.shape) + np.array([0.2, 0.0, 0.0])  # noise on a uniform drift
    spread = {}
    for eps in (0.0, 0.5):
        s, fluid = make_fluid(x, d, max_speed=1.0, alpha=0.0, viscosity=0.0, periodic=(lo, hi), device="cpu")
        s.add_constraint(XSPH(fluid, eps))
        s.state.v.assign(v.astype(np.float32))
        for _ in range(20):
            s.step(fluid.max_step())
        u = s.velocities().astype(np.float64)
        spread[eps] = np.std(u - u.mean(0))
        m = s.model.mass_host[0]
        np.testing.assert_allclose(m * u.sum(0), m * v.sum(0), atol=1e-4 * m * np.abs(v).sum())
    assert spread[0.5] < 0.15 * spread[0.0]  # neighbours move more alike (measured 0.074x)
    with pytest.raises(ValidationError, match="eps must be in"):
        XSPH(fluid, 2.0)


def test_periodic_neighbours_match_a_minimum_image_brute_force():
    d = 0.05
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 0.4, (300, 3))
    s, fluid = make_fluid(x, d, periodic=((0, 0, 0), (0.4, 0.4, 0.4)), device="cpu")
    fluid.update_density(s.model, s.state)
    nbr, cnt = fluid.nbr.numpy(), fluid.nbr_count.numpy()
    r = fluid.h + fluid.skin
    dx = x[:, None, :] - x[None, :, :]
    dx -= 0.4 * np.round(dx / 0.4)
    close = (np.linalg.norm(dx, axis=2) < r) & ~np.eye(len(x), dtype=bool)
    for i in range(len(x)):
        assert set(nbr[i, : cnt[i]].tolist()) == set(np.flatnonzero(close[i]).tolist()), i


def test_surface_tension_pulls_a_floating_cube_of_fluid_into_a_ball():
    # zero gravity: cohesion (Akinci 2013) rounds the cube; without it nothing moves
    # (pressure is clamped at 0, so the free surface feels no tension)
    d = 0.025
    x = lattice((0, 0, 0), (0.2, 0.2, 0.2), d)

    def roundness(p):  # max / rms distance from the centroid: lattice cube 1.53, ball ~1.29
        r = np.linalg.norm(p - p.mean(0), axis=1)
        return r.max() / np.sqrt((r**2).mean())

    assert roundness(x) > 1.5
    # measured 1.528 and 1.249 (a uniform ball: 1 / sqrt(3/5) = 1.291)
    for gamma, lo, hi in ((0.0, 1.52, 1.54), (0.5, 1.20, 1.30)):
        s, fluid = make_fluid(x, d, max_speed=1.0, cohesion=gamma, device="cpu")
        dt = fluid.max_step()
        for _ in range(10):
            s.advance(0.05, math.ceil(0.05 / dt))
        p = s.positions().astype(np.float64)
        assert lo < roundness(p) < hi, gamma
        assert np.abs(p.mean(0) - x.mean(0)).max() < 1e-4  # pairwise forces: the centre stays put
        assert np.abs(s.velocities()).max() < 0.5  # rounding, not flying apart


def test_a_periodic_box_smaller_than_the_support_is_refused():
    with pytest.raises(ValidationError, match="cohesion: must be >= 0"):
        SPHFluid(h=0.1, cohesion=-1.0)
    with pytest.raises(ValidationError, match="PeriodicBox: lo"):
        wa.PeriodicBox((0, 0, 0), (1.0, -1.0, 1.0))
    with pytest.raises(ValidationError, match="periodic box size"):
        SPHFluid(h=0.1, periodic=((0, 0, 0), (0.2, 1.0, 1.0)))


def test_walls_keep_the_fluid_in_and_a_resting_block_settles_near_rest_density():
    d = 0.04
    x = lattice((0, 0, 0), (0.32, 0.32, 0.32), d)
    s, fluid = make_fluid(x, d, max_speed=2.5, device="cpu")
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Box((0, 0, 0), (0.32, 1.0, 0.32), friction=0.0))
    n = math.ceil((1 / 60) / fluid.max_step())
    for _ in range(30):
        s.advance(1 / 60, n)
        p = s.positions()
        assert p.min() >= 0.02 - 1e-5 and p[:, [0, 2]].max() <= 0.32 - 0.02 + 1e-5
    rho = fluid.rho.numpy()
    assert rho.max() < 1000 * 1.03  # weakly compressible: within a few percent
    assert np.abs(s.velocities()).max() < 1.0  # settling, not exploding


def test_bad_sph_input_is_refused_or_warned():
    with pytest.raises(ValidationError, match="h: must be > 0"):
        SPHFluid(h=0.0)
    with pytest.warns(UserWarning, match="neighbours per particle"):
        SPHFluid(h=0.05, spacing=0.05)  # h = d: too few neighbours
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        SPHFluid(h=0.1, spacing=0.05)
    x = lattice((0, 0, 0), (0.2, 0.2, 0.2), 0.05)
    x[3, 1] = np.nan
    with pytest.raises(ValidationError, match=r"positions\[3\]: not finite"):
        make_fluid(x, 0.05, device="cpu")
    with pytest.raises(ValidationError, match="no particles"):
        make_fluid(np.zeros((0, 3)), 0.05, device="cpu")
    assert calibrated_mass(0.05, 0.1, 1000.0) > 0


def test_akinci_boundary_particles_give_rest_density_next_to_walls():
    # (was: a gamma calibrated below 1 for walls at d/2, which then needed a contact guard;
    # now Akinci's psi_b = rho0 / sum W with the walls at boundary_gap, where the fluid rests)
    from warpanim.sim.sph.fluid import fluid_box_boundary

    d, W = 0.04, 0.32
    x = lattice((0, 0, 0), (W, 0.4, W), d)
    s, fluid = make_fluid(x, d, boundary=fluid_box_boundary((0, 0, 0), (W, 1.0, W), d)[0], device="cpu")
    fluid.update_density(s.model, s.state)
    r = fluid.rho.numpy()
    y = x[:, 1]
    floor = (y < 0.03) & (np.abs(x[:, 0] - W / 2) < 0.1) & (np.abs(x[:, 2] - W / 2) < 0.1)
    wall = (x[:, 0] < 0.03) & (y > 0.1) & (y < 0.3) & (np.abs(x[:, 2] - W / 2) < 0.1)
    assert abs(np.median(r[floor]) / 1000 - 1) < 0.01 and abs(np.median(r[wall]) / 1000 - 1) < 0.01
    assert fluid.gamma == 1.0  # uncalibrated Akinci volumes


def test_boundary_particles_and_the_contact_guard_keep_the_fluid_out_of_an_obstacle_mesh():
    import trimesh

    from warpanim.sim.sph.fluid import box_boundary, mesh_boundary

    d = 0.04
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.12)
    c = np.array([0.3, 0.12, 0.16])
    wall = box_boundary((0, 0, 0), (0.6, 1.0, 0.32), d / 2)
    obstacle = mesh_boundary(ball.vertices + c, ball.faces, d / 2)
    x = lattice((0, 0.3, 0), (0.6, 0.5, 0.32), d)  # a slab falling onto the ball
    s, fluid = make_fluid(
        x, d, max_speed=3.0, boundary=np.vstack([wall, obstacle]), boundary_spacing=d / 2, device="cpu"
    )
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Box((0, 0, 0), (0.6, 2.0, 0.32), friction=0.0))
    # splash particles are too sparse to build pressure: the mesh contact guards them
    s.add_constraint(wa.MeshCollider(ball.vertices + c, ball.faces, thickness=0.0, friction=0.0))
    n = math.ceil((1 / 60) / fluid.max_step())
    # the obstacle's boundary particles cover the ball at about their spacing
    from scipy.spatial import cKDTree

    assert np.abs(np.linalg.norm(obstacle - c, axis=1) - 0.12).max() < 0.12 * 0.005
    assert 0.8 * ball.area / (d / 2) ** 2 < len(obstacle) < 1.2 * ball.area / (d / 2) ** 2
    assert cKDTree(obstacle).query(ball.vertices + c)[0].max() < 0.65 * d
    for _ in range(30):
        s.advance(1 / 60, n)
        r = np.linalg.norm(s.positions() - c, axis=1)
        assert r.min() > 0.12 * 0.995  # outside the ball (its icosphere faces lie up to 0.5% inside)
    rho = fluid.rho.numpy()
    assert np.median(rho) < 1030  # the fluid around the obstacle is not crushed
    p = s.positions()
    assert p.min() >= 0.0 and p[:, 0].max() <= 0.6 and p[:, 2].max() <= 0.32
    # the boundary particles are in the density sum: the fluid next to the ball reads rest
    # density with them and ~15% low at the same positions without them. Akinci volumes at full
    # strength hold the fluid about 1.1 d off the boundary layer, so "next to" is within 1.5 d
    # (93 particles there, median 1000.3).
    near = np.linalg.norm(p - c, axis=1) < 0.12 + 1.5 * d
    assert near.sum() > 50 and abs(np.median(rho[near]) / 1000 - 1) < 0.02
    s2, without = make_fluid(p, d, boundary=wall, boundary_spacing=d / 2, device="cpu")
    without.update_density(s2.model, s2.state)
    assert np.median(rho[near] - without.rho.numpy()[near]) > 0.08 * 1000


# The resting columns of PCISPH and DFSPH (which stood on boundary particles plus a Box guard)
# moved to tests/sim/sph/test_sph_boundary.py, where they stand on boundary particles alone.


def _pcisph_c_float64(spacing, h, rho0):
    """``C = delta dt^2`` (Solenthaler & Pajarola 2009, eq. 8) summed over a full lattice
    neighbourhood in float64, written from the kernels' definitions: m from the poly6
    density sum, grad poly6 for the density, grad spiky for the pressure."""
    r = math.ceil(h / spacing)
    poly6 = lambda q: 315 / (64 * math.pi * h**9) * (h * h - q * q) ** 3  # noqa: E731
    offs = [np.array([i, j, k]) * spacing for i in range(-r, r + 1) for j in range(-r, r + 1) for k in range(-r, r + 1)]
    m = rho0 / sum(poly6(np.linalg.norm(o)) for o in offs if np.linalg.norm(o) < h)
    sum_rho, sum_p, dots = np.zeros(3), np.zeros(3), 0.0
    for o in offs:
        q = np.linalg.norm(o)
        if 0 < q < h:
            g_rho = -945 / (32 * math.pi * h**9) * (h * h - q * q) ** 2 * o
            g_p = -45 / (math.pi * h**6) * (h - q) ** 2 * o / q
            sum_rho, sum_p, dots = sum_rho + g_rho, sum_p + g_p, dots + g_rho @ g_p
    beta_over_dt2 = 2 * (m / rho0) ** 2
    return -1 / (beta_over_dt2 * (-(sum_rho @ sum_p) - dots))


def test_pcisph_delta_equals_its_closed_form_and_scales_with_one_over_dt_squared():
    from warpanim.sim.sph.pcisph import PCISPHFluid, pcisph_delta

    for spacing, h in ((0.04, 0.08), (0.04, 0.1), (0.02, 0.05)):
        C = _pcisph_c_float64(spacing, h, 1000.0)
        for dt in (1e-3, 2e-3, 5e-4):
            assert pcisph_delta(spacing, h, 1000.0, dt, "muller") == pytest.approx(C / dt**2, rel=1e-9)
    # the solver uses it for its own step (the closed form above is Müller's poly6 / spiky pair)
    delta = PCISPHFluid(0.08, 0.04, 2e-3, kernel="muller").delta
    assert delta == pytest.approx(_pcisph_c_float64(0.04, 0.08, 1000.0) / 4e-6, rel=1e-9)
    # for a fine lattice (h >> d) the sums become integrals: C -> h^5 / (2 d^3 K), with
    # K = 945 * 45 * int_0^1 x^3 (1 - x^2)^2 (1 - x)^2 dx / (8 pi) and the integral 19/2520;
    # at h = 2d the lattice is 26% above it (measured), and it converges as h/d grows
    K = 945 * 45 * (19 / 2520) / (8 * math.pi)
    ratios = []
    for k in (2, 4, 8):
        d = 0.01
        ratios.append(pcisph_delta(d, k * d, 1000.0, 1.0, "muller") * 2 * d**3 * K / (k * d) ** 5)
    # at h = 2d: the float64 lattice sum of _pcisph_c_float64 over the continuum limit (1.2636)
    assert ratios[0] == pytest.approx(_pcisph_c_float64(0.01, 0.02, 1000.0) * 2 * 0.01**3 * K / 0.02**5, rel=1e-9)
    assert ratios[0] == pytest.approx(1.2636, abs=1e-3)
    assert ratios[0] > ratios[1] > ratios[2] > 1 and ratios[2] < 1.002


def test_nozzle_emits_whole_layers_on_schedule_and_removal_frees_their_slots():
    from warpanim.sim.particles.nozzle import Nozzle, remove_outside

    s = wa.ParticleSystem.empty(200, device="cpu")
    nz = Nozzle(s, (0, 1, 0), (0, -1, 0), radius=0.05, speed=2.0, spacing=0.02)
    k = len(nz.layer)
    assert nz.emit(0.1) == int(0.1 / 0.01) + 1  # a layer every d / speed = 10 ms
    x = s.positions()[s.alive_mask()]
    d = np.linalg.norm(x[:, None] - x[None], axis=-1) + np.eye(len(x))
    assert d.min() >= 0.02 - 1e-6  # never closer than the spacing
    assert remove_outside(s, (-1, 0.99, -1), (1, 2, 1)) > 0
    before = s.alive_mask().sum()
    nz.emit(0.2)
    assert s.alive_mask().sum() > before and s.alive_mask().sum() % k == 0
