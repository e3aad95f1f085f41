"""The classic dam break against Martin & Moyce (1952): surge front z/a against t sqrt(2 g / a).

A column a wide and 2a high (n^2 = 2) collapses along a long tank; this is a thin 3D
slice (``layers`` particles deep between two walls), every wall Akinci boundary
particles (no contact guard), DFSPH with the cubic spline, the CFL step. The front
is the furthest fluid particle's leading edge (its centre plus d/2), measured from
where the fluid's own wall is (the boundary layer plus ``boundary_gap - d/2``, so
z/a = 1 at t = 0).

Writes ``bench/dam_break.csv`` (T, z/a) and ``bench/dam_break.png`` (matplotlib) and
prints the largest relative error against the experiment over its time range.

Experimental points: Martin, J. C. & Moyce, W. J. (1952), "Part IV. An experimental
study of the collapse of liquid columns on a rigid horizontal plane", Phil. Trans.
R. Soc. Lond. A 244, 312-324, Fig. 3, n^2 = 2, a = 2.25 in, as digitised in PySPH's
``examples/db_exp_data.py`` (Ramachandran et al.).

Usage: ``python scripts/dam_break_validation.py [--a 0.2] [--cells 10] [--layers 4]``.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys

import numpy as np

# T = t sqrt(2 g / a), z / a  (Martin & Moyce 1952, n^2 = 2, a = 2.25 in)
MARTIN_MOYCE = np.array(
    [
        [0.832, 1.217],
        [1.219, 1.474],
        [1.997, 2.292],
        [2.547, 2.995],
        [3.345, 4.134],
        [4.034, 4.944],
        [4.418, 5.881],
        [5.091, 6.980],
        [5.685, 7.945],
        [6.306, 8.966],
        [6.822, 9.986],
        [7.439, 10.963],
        [8.031, 11.977],
        [8.633, 13.005],
        [9.237, 13.970],
    ]
)

# the same case computed by MPS (Koshizuka & Oka 1996, "Moving-particle semi-implicit method
# for fragmentation of incompressible fluid", Nucl. Sci. Eng. 123, 421-434), as digitised in
# PySPH's db_exp_data.py: a published simulation, for context (it too runs ahead of the experiment)
KOSHIZUKA_OKA_MPS = np.array(
    [
        [0.000, 1.002],
        [0.227, 1.019],
        [0.416, 1.091],
        [0.591, 1.205],
        [0.778, 1.351],
        [0.958, 1.512],
        [1.095, 1.637],
        [1.226, 1.771],
        [1.381, 1.931],
        [1.536, 2.100],
        [1.684, 2.268],
        [1.858, 2.480],
        [2.043, 2.707],
        [2.278, 3.004],
        [2.451, 3.251],
        [2.604, 3.481],
        [2.752, 3.700],
        [2.943, 3.997],
    ]
)


def run(a: float = 0.2, cells: int = 10, layers: int = 4, T_end: float = 3.4, kernel: str = "cubic", device="cpu"):
    """Run the dam break; returns ``(T, z/a)`` arrays at every step."""
    import warp as wp

    import warpanim as wa
    from warpanim.sim.dfsph import DFSPHFluid
    from warpanim.sim.sph import boundary_gap, box_boundary, calibrated_mass, cfl_substeps, lattice

    wp.config.quiet = True
    d = a / cells
    h = 2 * d
    gap = boundary_gap(d, h, kernel)
    edge = gap - 0.5 * d  # the fluid's effective wall, inside the boundary layer
    T_scale = math.sqrt(2 * 9.81 / a)
    reach = (np.interp(T_end, *MARTIN_MOYCE.T) + 1.5) * a  # the tank outruns the front
    depth = 2 * edge + layers * d
    x = lattice((edge, edge, edge), (edge + a, edge + 2 * a, edge + layers * d), d)
    bnd = box_boundary((0, 0, 0), (edge + reach, 3 * a, depth), d / 2, open_top=False)
    s = wa.ParticleSystem(x, mass=calibrated_mass(d, h, 1000.0, kernel), radius=0.5 * d, device=device)
    s.add_force(wa.Gravity())
    vmax = math.sqrt(2 * 9.81 * 2 * a)
    fluid = s.set_solver(DFSPHFluid(h, d, 0.3 * d / vmax, max_speed=vmax, viscosity=0.0, boundary=bnd, kernel=kernel))
    out_T, out_z = [0.0], [1.0]
    t, chunk = 0.0, 0.25 / T_scale  # re-choose the CFL step every quarter of a unit of T
    while t * T_scale < T_end:
        n = cfl_substeps(s, fluid, chunk, min_speed=vmax)
        for _ in range(n):
            s.step(chunk / n)
            t += chunk / n
            p = s.positions()
            out_T.append(t * T_scale)
            out_z.append((p[:, 0].max() + 0.5 * d - edge) / a)
    return np.array(out_T), np.array(out_z)


def compare(T, z, ref=MARTIN_MOYCE):
    """Relative errors of the simulated front at the reference's times within the run."""
    keep = ref[:, 0] <= T.max()
    Te, ze = ref[keep].T
    zs = np.interp(Te, T, z)
    return Te, ze, zs, (zs - ze) / ze


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=float, default=0.2)
    ap.add_argument("--cells", type=int, default=10)
    ap.add_argument("--layers", type=int, default=4)
    ap.add_argument("--T", type=float, default=3.4)
    ap.add_argument("--kernel", default="cubic")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "bench"))
    args = ap.parse_args(argv)
    T, z = run(args.a, args.cells, args.layers, args.T, args.kernel)
    Te, ze, zs, err = compare(T, z)
    os.makedirs(args.out, exist_ok=True)
    from pathlib import Path

    from warpanim.io.atomic import commit, temp_sibling

    csv_path = Path(args.out) / "dam_break.csv"
    tmp = temp_sibling(csv_path)
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["T = t sqrt(2g/a)", "z/a (warpanim DFSPH)"])
        for Ti, zi in zip(T, z):
            w.writerow([f"{Ti:.4f}", f"{zi:.4f}"])
    commit(tmp, csv_path)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(T, z, "-", label=f"warpanim DFSPH, a/d = {args.cells}, {args.kernel}")
    ax.plot(*MARTIN_MOYCE.T, "o", label="Martin & Moyce 1952, n^2 = 2 (experiment)")
    ax.plot(*KOSHIZUKA_OKA_MPS.T, "x", label="Koshizuka & Oka 1996 (MPS simulation)")
    ax.set_xlim(0, T.max() * 1.05)
    ax.set_ylim(0, z.max() * 1.1)
    ax.set_xlabel("t sqrt(2 g / a)")
    ax.set_ylabel("z / a")
    ax.legend()
    ax.grid(alpha=0.3)
    png = Path(args.out) / "dam_break.png"
    tmp = temp_sibling(png)
    fig.savefig(tmp, dpi=120, format="png")
    commit(tmp, png)
    for Ti, zei, zsi, e in zip(Te, ze, zs, err):
        print(f"T = {Ti:.3f}: experiment z/a = {zei:.3f}, warpanim {zsi:.3f} ({100 * e:+.1f}%)")
    print(f"max |error| = {100 * np.abs(err).max():.1f}% over T <= {T.max():.2f}; wrote {csv_path}, {png}")
    _, _, _, err_mps = compare(T, z, KOSHIZUKA_OKA_MPS[1:])
    print(f"against Koshizuka & Oka's MPS simulation: max |difference| {100 * np.abs(err_mps).max():.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
