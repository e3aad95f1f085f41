"""The classic dam break against the experiments: surge front z/a against T = t sqrt(2 g / a),
and the column's residual height H/(2a) against tau = t sqrt(g / a).

A column a wide and 2a high (n^2 = 2) collapses along a long tank; this is a thin 3D
slice (``layers`` particles deep between two walls), every wall Akinci boundary
particles (no contact guard), DFSPH with the cubic spline, the CFL step, and the
fluid's own artificial viscosity (alpha = 0.2, which vanishes with d). The front is the
furthest fluid particle's leading edge (its centre plus d/2), measured from where the
fluid's own wall is (the boundary layer plus ``boundary_gap - d/2``, so z/a = 1 at t = 0);
the height is the highest particle's top above the fluid's floor. The run covers the
experiment's whole range (T <= 9.3; the tank outruns the front). t = 0 is the release.

**The experiments.** Martin & Moyce (1952), n^2 = 2: their Tables 2 and 6 (a = 2.25 in;
front T = 0.41-3.33, height tau = 0.56-7.40), and their Fig. 3 digitised for both column
sizes (a = 2.25 in to T = 9.24 and a = 1.125 in); Koshizuka & Oka's (1996) own experiment
of the same case. They disagree with each other by more than 5% (printed: the digitised
curves and Koshizuka & Oka against the table at the table's times).

**Result** (a = 2.25 in as in the experiment, a/d = 14, the defaults; about 10 s on one
core; without a physical viscosity the run is scale-free): **the front is not within 5%.**
It runs ahead of every experiment: up to 16.3% against the table (at T = 0.84-1.6; its
first point, T = 0.41, agrees to 0.9%), 15.5% against the digitised 2.25 in curve, 17.5%
against the 1.125 in one, and up to 17.8% against Koshizuka & Oka (whose experiment
lies 9% below to 7% above Martin & Moyce's table); late in the run (T = 4.4-9.2) 3-5%
ahead of the digitised curve. It agrees with Koshizuka & Oka's own MPS simulation of the
case to 3.5%: the particle methods agree with each other, not with the experiments' tip.
**The column's height agrees without any shift**: within 3.7% of the table up to
tau = 1.84 (H = 0.56, T = 2.6), so the simulation's t = 0 is the experiment's and the
water leaves the column on time; only the front's tip outruns it. Later the simulated
column drains more slowly (H 7-19% high at tau = 2-3.4, where H is 0.2-0.5 of its start,
6-14 particles at a/d = 14).

**The release shift, and why it is not the answer.** Lethe's VOF validation of this data
set (chaos-polymtl/lethe, ``examples/multiphysics/dam-break/dam-break-2d.py``) adds
``time_correction = 0.175`` to the simulated T, attributing the lead to the release.
Applied here it brings the front within 6.1% of the digitised curve (4.5% but for one
kink at T = 4.03) and within 5.2% of the table but for its first point (-7.5%), but it
takes the column's height, which agreed to 3.7% up to tau = 1.84, to 9.5% off: the lead
is the tip's, not the clock's. It is printed for comparison, not used.

**What was ruled out** (max front error against the digitised 2.25 in curve, no shift):
finer spacing moves the front *further* ahead (a/d = 10, 14, 20: 14.6%, 15.5%, 16.4%);
the kernel barely matters (``--kernel wendland``: 15.7%, height 4.7% to tau = 1.84;
``muller``: 13.6%, height 5.4%; the cubic spline: 15.5%, 3.7%);
without the artificial viscosity 17.4%; more layers (closer to 2D) 15.6% at 8 against
10.9% at 2; a physical viscosity (water) changes nothing; a release gate of boundary
particles lifted at 2 m/s (the bottom opens first) makes the early front faster still
(+19%) and one lowered at 3-6 m/s (the top first) keeps the column up (H +7-50%);
Akinci boundary friction (SPlisHSPlasH's boundary viscosity) on every wall, or on the
floor alone (``boundary_viscosity`` per boundary particle, nu_b = 1e-4 to 1e-3 m^2/s),
fixes the early front (within 5-7% of the table to T = 3) but brakes the thin late tip
(-29% to -48% by T = 9), as does a log-law wall function; a settled start behind a gate
changes nothing. SPlisHSPlasH itself, run on the same case (scripts/dam_break_splishsplash.py),
misses too: its front lies -34% to +25% from the experiments and moves by 20-40% with the
step and the spacing. The experiment's tip is slowed early by something the frictionless
Akinci floor lacks and no constant friction reproduces (the dry bed's moving contact
line and the tip's thinness against the capillary length, 2.7 mm, are the candidates).

Writes ``bench/dam_break.csv`` (T, z/a, H/(2a)) and ``bench/dam_break.png`` (matplotlib,
front and height; SPlisHSPlasH's curves too where ``bench/dam_break_splishsplash.csv`` is)
and prints the errors against each experiment.

Usage: ``python scripts/dam_break_validation.py [--a 0.05715] [--cells 14] [--layers 4] [--T 9.3]``.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys

import numpy as np

from warpanim.scenes.dam_break import KOSHIZUKA_OKA_1996  # noqa: E402

# T = t sqrt(2 g / a), z / a  (Martin & Moyce 1952, n^2 = 2, a = 2.25 in), and Lethe's release shift
from warpanim.scenes.dam_break import MARTIN_MOYCE_1952 as MARTIN_MOYCE  # noqa: E402
from warpanim.scenes.dam_break import MARTIN_MOYCE_TABLE_FRONT as TABLE_FRONT  # noqa: E402
from warpanim.scenes.dam_break import MARTIN_MOYCE_TABLE_HEIGHT as TABLE_HEIGHT  # noqa: E402
from warpanim.scenes.dam_break import RELEASE_SHIFT as GATE_SHIFT  # noqa: E402

# the same case with the smaller column (a = 1.125 in), Martin & Moyce 1952 Fig. 3, as digitised
# in PySPH's db_exp_data.py: the experiment's own scatter between sizes
MARTIN_MOYCE_SMALL = np.array(
    [
        [0.849, 1.245],
        [1.212, 1.443],
        [1.602, 1.884],
        [2.283, 2.689],
        [2.950, 3.728],
        [3.598, 4.528],
        [3.905, 4.999],
        [4.592, 5.841],
        [4.961, 6.271],
        [5.316, 6.717],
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


def run(a: float = 0.05715, cells: int = 14, layers: int = 4, T_end: float = 9.3, kernel: str = "cubic", device="cpu"):
    """Run the dam break (``warpanim.scenes.dam_break.martin_moyce_front``, d = a / cells,
    ``layers`` particles deep); returns ``(T, z/a, H/2a)`` arrays at every step."""
    import warp as wp

    from warpanim.scenes.dam_break import martin_moyce_front

    wp.config.quiet = True
    d = a / cells
    reach = (np.interp(T_end, *MARTIN_MOYCE.T) + 1.5) * a  # the tank outruns the front
    return martin_moyce_front(a, d, layers * d, T_end, reach=reach, kernel=kernel, device=device, column=True)


def compare(T, z, ref=MARTIN_MOYCE, shift: float = 0.0):
    """Relative errors of the simulated front at the reference's times within the run, the
    simulated T shifted by ``shift`` (the release's time origin, see the module docstring)."""
    T = np.asarray(T) + shift
    keep = (ref[:, 0] <= T.max()) & (ref[:, 0] >= T.min())
    Te, ze = ref[keep].T
    zs = np.interp(Te, T, z)
    return Te, ze, zs, (zs - ze) / ze


def best_shift(T, z, ref=MARTIN_MOYCE) -> tuple[float, float]:
    """The time shift (0..0.5 in T) that minimises the largest relative error, and that error."""
    shifts = np.linspace(0.0, 0.5, 501)
    errs = [np.abs(compare(T, z, ref, s)[3]).max() for s in shifts]
    k = int(np.argmin(errs))
    return float(shifts[k]), float(errs[k])


def spread(ref=TABLE_FRONT) -> dict:
    """How far the other experiments' curves lie from ``ref`` at its times (relative, max |.|)."""
    out = {}
    for name, other in (
        ("Martin & Moyce Fig. 3, a = 2.25 in", MARTIN_MOYCE),
        ("Martin & Moyce Fig. 3, a = 1.125 in", MARTIN_MOYCE_SMALL),
        ("Koshizuka & Oka 1996", KOSHIZUKA_OKA_1996),
    ):
        keep = (ref[:, 0] >= other[0, 0]) & (ref[:, 0] <= other[-1, 0])
        e = np.interp(ref[keep, 0], *other.T) / ref[keep, 1] - 1
        out[name] = (float(e.min()), float(e.max()))
    return out


def write_csv(path, T, z, H, who: str):
    """Write ``T, z/a, H/(2a)`` (the run ``who``) to ``path`` atomically; returns the path."""
    from pathlib import Path

    from warpanim.io.atomic import commit, temp_sibling

    path = Path(path)
    tmp = temp_sibling(path)
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["T = t sqrt(2g/a)", f"z/a ({who})", f"H/(2a) ({who})"])
        w.writerows([f"{Ti:.4f}", f"{zi:.4f}", f"{hi:.4f}"] for Ti, zi, hi in zip(T, z, H))
    commit(tmp, path)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=float, default=0.05715, help="column width (m); 2.25 in as the experiment")
    ap.add_argument("--cells", type=int, default=14)
    ap.add_argument("--layers", type=int, default=4)
    ap.add_argument("--T", type=float, default=9.3)
    ap.add_argument("--kernel", default="cubic")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "bench"))
    args = ap.parse_args(argv)
    T, z, H = run(args.a, args.cells, args.layers, args.T, args.kernel)
    tau = T / np.sqrt(2.0)
    os.makedirs(args.out, exist_ok=True)
    from pathlib import Path

    from warpanim.io.atomic import commit, temp_sibling

    csv_path = write_csv(Path(args.out) / "dam_break.csv", T, z, H, "warpanim DFSPH")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax.plot(T, z, "-", label=f"warpanim DFSPH, a/d = {args.cells} (t = 0 at the release)")
    ax.plot(*TABLE_FRONT.T, "D", ms=4, label="Martin & Moyce 1952, Table (a = 2.25 in)")
    ax.plot(*MARTIN_MOYCE.T, "o", ms=4, label="Martin & Moyce 1952, Fig. 3, a = 2.25 in")
    ax.plot(*MARTIN_MOYCE_SMALL.T, "s", mfc="none", label="Martin & Moyce 1952, Fig. 3, a = 1.125 in")
    ax.plot(*KOSHIZUKA_OKA_1996.T, "^", mfc="none", label="Koshizuka & Oka 1996, experiment")
    ax.plot(*KOSHIZUKA_OKA_MPS.T, "x", label="Koshizuka & Oka 1996, MPS simulation")
    peer = Path(args.out) / "dam_break_splishsplash.csv"  # scripts/dam_break_splishsplash.py, if run
    ref = np.loadtxt(peer, delimiter=",", skiprows=1) if peer.exists() else None
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], "--", lw=1, label="SPlisHSPlasH 2.19 DFSPH, same case (its defaults)")
    ax.set_xlim(0, T.max() * 1.02)
    ax.set_ylim(0, z.max() * 1.1)
    ax.set_xlabel("T = t sqrt(2 g / a)")
    ax.set_ylabel("surge front z / a")
    ax.legend(loc="upper left", fontsize=7)
    ax.grid(alpha=0.3)
    bx.plot(tau, H, "-", label="warpanim DFSPH")
    if ref is not None:
        bx.plot(ref[:, 0] / np.sqrt(2.0), ref[:, 2], "--", lw=1, label="SPlisHSPlasH 2.19 DFSPH")
    bx.plot(*TABLE_HEIGHT.T, "D", ms=4, label="Martin & Moyce 1952, Table (a = 2.25 in)")
    bx.set_xlim(0, min(tau.max(), 7.5))
    bx.set_ylim(0, 1.05)
    bx.set_xlabel("tau = t sqrt(g / a)")
    bx.set_ylabel("column height H / (2a)")
    bx.legend(loc="upper right", fontsize=7)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    png = Path(args.out) / "dam_break.png"
    tmp = temp_sibling(png)
    fig.savefig(tmp, dpi=120, format="png")
    commit(tmp, png)

    def worst(e):
        return 100 * float(np.abs(e).max())

    print(f"a/d = {args.cells}, t = 0 at the release (no shift):")
    for name, ref in (
        ("Martin & Moyce, Table (front)", TABLE_FRONT),
        ("Martin & Moyce, Fig. 3 a = 2.25 in", MARTIN_MOYCE),
        ("Martin & Moyce, Fig. 3 a = 1.125 in", MARTIN_MOYCE_SMALL),
        ("Koshizuka & Oka 1996", KOSHIZUKA_OKA_1996),
    ):
        Te, ze, zs, e = compare(T, z, ref)
        print(f"  front vs {name}: max |error| {worst(e):.1f}%  [" + " ".join(f"{100 * x:+.1f}" for x in e) + "]")
        if ref is TABLE_FRONT or ref is MARTIN_MOYCE:
            for Ti, zei, zsi, ei in zip(Te, ze, zs, e):
                print(f"    T = {Ti:.3f}: experiment z/a = {zei:.3f}, warpanim {zsi:.3f} ({100 * ei:+.1f}%)")
    te, he, hs, eh = compare(tau, H, TABLE_HEIGHT)
    early = te <= 1.84
    print(
        f"  column height vs Martin & Moyce, Table: max |error| {worst(eh[early]):.1f}% to tau = 1.84, "
        f"{worst(eh):.1f}% to tau = {te.max():.2f}  [" + " ".join(f"{100 * x:+.1f}" for x in eh) + "]"
    )
    print("the experiments against the table's front (min, max relative difference):")
    for name, (lo, hi) in spread().items():
        print(f"  {name}: {100 * lo:+.1f}% .. {100 * hi:+.1f}%")
    _, _, _, es = compare(T, z, MARTIN_MOYCE, GATE_SHIFT)
    _, _, _, et = compare(T, z, TABLE_FRONT, GATE_SHIFT)
    ehs = np.interp(te[early], tau + GATE_SHIFT / np.sqrt(2.0), H) / he[early] - 1
    sh, e_fit = best_shift(T, z)
    print(
        f"with Lethe's release shift T + {GATE_SHIFT} (not used; see the docstring): front vs Fig. 3 "
        f"{worst(es):.1f}%, vs the table {worst(et):.1f}%; column height to tau = 1.84 {worst(ehs):.1f}% "
        f"(unshifted {worst(eh[early]):.1f}%); best-aligned shift {sh:.3f}: {100 * e_fit:.1f}%"
    )
    _, _, _, err_mps = compare(T, z, KOSHIZUKA_OKA_MPS[1:])
    print(f"against Koshizuka & Oka's MPS simulation: max |difference| {worst(err_mps):.1f}%")
    print(f"wrote {csv_path}, {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
