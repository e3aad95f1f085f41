"""CPU thread scaling: each kernel family timed at 1, 2, 4, ... host threads.

    .venv/bin/python scripts/bench.py cpu_threads --threads all

Writes ``bench/cpu_threads.png`` (speed-up against thread count, one line per family,
matplotlib) and ``bench/cpu_threads.json`` (the times), and returns one table row per
family (1 thread against all cores). Only warpanim is timed here: the peers are in
the families' own cases. ``WARPANIM_BENCH_DIR`` moves the outputs (the GPU machine
writes its 16-core curve there), ``WARPANIM_SCALING_THREADS`` (e.g. ``1,2,4,8,16``)
sets the thread counts, default powers of two up to the usable cores.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

import bench
from bench import ROOT, Row, timeit


def _skinning(device):
    import warp as wp

    skel, skin, pose = bench._synthetic_skin(device)
    world = skel.fk_device(skel.as_dof_array(pose))
    mats = skin.skinning_matrices(world)
    mw = skin.morph_weight_array(None, 1)
    P = wp.empty((1, skin.num_vertices), dtype=wp.vec3, device=skel.device)
    N = wp.empty((1, skin.num_vertices), dtype=wp.vec3, device=skel.device)

    def run():
        skin.skinning_matrices(world, mats)
        skin.deform_device(mats, mw, P, N)

    return "skinning 100k verts (points + normals)", run


def _fk(device):
    import warp as wp

    from warpanim.rig.creatures import hexapod

    skel = hexapod(device=device).skeleton
    n = 10_000
    dofs = np.random.default_rng(0).uniform(-1, 1, (n, skel.num_dofs)).astype(np.float32)
    d = skel.as_dof_array(dofs)
    out = wp.empty((n, skel.num_joints), dtype=wp.mat44, device=skel.device)
    return f"FK 10k hexapods ({skel.num_joints} joints)", lambda: skel.fk_device(d, out)


def _cloth_system(device, n=128):
    """A 2 m square of ``n`` x ``n`` vertices (structural, shear and bend springs), pinned at two
    corners, with gravity, aerodynamics and the ground."""
    import warpanim as wa
    from warpanim.sim.cloth.cloth import ClothMesh, make_cloth

    mesh = ClothMesh.grid_mesh(n, n, (2.0, 2.0), center=(1.0, 2.0, 1.0))
    s, _springs = make_cloth(mesh, mass=0.01 * n * n, pinned=[0, n - 1], radius=0.0, device=device)
    s.add_force(wa.Gravity())
    s.add_force(wa.AeroTriangles(mesh.triangles, wind=wa.ConstantWind((2.0, 0.0, 1.0))))
    s.add_constraint(wa.Ground(height=-10.0, friction=0.5))
    return s


def _cloth(device):
    s = _cloth_system(device, 128)
    return "cloth 128^2 + aero + ground, 16 substeps (graph)", lambda: s.advance(1 / 60, 16)


def _particles(device):
    import warpanim as wa

    n = 1_000_000
    rng = np.random.default_rng(0)
    x0 = rng.uniform([-5, 0, -5], [5, 1, 5], (n, 3)).astype(np.float32)
    s = wa.ParticleSystem(x0, rng.normal(0, 3, (n, 3)).astype(np.float32), mass=0.01, radius=0.01, device=device)
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(wind=(2.0, 0.0, 0.0)))
    s.add_constraint(wa.Ground(restitution=0.5, friction=0.3))
    return "particles 1M, gravity + drag + ground, 4 steps (graph)", lambda: s.advance(1 / 60, 4)


def _sph(device):
    from warpanim.sim.sph.fluid import lattice, make_fluid

    x = lattice((0.0, 0.0, 0.0), (0.6, 0.6, 0.6), 0.02)
    s, _fluid = make_fluid(x, spacing=0.02, periodic=((-0.01,) * 3, (0.61,) * 3), device=device)
    return f"SPH {len(x)} particles, 2 substeps", lambda: s.advance(1 / 500, 2)


def _marching_cubes(device):
    import warp as wp

    from warpanim.sim.geometry.surface import MarchingCubes

    n = 128
    x = np.linspace(-1.2, 1.2, n)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    f = (np.sqrt(X**2 + Y**2 + Z**2) - 1.0 + 0.05 * np.sin(7 * X) * np.sin(5 * Y) * np.sin(6 * Z)).astype(np.float32)
    mc = MarchingCubes((x[0],) * 3, x[1] - x[0], f.shape, device=device)
    fw = wp.array(f, dtype=float, device=device)
    return "marching cubes 128^3", lambda: mc.extract_device(fw, 0.0)


def _neighbours(device):
    import warp as wp

    from warpanim.sim.sph.neighbors import SpatialHash

    n = 100_000
    x = np.random.default_rng(0).uniform(0, 1, (n, 3)).astype(np.float32)
    h = (30 / (n * 4 / 3 * np.pi)) ** (1 / 3)
    xw = wp.array(x, dtype=wp.vec3, device=device)
    sh = SpatialHash(n, h, device=device)
    counts = wp.zeros(n, dtype=wp.int32, device=device)

    def run():
        sh.build(xw)
        sh.query(h, counts)

    return "spatial hash build + neighbour count, 100k points", run


FAMILIES = {
    "skinning": _skinning,
    "fk": _fk,
    "cloth": _cloth,
    "particles": _particles,
    "sph": _sph,
    "marching_cubes": _marching_cubes,
    "neighbours": _neighbours,
}


def _counts():
    from warpanim import parallel

    env = os.environ.get("WARPANIM_SCALING_THREADS", "").strip()
    if env:
        return [int(t) for t in env.split(",")]
    cores, out, t = parallel.usable_cores(), [], 1
    while t < cores:
        out.append(t)
        t *= 2
    return out + [cores]


@bench.case
def cpu_threads(device):
    """Thread scaling of each CPU kernel family (1, 2, 4, ... threads): writes bench/cpu_threads.png."""
    import warp as wp

    from warpanim import parallel

    if not wp.get_device(device).is_cpu:
        raise ImportError("cpu_threads times CPU launches; run it with --device cpu")
    counts = _counts()
    times = {}
    labels = {}
    for name, make in FAMILIES.items():
        try:
            label, run = make(device)
        except ImportError as exc:
            print(f"   {name}: skipped ({exc})", flush=True)
            continue
        labels[name] = label
        times[name] = {}
        for t in counts:
            with parallel.using_threads(t):
                run()  # capture / warm-up at this thread count
                times[name][t] = timeit(run, repeat=7, sync=lambda: wp.synchronize_device(device))
            print(f"   {name:15s} {t:3d} threads  {bench._fmt(times[name][t][0])}", flush=True)
    out_dir = Path(os.environ.get("WARPANIM_BENCH_DIR", ROOT / "bench"))
    out_dir.mkdir(parents=True, exist_ok=True)
    cores = parallel.usable_cores()
    payload = {"cores": cores, "counts": counts, "labels": labels, "times": times}
    tmp = out_dir / "cpu_threads.json.tmp"
    tmp.write_text(json.dumps(payload, indent=1) + "\n")
    os.replace(tmp, out_dir / "cpu_threads.json")
    _plot(payload, out_dir / "cpu_threads.png")
    rows = []
    top = cores if cores in counts else counts[-1]
    for name, ts in times.items():
        one, many = ts[counts[0]], ts[top]
        rows.append(
            Row(
                f"threads_{name}",
                f"{labels[name]}: {top} threads vs 1 (speed-up = ratio; the plot also shows "
                f"{', '.join(str(c) for c in counts)})",
                many,
                one,
                "warpanim, 1 thread",
            )
        )
    return rows


def _plot(payload, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = payload["counts"]
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for name, ts in payload["times"].items():
        base = ts[counts[0]][0] if counts[0] in ts else ts[str(counts[0])][0]
        ys = [base / (ts[t][0] if t in ts else ts[str(t)][0]) for t in counts]
        ax.plot(counts, ys, marker="o", label=payload["labels"][name])
    ax.plot(counts, counts, "k--", lw=0.8, label="ideal")
    ax.set_xscale("log", base=2)
    ax.set_xticks(counts, [str(c) for c in counts])
    ax.set_xlabel("host threads (WARPANIM_CPU_THREADS)")
    ax.set_ylabel("speed-up over 1 thread (min time)")
    ax.set_title(f"warpanim CPU launches over threads ({payload['cores']} usable cores)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


@bench.case
def graph_modes(device):
    """Captured frames on several threads: per-thread graphs with barriers vs launches one at a time."""
    import warp as wp

    from warpanim import parallel

    if not wp.get_device(device).is_cpu:
        raise ImportError("graph_modes compares CPU replay strategies; run it with --device cpu")
    cores = parallel.usable_cores()
    sync = lambda: wp.synchronize_device(device)  # noqa: E731
    rows = []
    for n in (64, 128):
        s = _cloth_system(device, n)
        t = {}
        for threads in (1, cores):
            with parallel.using_threads(threads):
                for graph in (True, False):
                    s.advance(1 / 60, 16, graph=graph)
                    t[threads, graph] = timeit(lambda: s.advance(1 / 60, 16, graph=graph), repeat=7, sync=sync)
        what = f"cloth {n}^2 + aero + ground, one 16-substep frame"
        per = lambda x: (x[0] / 16, x[1] / 16)  # noqa: E731
        rows += [
            Row(
                f"graph_modes_{n}_parallel_graph",
                f"{what}, per substep: {cores} threads, one graph per thread + barriers",
                per(t[cores, True]),
                per(t[1, True]),
                "1 thread, one graph (Warp's CPU capture)",
            ),
            Row(
                f"graph_modes_{n}_parallel_launches",
                f"{what}, per substep: {cores} threads, no graph (a worker hand-off per split launch)",
                per(t[cores, False]),
                per(t[1, True]),
                "1 thread, one graph (Warp's CPU capture)",
            ),
            Row(
                f"graph_modes_{n}_launches_1thread",
                f"{what}, per substep: 1 thread, no graph",
                per(t[1, False]),
                per(t[1, True]),
                "1 thread, one graph (Warp's CPU capture)",
            ),
        ]
    return rows
