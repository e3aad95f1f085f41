#!/usr/bin/env python3
"""Run the same warpanim computations on the CPU and on CUDA and compare (no usd-core needed).

    python scripts/gpu_check.py [--device cuda:0] [--out report.json]

Each check builds identical inputs on both devices; results must agree to
float32 tolerances (contacts and chaotic fluids get looser bounds). Each check
also runs twice on the device: a run-to-run difference there is order
dependence (floating-point atomic sums in a different order each launch),
reported beside the CPU/GPU difference.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import warp as wp

import warpanim as wa


def springs(dev):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (500, 3))
    pairs = rng.integers(0, 500, (2000, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    s = wa.ParticleSystem(x, rng.normal(0, 1, (500, 3)), mass=rng.uniform(0.5, 2, 500), radius=0.05, device=dev)
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(wind=(1, 0, 0)))
    s.add_force(wa.SpringDampers(pairs, ks=50.0, kd=0.1))
    for _ in range(10):
        s.advance(0.01, 10)
    return s.positions()


def fountain(dev):
    s = wa.ParticleSystem.empty(2000, mass=0.002, radius=0.02, device=dev)
    s.add_emitter(wa.Emitter(rate=800, speed=5, spread=0.2, lifetime=2.0, seed=3))
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag())
    for _ in range(24):
        s.advance(1 / 24, 8)
    return np.sort(s.positions()[s.alive_mask()][:, 1])  # heights, order-free


def skinning(dev):
    from warpanim.rig import Joint, Skeleton, Skin, ball_dofs

    rng = np.random.default_rng(1)
    joints = [
        Joint(f"j{i}", -1 if i == 0 else int(rng.integers(0, i)), tuple(rng.uniform(-0.3, 0.3, 3)), ball_dofs())
        for i in range(32)
    ]
    sk = Skeleton(joints, device=dev)
    V = 20000
    idx = np.argsort(rng.random((V, 32)), 1)[:, :4]
    w = rng.uniform(0.1, 1, (V, 4))
    skin = Skin(sk, rng.uniform(-1, 1, (V, 3)), (idx, w), rng.integers(0, V, (100, 3)), sk.fk(np.zeros(sk.num_dofs))[0])
    p, n = skin.deform(sk.fk(rng.uniform(-1, 1, (3, sk.num_dofs))))
    return np.concatenate([p.reshape(-1), n.reshape(-1)])


def channels(dev):
    from warpanim.anim import Channel, Clip

    keys = [(0.0, 1.0), (0.3, 2.5), (1.5, -1.0), (1.9, 0.5), (4.0, 3.0)]
    chans = [
        Channel([(t, v, r, r) for t, v in keys], e)
        for r in ("flat", "linear", "smooth", 1.3)
        for e in (("constant", "linear"), ("cycle", "cycle_offset"), ("bounce", "bounce"))
    ]
    return Clip(chans, device=dev).evaluate(np.linspace(-20, 25, 5000)).reshape(-1)


def cloth(dev):
    mesh = wa.ClothMesh.grid_mesh(24, 24, size=(1.0, 1.0), center=(0, 1.0, 0))
    s, sp = wa.make_cloth(mesh, radius=0.01, device=dev)
    s.add_force(wa.Gravity())
    s.add_force(wa.AeroTriangles(mesh.triangles, wind=wa.ConstantWind((1.0, 0.0, 0.5))))
    s.add_constraint(wa.Sphere((0, 0.4, 0), 0.3, friction=0.3))
    s.add_constraint(wa.Ground())
    n = wa.sim.cloth.cloth.stable_substeps(s, sp, 1 / 24)
    for _ in range(12):
        s.advance(1 / 24, n)
    return s.positions()


def sph(dev):
    from warpanim.sim.sph.fluid import lattice, make_fluid

    d = 0.05
    s, fl = make_fluid(lattice((0, 0, 0), (0.4, 0.4, 0.4), d), d, max_speed=2.0, device=dev)
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Box((0, 0, 0), (0.8, 1.0, 0.4)))
    for _ in range(20):
        s.step(fl.max_step())
    fl.update_density(s.model, s.state)
    return np.sort(fl.rho.numpy())


def surface(dev):
    from warpanim.sim.geometry.surface import marching_cubes

    x = np.linspace(-1.2, 1.2, 48)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    f = (np.sqrt((X - 0.013) ** 2 + Y**2 + (Z + 0.011) ** 2) - 1.0).astype(np.float32)
    p, n, t = marching_cubes(f, 0.0, x[1] - x[0], (x[0],) * 3, device=dev)
    return np.concatenate([p.reshape(-1), t.reshape(-1).astype(np.float64)])


def jump(dev):
    from warpanim.anim.jump import jump_clips, jump_machine
    from warpanim.anim.statemachine import run_script

    sm = jump_machine(jump_clips([0, 1, 0], [0, 0.6, 0.5], [0, 1, -0.3], height_dof=1, device=dev)).instantiate(
        4, device=dev
    )
    hist = run_script(sm, [(0.1, "JUMP_PRESS"), (1.0, "JUMP_RELEASE"), (2.0, "NEAR_GROUND")], fps=60, frames=200)
    return np.array([sm.state_names.index(s) for frame in hist for s in frame], dtype=np.float64)


def nbody(dev):
    rng = np.random.default_rng(2)
    s = wa.ParticleSystem(
        rng.normal(0, 1, (512, 3)),
        rng.normal(0, 0.1, (512, 3)),
        mass=rng.uniform(0.5, 1.5, 512),
        radius=0.0,
        device=dev,
    )
    s.add_force(wa.NBodyGravity(G=0.01, softening=0.05))
    for _ in range(10):
        s.advance(0.01, 5)
    return s.positions()


def fk(dev):
    from warpanim.rig import Joint, Skeleton, ball_dofs

    rng = np.random.default_rng(3)
    joints = [
        Joint(f"j{i}", -1 if i == 0 else int(rng.integers(0, i)), tuple(rng.uniform(-0.3, 0.3, 3)), ball_dofs())
        for i in range(40)
    ]
    sk = Skeleton(joints, device=dev)
    return sk.fk(rng.uniform(-2, 2, (64, sk.num_dofs))).reshape(-1)


def sph_periodic(dev):
    from warpanim.sim.sph.fluid import XSPH, lattice, make_fluid

    d = 0.05
    rng = np.random.default_rng(4)
    x = lattice((0, 0, 0), (0.4, 0.4, 0.4), d) + rng.normal(0, 0.004, (512, 3))
    s, fl = make_fluid(x, d, max_speed=2.0, periodic=((0, 0, 0), (0.4, 0.4, 0.4)), cohesion=0.5, device=dev)
    s.add_constraint(XSPH(fl, 0.1))
    s.state.v.assign(rng.normal(0, 0.3, x.shape).astype(np.float32))
    for _ in range(10):
        s.step(fl.max_step())
    fl.update_density(s.model, s.state)
    return np.sort(fl.rho.numpy())


def _column(dev, solver):
    """20 steps of a small walled water column with an incompressible ``solver``."""
    from warpanim.sim.sph.fluid import box_boundary, calibrated_mass, lattice

    d, dt = 0.05, 2e-3
    x = lattice((0, 0, 0), (0.3, 0.4, 0.3), d)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, 2 * d, 1000.0), radius=0.5 * d, device=dev)
    s.add_force(wa.Gravity())
    fl = s.set_solver(
        solver(2 * d, d, dt, boundary=box_boundary((0, 0, 0), (0.3, 0.8, 0.3), d / 2), boundary_spacing=d / 2)
    )
    for _ in range(20):
        s.step(dt)
    return fl


def pcisph(dev):
    from warpanim.sim.sph.pcisph import PCISPHFluid

    fl = _column(dev, PCISPHFluid)
    return np.concatenate([np.sort(fl.rho.numpy()), [fl.iterations]])


def dfsph(dev):
    from warpanim.sim.sph.dfsph import DFSPHFluid

    fl = _column(dev, DFSPHFluid)
    return np.concatenate([np.sort(fl.rho.numpy()), [fl.iterations, fl.divergence_iterations]])


def neighbours(dev):
    from warpanim.sim.sph.neighbors import neighbor_lists

    rng = np.random.default_rng(5)
    x = rng.uniform(0, 1, (4000, 3))
    out = []
    for method in ("hashgrid", "spatialhash"):
        start, nbr = neighbor_lists(x, 0.08, method=method, device=dev)
        start, nbr = (a.numpy() if hasattr(a, "numpy") else np.asarray(a) for a in (start, nbr))
        counts = np.diff(start)
        out.append(counts.astype(np.float64))
        out.append(np.sort(np.asarray(nbr)[: int(start[1])]).astype(np.float64))  # particle 0's neighbours
    return np.concatenate(out)


def hair(dev):
    roots = np.random.default_rng(6).normal(0, 1, (200, 3)) * np.array([0.1, 0.0, 0.1]) + np.array([0, 1.0, 0])
    s, springs, _ = wa.make_hair(roots, np.tile([0.3, 0.2, 0.0], (200, 1)), length=0.3, segments=8, device=dev)
    s.add_force(wa.Gravity())
    s.add_constraint(wa.Sphere((0, 0.8, 0), 0.15))
    n = wa.sim.cloth.cloth.stable_substeps(s, springs, 1 / 24)
    for _ in range(6):
        s.advance(1 / 24, n)
    return s.positions()


def rigid_pile(dev):
    rng = np.random.default_rng(4)
    b = wa.RigidBodyBuilder()
    for k in range(40):
        x = (rng.uniform(-0.6, 0.6), 0.25 + 0.3 * k, rng.uniform(-0.6, 0.6))
        if k % 2:
            b.add_box((0.12, 0.1, 0.14), density=500.0, x=x, friction=0.5)
        else:
            b.add_sphere(0.12, density=500.0, x=x, friction=0.5)
    s = b.build(device=dev)
    s.add_force(wa.Gravity())
    s.add_constraint(wa.ContactSolver(iterations=10))
    for _ in range(48):
        s.advance(1 / 60, 4)
    return np.sort(s.positions()[:, 1])  # heights, order-free: contact order may differ on the device


def grid_smoke(dev):
    from warpanim.sim.grid.forces import Buoyancy, SmokeSource

    s = wa.make_grid_fluid((48, 64), 1.0 / 48, boundary={"+y": "open"}, device=dev)
    s.add_source(SmokeSource((0.5, 0.2, 0.0), 0.08, density=1.0, temperature=1.0, velocity=(0.0, 0.5, 0.0)))
    s.add_force(Buoyancy(alpha=0.1, beta=1.0))
    for _ in range(8):
        s.advance(1 / 24, 2)
    return s.state.density.numpy().reshape(-1)


def ik_dls(dev):
    from warpanim.rig.creatures import creature

    c = creature("biped", device=dev)
    sk = c.skeleton
    n = 256
    rng = np.random.default_rng(5)
    dofs = np.zeros((n, sk.num_dofs))
    hand0 = sk.fk(dofs[:1])[0, sk.joint_names.index("hand_L"), :3, 3]
    targets = hand0 + rng.uniform(-0.15, 0.15, (n, 3))
    r = wa.ik.solve(sk, dofs, "hand_L", targets, "dls", max_iterations=60, tolerance=1e-4)
    return np.concatenate([r.dofs.reshape(-1), r.error])


CHECKS = {
    "springs": (springs, 1e-4),
    "fountain": (fountain, 1e-3),
    "skinning": (skinning, 1e-5),
    "channels": (channels, 1e-5),
    "cloth": (cloth, 1e-3),
    "sph": (sph, 2e-2),
    "marching_cubes": (surface, 1e-5),
    "jump_state_machine": (jump, 0.0),
    "nbody": (nbody, 1e-4),
    "fk": (fk, 1e-5),
    "sph_periodic_cohesion_xsph": (sph_periodic, 2e-2),
    "pcisph_boundary": (pcisph, 2e-2),
    "dfsph_boundary": (dfsph, 2e-2),
    "neighbour_lists": (neighbours, 0.0),
    "hair": (hair, 1e-3),
    "rigid_pile": (rigid_pile, 5e-2),
    "grid_smoke": (grid_smoke, 1e-3),
    "ik_dls": (ik_dls, 1e-3),
}


def _write(path, report) -> None:
    if path:
        with open(path, "w") as fh:
            json.dump(report, fh, indent=2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--out", default=None)
    ap.add_argument("checks", nargs="*", help=f"checks to run (default all): {', '.join(CHECKS)}")
    args = ap.parse_args()
    wp.init()
    dev = wp.get_device(args.device)
    report = {"device": f"{dev.alias} ({dev.name})", "warp": wp.config.version, "checks": {}}
    ok_all = True
    for name in args.checks or CHECKS:
        fn, tol = CHECKS[name]
        t = time.perf_counter()
        a = np.asarray(fn("cpu"), dtype=np.float64)
        b = np.asarray(fn(args.device), dtype=np.float64)
        # a second run on the device from the same inputs: any difference is order dependence
        # (floating-point atomics summing in a different order), not a CPU/GPU disagreement
        b2 = np.asarray(fn(args.device), dtype=np.float64)
        scale = max(1.0, float(np.abs(a).max())) if a.size else 1.0
        if a.shape != b.shape:
            err, ok = float("inf"), False
        else:
            err = float(np.abs(a - b).max() / scale) if a.size else 0.0
            ok = err <= tol and bool(np.all(np.isfinite(b) == np.isfinite(a)))
        rerun = float(np.abs(b - b2).max() / scale) if b.shape == b2.shape and b.size else float("inf")
        ok_all &= ok
        report["checks"][name] = {
            "max_relative_difference": err,
            "device_rerun_difference": rerun,
            "tolerance": tol,
            "size": int(a.size),
            "pass": bool(ok),
            "seconds": round(time.perf_counter() - t, 2),
        }
        print(
            f"{'PASS' if ok else 'FAIL'} {name:28s} cpu vs {args.device}: {err:.2e} (tol {tol:g}); "
            f"{args.device} run-to-run: {rerun:.2e}",
            flush=True,
        )
        _write(args.out, {**report, "pass": bool(ok_all), "partial": True})  # kept if the run is cut short
    report["pass"] = bool(ok_all)
    _write(args.out, report)
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(main())
