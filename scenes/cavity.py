"""Lid-driven cavity (2D): the unit square, no-slip walls, the lid moving at 1 m/s along +x.

Runs the grid fluid (MAC grid, MacCormack advection, implicit viscosity
``nu = 1 / reynolds``, PCG projection) until the flow is steady (the largest
change of any face velocity over a frame, per second, below ``steady_tol``) or
``t_max`` s. Writes the speed and vorticity each frame as a ``UsdVol.Volume``
(dense grid, :mod:`warpanim.io.usd_volume`), and beside the USD file:

- ``cavity_u.csv`` (``y,u``): u along the vertical centreline x = 0.5, y from 0 to 1;
- ``cavity_v.csv`` (``x,v``): v along the horizontal centreline y = 0.5;
- ``cavity_profile.png``: both profiles, with Ghia, Ghia & Shin (1982) where tabulated.

    warpanim run cavity --set reynolds=100 --set n=64 --out out/cavity.usdc
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from warpanim.errors import ConfigError
from warpanim.io.atomic import commit, temp_sibling
from warpanim.scene import Scene, SceneConfig
from warpanim.sim.grid.solver import GridSolver
from warpanim.sim.grid.system import make_grid_fluid

# Ghia, Ghia & Shin, J. Comput. Phys. 48 (1982) 387-411, Tables I and II (129 x 129 grid).
GHIA_Y = np.array(
    [
        0.0,
        0.0547,
        0.0625,
        0.0703,
        0.1016,
        0.1719,
        0.2813,
        0.4531,
        0.5,
        0.6172,
        0.7344,
        0.8516,
        0.9531,
        0.9609,
        0.9688,
        0.9766,
        1.0,
    ]
)
GHIA_U = {
    100: np.array(
        [
            0.0,
            -0.03717,
            -0.04192,
            -0.04775,
            -0.06434,
            -0.10150,
            -0.15662,
            -0.21090,
            -0.20581,
            -0.13641,
            0.00332,
            0.23151,
            0.68717,
            0.73722,
            0.78871,
            0.84123,
            1.0,
        ]
    ),
    1000: np.array(
        [
            0.0,
            -0.18109,
            -0.20196,
            -0.22220,
            -0.29730,
            -0.38289,
            -0.27805,
            -0.10648,
            -0.06080,
            0.05702,
            0.18719,
            0.33304,
            0.46604,
            0.51117,
            0.57492,
            0.65928,
            1.0,
        ]
    ),
}
GHIA_X = np.array(
    [
        0.0,
        0.0625,
        0.0703,
        0.0781,
        0.0938,
        0.1563,
        0.2266,
        0.2344,
        0.5,
        0.8047,
        0.8594,
        0.9063,
        0.9453,
        0.9531,
        0.9609,
        0.9688,
        1.0,
    ]
)
GHIA_V = {
    100: np.array(
        [
            0.0,
            0.09233,
            0.10091,
            0.10890,
            0.12317,
            0.16077,
            0.17507,
            0.17527,
            0.05454,
            -0.24533,
            -0.22445,
            -0.16914,
            -0.10313,
            -0.08864,
            -0.07391,
            -0.05906,
            0.0,
        ]
    ),
    1000: np.array(
        [
            0.0,
            0.27485,
            0.29012,
            0.30353,
            0.32627,
            0.37095,
            0.33075,
            0.32235,
            0.02526,
            -0.31966,
            -0.42665,
            -0.51550,
            -0.39188,
            -0.33714,
            -0.27669,
            -0.21388,
            0.0,
        ]
    ),
}


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 40
    fps: float = 2.0  # each frame is 0.5 s of flow
    substeps: int = 0  # 0: from the CFL number
    reynolds: float = 100.0  # Reynolds number (lid speed 1 m/s, side 1 m: viscosity 1/Re)
    n: int = 64  # cells per side
    cfl: float = 0.5  # CFL number: with substeps 0, a step is cfl cells of lid travel
    steady_tol: float = 1e-4  # steady when the velocity changes less than this in a frame
    t_max: float = 200.0  # stop here if not steady yet, s
    tol: float = 1e-5  # pressure solve's relative residual


def centreline_u(u: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """u along x = 0.5 from the MAC x faces (``u [n+1, n]``), with the walls' values added."""
    xi = 0.5 * n  # face index of x = 0.5
    i0 = int(math.floor(xi))
    f = xi - i0
    col = (1 - f) * u[i0] + f * u[min(i0 + 1, n)]
    y = np.concatenate([[0.0], (np.arange(n) + 0.5) / n, [1.0]])
    return y, np.concatenate([[0.0], col, [1.0]])


