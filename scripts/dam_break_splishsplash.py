"""The dam break of scripts/dam_break_validation.py run by SPlisHSPlasH itself (the issue's
reference implementation, ``pip install pysplishsplash``), on the same case and the same
clock, to see whether the reference meets the experiments where warpanim does not.

Martin & Moyce's column (a = 2.25 in, 2a high, n^2 = 2), d = a / cells, released at t = 0
in a tank 16 a long: SPlisHSPlasH's DFSPH (its default solver, minimum 2 iterations, density
error 0.05%, divergence solve on), its default kernel (the cubic spline, h = 4r = 2d), Akinci
2012 boundary particles sampled by SPlisHSPlasH on a box mesh, no viscosity (as warpanim's
validation, which keeps only its artificial one), the CFL step (factor 0.5) capped at
``--dt-max``. ``--layers N`` runs a thin 3D slice N particles deep between two walls, as
warpanim's validation does; ``--layers 0`` runs SPlisHSPlasH's 2D mode. The fluid lattice
starts :func:`warpanim.sim.sph.fluid.boundary_gap` (1.10 d) from every wall, where an Akinci wall
holds it at rho0 (started d/2 from the walls, as SPlisHSPlasH's fluid-block sampling would
place it, it reads 1.4-1.9 rho0 and explodes); the front and the height are measured as in
warpanim's validation (the furthest / highest particle's centre plus d/2, from the fluid's
own walls), and compared with the same experimental data.

**What it gives** (pysplishsplash 2.19.0, this machine; max front error against Martin &
Moyce's table to T = 3.3 and their digitised Fig. 3 to T = 9.2, and the column's height
against their table to tau = 1.84):

- thin 3D, 4 layers, a/d = 14, dt <= 2e-4 s: table -8.8% .. +2.0%, Fig. 3 -25.0% (late),
  height up to +33.9% (the column hangs on the walls);
- the same with dt <= 1e-4 s: table -18.5%, Fig. 3 -33.8%, height +12.8%: not converged
  in the step;
- thin 3D, 4 layers, a/d = 20, dt <= 1e-4 s: table +23.3%, Fig. 3 +24.0% early and 0%
  late, height +74.6% (dt <= 5e-5 s: +24.4%, +25.0%, +87.2%);
- 2D, a/d = 14, dt <= 2e-4 s: table -13.6% .. +11.6%, Fig. 3 -32.4%, height +5.8% ..
  +21.8%; dt <= 1e-4 s: table -9.6% .. +24.1%, Fig. 3 -31.6%, height +18.5%;
- a first step at SPlisHSPlasH's own cap (5e-3 s, its scenes' default) explodes at this
  scale, so the cap is set here.

So the reference implementation does not hold the front within 5% of the experiments
either, and its front moves by 20-40% with the step and the resolution. The likely cause
(not isolated here): its boundary particles are surface samples about 0.8 d apart (51,526
on this tank at a/d = 14; warpanim's are a regular lattice d/2 apart), and a wall rough
at the particle scale brakes or frees the front and hangs the column on the thin slice's
side walls. warpanim's front, on the same data:
table +16%, Fig. 3 +15.5% early and +3-5% late, height within 3.7% (and it moves by 2%
between a/d = 10 and 20).

Needs ``pysplishsplash`` (``pip install -e .[splishsplash]``). Its wheel bundles a
libGLdispatch that crashes on import beside the system's libGLX; the script restarts
itself with the system's libGLdispatch preloaded when there is one.

Usage: ``python scripts/dam_break_splishsplash.py [--cells 14] [--layers 4] [--dt-max 2e-4]
[--T 9.3] [--out bench]`` (writes ``bench/dam_break_splishsplash.csv``: T, z/a, H/(2a)).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

_GLDISPATCH = "/lib/x86_64-linux-gnu/libGLdispatch.so.0"
# a unit cube centred on 0 (8 corners, 12 outward triangles), for SPlisHSPlasH's box walls
_CUBE_V = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
_CUBE_F = [
    (1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2),
    (3, 4, 8), (3, 8, 7), (1, 3, 7), (1, 7, 5), (2, 6, 8), (2, 8, 4),
]  # fmt: skip


def _reexec_with_system_gl() -> None:
    """Restart with the system's libGLdispatch preloaded (the wheel's own one crashes on import)."""
    if os.path.exists(_GLDISPATCH) and "libGLdispatch" not in os.environ.get("LD_PRELOAD", ""):
        env = dict(os.environ, LD_PRELOAD=(_GLDISPATCH + " " + os.environ.get("LD_PRELOAD", "")).strip())
        os.execve(sys.executable, [sys.executable, *sys.argv], env)


def scene(a: float, d: float, layers: int, T_end: float, dt_max: float, box_obj: str) -> dict:
    """SPlisHSPlasH's scene (a JSON dict): the walls ``boundary_gap - d/2`` outside the fluid's box."""
    r = 0.5 * d
    from warpanim.sim.sph.fluid import boundary_gap

    gap = boundary_gap(d, 2 * d, "cubic") - r  # the walls this far outside the fluid's box [0, a]
    L, H, W = 16 * a, 4 * a, max(layers, 1) * d
    two_d = layers == 0
    cfg = {
        "pause": False, "sim2D": two_d, "particleRadius": r, "simulationMethod": 4,
        "gravitation": [0, -9.81, 0], "timeStepSize": 1e-4, "cflMethod": 1, "cflFactor": 0.5,
        "cflMaxTimeStepSize": dt_max, "boundaryHandlingMethod": 0, "enablePartioExport": False,
        "stopAt": T_end / math.sqrt(2 * 9.81 / a),
        "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.05, "maxIterationsV": 100,
                  "maxErrorV": 0.1, "enableDivergenceSolver": True},
    }  # fmt: skip
    walls = {
        "geometryFile": box_obj, "translation": [L / 2 - gap, H / 2 - gap, 0], "rotationAxis": [1, 0, 0],
        "rotationAngle": 0, "scale": [L, H, 1.0 if two_d else W + 2 * gap], "isDynamic": False,
        "isWall": True, "mapInvert": True, "mapThickness": 0.0, "mapResolution": [20, 20, 20],
    }  # fmt: skip
    # a block SPlisHSPlasH fills with exactly the lattice's count (the positions are set after)
    zb = 1.5 * d if two_d else W / 2 + r  # (2D: a block with no depth samples nothing)
    block = {"denseMode": 0, "start": [-r, -r, -zb], "end": [a + r + 1e-9, 2 * a + r + 1e-9, zb]}
    block.update(translation=[0, 0, 0], scale=[1, 1, 1])
    mat = {"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "viscosity": 0.0, "vorticityMethod": 0}
    return {"Configuration": cfg, "Materials": [mat], "RigidBodies": [walls], "FluidBlocks": [block]}


def run(a: float = 0.05715, cells: int = 14, layers: int = 4, T_end: float = 9.3, dt_max: float = 2e-4):
    """Run SPlisHSPlasH on the case; returns ``(T, z/a, H/2a)`` at every step."""
    import pysplishsplash as sph

    d = a / cells
    r = 0.5 * d
    scale = math.sqrt(2 * 9.81 / a)
    with tempfile.TemporaryDirectory(prefix="warpanim-splish-") as tmp:
        obj = Path(tmp) / "box.obj"
        obj.write_text(
            "".join(f"v {x} {y} {z}\n" for x, y, z in _CUBE_V) + "".join(f"f {i} {j} {k}\n" for i, j, k in _CUBE_F)
        )
        spec = scene(a, d, layers, T_end, dt_max, str(obj))
        path = Path(tmp) / "dam_break.json"
        path.write_text(json.dumps(spec))
        rows = [(0.0, 1.0, 1.0)]

        def record():
            fm = sph.Simulation.getCurrent().getFluidModel(0)
            x = np.array([fm.getPosition(i) for i in range(fm.numActiveParticles())])
            t = sph.TimeManager.getCurrent().getTime()
            rows.append((t * scale, (x[:, 0].max() + r) / a, (x[:, 1].max() + r) / (2 * a)))

        base = sph.Exec.SimulatorBase()
        base.init(useGui=False, sceneFile=str(path), useCache=False, outputDir=str(Path(tmp) / "out"))
        base.setTimeStepCB(record)
        base.initSimulation()
        fm = sph.Simulation.getCurrent().getFluidModel(0)
        nz = max(layers, 1)
        W = nz * d
        lattice = [
            (r + i * d, r + j * d, 0.0 if layers == 0 else -W / 2 + r + k * d)
            for i in range(cells)
            for j in range(2 * cells)
            for k in range(nz)
        ]
        if fm.numActiveParticles() != len(lattice):
            raise RuntimeError(f"SPlisHSPlasH sampled {fm.numActiveParticles()} particles, expected {len(lattice)}")
        for i, p in enumerate(lattice):  # the lattice at the rest gap, at rest
            for set_x in (fm.setPosition, fm.setPosition0):
                set_x(i, list(p))
            for set_v in (fm.setVelocity, fm.setVelocity0):
                set_v(i, [0.0, 0.0, 0.0])
        base.runSimulation()
        base.cleanup()
    return tuple(np.array(c) for c in zip(*rows))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=float, default=0.05715)
    ap.add_argument("--cells", type=int, default=14)
    ap.add_argument("--layers", type=int, default=4, help="particles deep (0: SPlisHSPlasH's 2D mode)")
    ap.add_argument("--dt-max", type=float, default=2e-4, help="cap on the CFL step (s)")
    ap.add_argument("--T", type=float, default=9.3)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "bench"))
    args = ap.parse_args(argv)
    _reexec_with_system_gl()
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import dam_break_validation as v

    T, z, H = run(args.a, args.cells, args.layers, args.T, args.dt_max)
    os.makedirs(args.out, exist_ok=True)
    out = v.write_csv(Path(args.out) / "dam_break_splishsplash.csv", T, z, H, "SPlisHSPlasH DFSPH")
    what = "2D" if args.layers == 0 else f"{args.layers} layers"
    print(f"SPlisHSPlasH DFSPH, a/d = {args.cells}, {what}, dt <= {args.dt_max:g} s -> {out}")
    for name, ref in (("Martin & Moyce table", v.TABLE_FRONT), ("Martin & Moyce Fig. 3 (2.25 in)", v.MARTIN_MOYCE)):
        e = v.compare(T, z, ref)[3]
        print(f"  front vs {name}: {100 * e.min():+.1f}% .. {100 * e.max():+.1f}%")
    te, _, _, eh = v.compare(T / math.sqrt(2), H, v.TABLE_HEIGHT)
    eh = eh[te <= 1.84]
    print(f"  height vs the table to tau = 1.84: {100 * eh.min():+.1f}% .. {100 * eh.max():+.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
