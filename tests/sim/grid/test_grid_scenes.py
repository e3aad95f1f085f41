"""Grid-fluid scenes: the lid-driven cavity against Ghia, Ghia & Shin (1982) through the
command-line interface outside checks use, and the smoke scenes end to end."""

import csv

import numpy as np

from warpanim.cli import main
from warpanim.scene import load_scene_module


def _read(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_cavity_at_re_100_matches_ghia_within_1_5_percent_of_the_lid_speed(tmp_path, capsys):
    # Ghia's 129x129 profiles are converged to about 1e-3; ours at 32x32 carries an O(dx^2)
    # error of a few 1e-3 (measured 6.4e-3 in u, 4.1e-3 in v). 0.015 (1.5 % of the lid speed)
    # leaves room for that and fails on any real defect: a lid half a cell off, a missing
    # viscous ghost, or an unsteady flow, each move the profile by 0.03 or more.
    out = tmp_path / "cavity.usdc"
    assert main(["run", "cavity", "--set", "reynolds=100", "--set", "n=32", "--out", str(out), "--no-progress"]) == 0
    assert "steady" in capsys.readouterr().out and out.exists()
    mod = load_scene_module("cavity")
    head_u, u = _read(tmp_path / "cavity_u.csv")
    head_v, v = _read(tmp_path / "cavity_v.csv")
    assert head_u == ["y", "u"] and head_v == ["x", "v"]
    assert u[0, 0] == 0.0 and u[-1, 0] == 1.0 and u[-1, 1] == 1.0  # y from 0 to 1, the lid at 1
    assert np.all(np.diff(u[:, 0]) > 0) and np.all(np.diff(v[:, 0]) > 0)
    err_u = np.abs(np.interp(mod.GHIA_Y, u[:, 0], u[:, 1]) - mod.GHIA_U[100]).max()
    err_v = np.abs(np.interp(mod.GHIA_X, v[:, 0], v[:, 1]) - mod.GHIA_V[100]).max()
    assert err_u < 0.015 and err_v < 0.015, (err_u, err_v)
    assert (tmp_path / "cavity_profile.png").stat().st_size > 10_000


def test_smoke2d_runs_and_renders_a_video_and_a_slice(tmp_path):
    out = tmp_path / "smoke2d.usdc"
    args = ["run", "smoke2d", "--frames", "6", "--set", "nx=32", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    assert main(["render", str(out), "--out", str(tmp_path / "s.mp4"), "--size", "128x128"]) == 0
    assert main(["render", str(out), "--out", str(tmp_path / "s.png"), "--size", "128x128"]) == 0
    assert (tmp_path / "s.mp4").stat().st_size > 1000
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "s.png")
    assert img.shape == (128, 64, 3) and img.max() > 200  # 32x64 cells at 2 px, a bright plume


def test_smoke_around_a_sphere_writes_volume_isosurface_and_points(tmp_path):
    from pxr import Usd, UsdGeom

    from warpanim.io.usd_volume import read_volume
    from warpanim.render.volume import volume_frame

    mod = load_scene_module("smoke")
    sc = mod.build(mod.Config(device="cpu", n=16, frames=8, iso=0.1, flag=True))
    from warpanim.scene import run_scene

    path = run_scene(sc, tmp_path / "smoke.usdc")
    stage = Usd.Stage.Open(str(path))
    v = read_volume(stage, "/World/Smoke", 7)
    assert v["dims"] == (16, 32, 16) and set(v["fields"]) == {"density", "temperature"}
    rho = v["fields"]["density"]
    assert rho.max() > 0.5 and np.all(rho[sc.system.state.solid.numpy() == 1] < 0.05)  # none inside the sphere
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/SmokeSurface"))
    assert len(mesh.GetPointsAttr().Get(7)) > 50
    assert len(UsdGeom.Points(stage.GetPrimAtPath("/World/SmokePoints")).GetPointsAttr().Get(7)) > 20
    flag = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Flag")).GetPointsAttr()
    assert len(flag.Get(7)) == 8 * 12 and np.all(np.isfinite(np.asarray(flag.Get(7))))
    img = volume_frame(stage, "/World/Smoke", 7, size=(64, 48), device="cpu")
    assert img.shape == (48, 64, 3) and img.max() > img[0, 0].max() + 40  # smoke brighter than the background