def centreline_v(v: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """v along y = 0.5 from the MAC y faces (``v [n, n+1]``), with the walls' zeros added."""
    yi = 0.5 * n
    j0 = int(math.floor(yi))
    f = yi - j0
    row = (1 - f) * v[:, j0] + f * v[:, min(j0 + 1, n)]
    x = np.concatenate([[0.0], (np.arange(n) + 0.5) / n, [1.0]])
    return x, np.concatenate([[0.0], row, [0.0]])


def _write_csv(path: Path, header: str, a: np.ndarray, b: np.ndarray) -> None:
    tmp = temp_sibling(path)
    np.savetxt(tmp, np.column_stack([a, b]), delimiter=",", header=header, comments="", fmt="%.6f")
    commit(tmp, path)


class Cavity(Scene):
    name = "cavity"

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        if cfg.n < 8:
            raise ConfigError(f"n: the cavity needs at least 8 cells a side, got {cfg.n}")
        if not cfg.reynolds > 0:
            raise ConfigError(f"reynolds: must be > 0, got {cfg.reynolds}")
        n = cfg.n
        self.dx = 1.0 / n
        self.system = make_grid_fluid(
            (n, n),
            self.dx,
            solver=GridSolver(viscosity=1.0 / cfg.reynolds, tol=cfg.tol),
            boundary="no-slip",
            wall_velocity={"+y": (1.0, 0.0, 0.0)},
            device=cfg.device,
        )
        self.substeps = cfg.substeps or max(1, math.ceil(self.frame_dt / (cfg.cfl * self.dx)))
        self.steady = False
        self.change = math.inf
        self.out_dir = None

    def _frame(self) -> float:
        s = self.system.state
        u0, v0 = s.u.numpy().copy(), s.v.numpy().copy()  # numpy() is a view on the CPU
        self.system.advance(self.frame_dt, self.substeps)
        du = max(np.abs(s.u.numpy() - u0).max(), np.abs(s.v.numpy() - v0).max())
        self.change = du / self.frame_dt
        self.steady = self.change < self.cfg.steady_tol
        return self.change

    def define(self, cache) -> None:
        self.out_dir = Path(cache.path).parent
        self.volume = cache.volume("/World/Cavity", (self.cfg.n, self.cfg.n, 1), self.dx, fields=("speed", "vorticity"))

    def advance(self, frame: int) -> None:
        if not self.steady:
            self._frame()

    def run_to_steady(self) -> None:
        """Keep stepping (frames of ``1 / fps`` s) until steady or ``t_max``."""
        while not self.steady and self.system.time < self.cfg.t_max:
            self._frame()

    def fields(self):
        s = self.system.state
        u, v = s.u.numpy()[:, :, 0], s.v.numpy()[:, :, 0]
        uc, vc = 0.5 * (u[1:] + u[:-1]), 0.5 * (v[:, 1:] + v[:, :-1])
        speed = np.hypot(uc, vc)
        vort = np.gradient(vc, self.dx, axis=0) - np.gradient(uc, self.dx, axis=1)
        return u, v, speed, vort

    def write(self, cache, frame: int) -> None:
        if frame == self.cfg.frames - 1:
            self.run_to_steady()  # the last frame (and the CSVs) hold the steady flow
        u, v, speed, vort = self.fields()
        self.volume.write(frame, speed=speed[:, :, None], vorticity=vort[:, :, None])
        if frame == self.cfg.frames - 1:
            self.write_profiles(self.out_dir or Path(cache.path).parent, u, v)

    def write_profiles(self, out: Path, u=None, v=None) -> None:
        if u is None:
            u, v, _, _ = self.fields()
        n = self.cfg.n
        y, uc = centreline_u(u, n)
        x, vc = centreline_v(v, n)
        out.mkdir(parents=True, exist_ok=True)
        _write_csv(out / "cavity_u.csv", "y,u", y, uc)
        _write_csv(out / "cavity_v.csv", "x,v", x, vc)
        self.plot(out / "cavity_profile.png", y, uc, x, vc)
        state = "steady" if self.steady else f"NOT steady (change {self.change:.2e}/s)"
        print(
            f"cavity Re={self.cfg.reynolds:g} n={n}: {state} at t={self.system.time:.1f} s; "
            f"wrote {out / 'cavity_u.csv'}, {out / 'cavity_v.csv'}"
        )

    def plot(self, path: Path, y, uc, x, vc) -> None:
        os.environ.setdefault("MPLBACKEND", "Agg")
        import matplotlib.pyplot as plt

        re = int(round(self.cfg.reynolds))
        fig, ax = plt.subplots(1, 2, figsize=(9, 4))
        ax[0].plot(uc, y, "-", label=f"warpanim {self.cfg.n}x{self.cfg.n}")
        ax[1].plot(x, vc, "-", label=f"warpanim {self.cfg.n}x{self.cfg.n}")
        if re in GHIA_U and abs(self.cfg.reynolds - re) < 1e-9:
            ax[0].plot(GHIA_U[re], GHIA_Y, "ko", ms=4, label="Ghia et al. 1982")
            ax[1].plot(GHIA_X, GHIA_V[re], "ko", ms=4, label="Ghia et al. 1982")
        ax[0].set(xlabel="u (x = 0.5)", ylabel="y", title=f"Re = {self.cfg.reynolds:g}")
        ax[1].set(xlabel="x", ylabel="v (y = 0.5)")
        for a in ax:
            a.grid(alpha=0.3)
            a.legend(fontsize=8)
        fig.tight_layout()
        tmp = temp_sibling(path)
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        commit(tmp, path)


def build(cfg: Config) -> Cavity:
    return Cavity(cfg)
