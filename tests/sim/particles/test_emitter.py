"""Emitters: rate, cone, disk, lifetime, and recycling at a fixed capacity."""

import math

import numpy as np
import pytest

import warpanim as wa


def test_emitter_spawns_floor_rate_times_time_particles():
    s = wa.ParticleSystem.empty(1000, device="cpu")
    s.add_emitter(wa.Emitter(rate=333.0, lifetime=100.0))
    for frame in range(1, 25):
        s.advance(1 / 24, substeps=4)
        assert s.alive_mask().sum() == math.floor(333.0 * frame / 24 + 1e-9)


def test_fountain_runs_forever_at_fixed_capacity_with_rate_times_lifetime_alive():
    rate, life = 400.0, 0.5
    s = wa.ParticleSystem.empty(220, device="cpu")
    s.add_emitter(wa.Emitter(rate=rate, lifetime=life, speed=2.0, spread=0.3))
    s.add_force(wa.Gravity())
    counts = []
    for _ in range(200):  # 20 lifetimes
        s.advance(0.05, substeps=5)
        counts.append(int(s.alive_mask().sum()))
    assert max(counts) <= 220
    assert np.all(np.abs(np.array(counts[20:]) - rate * life) <= 1)  # steady state
    ages = s.state.age.numpy()[s.alive_mask()]
    assert ages.max() <= life + 1e-6  # every live particle was recently (re)born


def test_capacity_smaller_than_rate_times_lifetime_recycles_oldest_slots():
    s = wa.ParticleSystem.empty(50, device="cpu")
    s.add_emitter(wa.Emitter(rate=1000.0, lifetime=10.0))
    s.advance(1.0, substeps=100)
    assert s.alive_mask().all()
    ages = s.state.age.numpy()
    assert ages.max() < 0.06  # the 50 slots hold the newest 50 (emitted within 0.05 s)


def test_cone_and_disk_emission_stay_within_spread_and_radius():
    n = np.array([1.0, 2.0, 0.5])
    n /= np.linalg.norm(n)
    c = np.array([0.5, -1.0, 2.0])
    spread, radius, speed, jit = math.radians(15), 0.3, 4.0, 0.1
    s = wa.ParticleSystem.empty(5000, device="cpu")
    s.add_emitter(
        wa.Emitter(
            center=c,
            normal=n,
            rate=4000.0,
            speed=speed,
            speed_jitter=jit,
            spread=spread,
            disk_radius=radius,
            lifetime=10.0,
            seed=7,
        )
    )
    s.step(1.0)  # one step: positions still on the disk (integration moves them by v dt: undo it)
    alive = s.alive_mask()
    v = s.velocities()[alive].astype(np.float64)
    x = s.positions()[alive].astype(np.float64) - v * 1.0
    assert alive.sum() == 4000
    sp = np.linalg.norm(v, axis=1)
    assert sp.min() >= speed * (1 - jit) - 1e-4 and sp.max() <= speed * (1 + jit) + 1e-4
    cosang = (v @ n) / sp
    assert cosang.min() >= math.cos(spread) - 1e-5
    assert cosang.min() < math.cos(spread * 0.9)  # the cone is actually filled
    rel = x - c
    assert np.abs(rel @ n).max() < 1e-4  # in the disk's plane
    rad = np.linalg.norm(rel - np.outer(rel @ n, n), axis=1)
    assert rad.max() <= radius + 1e-4 and rad.max() > 0.95 * radius
    # uniform over area: half the points lie within radius / sqrt(2)
    assert np.mean(rad < radius / math.sqrt(2)) == pytest.approx(0.5, abs=0.03)


def test_emission_count_stays_on_schedule_when_the_step_size_changes():
    s = wa.ParticleSystem.empty(1000, device="cpu")
    s.add_emitter(wa.Emitter(rate=100.0, lifetime=100.0))
    s.advance(1.0, substeps=10)
    s.advance(1.0, substeps=7)
    s.advance(0.5, substeps=3)
    assert s.alive_mask().sum() == pytest.approx(250, abs=1)


def test_two_emitters_share_a_system_through_slot_ranges():
    s = wa.ParticleSystem.empty(100, device="cpu")
    s.add_emitter(wa.Emitter(center=(-1, 0, 0), rate=30.0, lifetime=5.0, slots=(0, 50)))
    s.add_emitter(wa.Emitter(center=(1, 0, 0), rate=30.0, lifetime=5.0, slots=(50, 50)))
    s.advance(1.0, substeps=10)
    alive = s.alive_mask()
    assert alive[:50].sum() == 30 and alive[50:].sum() == 30
    x = s.positions()
    assert np.all(x[:50][alive[:50], 0] == -1) and np.all(x[50:][alive[50:], 0] == 1)
