"""The warpanim command: run, info, scenes, render, and its errors (exit status 2)."""

import subprocess
import sys
import textwrap

import pytest
from pxr import Usd

from warpanim.cli import main


def _run(capsys, *argv):
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_run_writes_a_cache_that_info_and_usd_read_back(tmp_path, capsys):
    out = tmp_path / "f.usdc"
    rc, text, _ = _run(
        capsys,
        "run",
        "fountain",
        "--frames",
        "4",
        "--fps",
        "30",
        "--substeps",
        "2",
        "--device",
        "cpu",
        "--out",
        str(out),
        "--set",
        "rate=500",
        "--no-progress",
    )
    assert rc == 0 and out.exists()
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == 30 and stage.GetEndTimeCode() == 3
    pts = stage.GetPrimAtPath("/World/Fountain").GetAttribute("points")
    assert len(pts.Get(3)) == int(500 * 3 / 30)  # rate=500 took effect
    rc, text, _ = _run(capsys, "info", str(out), "--tree")
    assert rc == 0
    assert "/World/Fountain  [Points]  points 50 (at 3), 4 time samples" in text
    assert "/World/Ground  [Mesh]  points 4, faces 1" in text
    assert "time codes 0..3 at 30 per second" in text


def test_scenes_lists_fountain_and_orbits(capsys):
    rc, text, _ = _run(capsys, "scenes")
    names = [line.split()[0] for line in text.splitlines()]
    assert rc == 0 and {"fountain", "orbits"} <= set(names)


DROP_SCENE = textwrap.dedent(
    """
    import dataclasses
    import warpanim as wa
    from warpanim.scene import Scene, SceneConfig

    @dataclasses.dataclass
    class Config(SceneConfig):
        height: float = 2.0
        speed: float = 0.0

    class Drop(Scene):
        def __init__(self, cfg):
            super().__init__(cfg)
            self.sys = wa.ParticleSystem([[0, cfg.height, 0]], [[cfg.speed, 0, 0]], device=cfg.device)
            self.sys.add_force(wa.Gravity())
        def define(self, cache):
            self.tr = cache.points("/World/Drop")
        def advance(self, frame):
            self.sys.advance(self.frame_dt, self.cfg.substeps)
        def write(self, cache, frame):
            self.tr.write(frame, self.sys.positions())

    def build(cfg):
        return Drop(cfg)
    """
)


def test_run_accepts_a_scene_file_path(tmp_path, capsys):
    scene = tmp_path / "drop.py"
    scene.write_text(DROP_SCENE)
    out = tmp_path / "drop.usda"
    rc, _, _ = _run(capsys, "run", str(scene), "--frames", "3", "--out", str(out), "--set", "height=5", "--no-progress")
    assert rc == 0
    stage = Usd.Stage.Open(str(out))
    y = stage.GetPrimAtPath("/World/Drop").GetAttribute("points").Get(0)[0][1]
    assert y == 5.0


def test_blow_up_exits_1_names_frame_and_step_and_leaves_only_a_partial(tmp_path, capsys):
    scene = tmp_path / "drop.py"
    scene.write_text(DROP_SCENE)
    out = tmp_path / "o.usdc"
    # 3e38 m/s at 1/48 s a step: x = k 6.25e36 passes float32's 3.4028e38 at k = 55 (step 54, frame 28)
    rc, _, err = _run(
        capsys,
        "run",
        str(scene),
        "--frames",
        "40",
        "--substeps",
        "2",
        "--out",
        str(out),
        "--set",
        "speed=3e38",
        "--no-progress",
    )
    assert rc == 1
    assert "frame 28: simulation went non-finite at step 54: particle 0" in err
    assert not out.exists()
    stage = Usd.Stage.Open(str(tmp_path / "o.partial.usdc"))
    assert stage.GetRootLayer().customLayerData["warpanim:partial"]
    attr = stage.GetPrimAtPath("/World/Drop").GetAttribute("points")
    assert attr.GetTimeSamples() == list(range(28))  # frames 0..27, all finite
    assert all(abs(attr.Get(f)[0][0]) < 3.5e38 for f in range(28))


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["run", "nosuchscene"], "unknown scene 'nosuchscene'"),
        (["run", "fountain", "--frames", "0"], "--frames: must be >= 1"),
        (["run", "fountain", "--frames", "ten"], "--frames: expected an integer"),
        (["run", "fountain", "--set", "gravity=3"], "--set gravity: unknown setting"),
        (["run", "fountain", "--set", "rate=fast"], "--set rate=fast: expected float"),
        (["run", "fountain", "--set", "rate"], "--set rate: expected key=value"),
        (["run", "fountain", "--device", "tpu"], "expected cpu, cuda or cuda:N"),
        (["render", "missing.usdc", "--out", "x.png"], "missing.usdc"),
        (["render", "missing.usdc", "--out", "x.gif"], "use .png or .mp4"),
        (["info", "missing.usdc"], "missing.usdc: no such file"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_get_one_line_and_exit_status_2(capsys, argv, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, *argv)
    assert rc == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1


def test_console_script_runs_as_a_module():
    r = subprocess.run([sys.executable, "-m", "warpanim.cli", "scenes"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "fountain" in r.stdout


def test_version_prints_the_installed_package_version(capsys):
    from importlib.metadata import version

    rc, text, _ = _run(capsys, "--version")
    assert rc == 0 and text.strip() == f"warpanim {version('warpanim')}"


def test_run_scene_help_lists_every_setting_with_type_default_unit_and_meaning(capsys):
    import dataclasses

    from warpanim.scenes.fountain import Config

    rc, text, _ = _run(capsys, "run", "fountain", "--help")
    assert rc == 0
    rows = {line.split()[0]: line for line in text.split("scene settings", 1)[1].splitlines()[2:] if line[:1].strip()}
    assert set(rows) == {f.name for f in dataclasses.fields(Config)}
    assert rows["speed"].split()[:4] == ["speed", "float", "7", "m/s"]
    assert "launch speed at the nozzle" in rows["speed"]
    assert rows["gust_start"].split()[3] == "s"
    for flag in ("--frames", "--fps", "--substeps", "--device"):  # each shared flag has its help text
        line = next(line for line in text.splitlines() if line.strip().startswith(flag))
        assert len(line.split()) > 2, line


def test_run_scene_help_shows_ranges_from_field_metadata(capsys):
    rc, text, _ = _run(capsys, "run", "capes", "--help")
    row = next(line for line in text.splitlines() if line.startswith("nx "))
    assert rc == 0 and "2..64" in row
    row = next(line for line in text.splitlines() if line.startswith("speed "))
    assert "0..12" in row and "m/s" in row and "mean running speed" in row


def test_scenes_prints_each_description_whole(capsys):
    import importlib

    from warpanim.scene import scene_names

    rc, text, _ = _run(capsys, "scenes")
    assert rc == 0
    flat = " ".join(text.split())
    for name in scene_names():
        doc = importlib.import_module(f"warpanim.scenes.{name}").__doc__.strip().split("\n\n")[0]
        assert f"{name} {' '.join(doc.split())}" in flat


def test_info_summarises_a_large_file_and_tree_lists_every_prim(tmp_path, capsys):
    from pxr import UsdGeom

    path = tmp_path / "many.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/World")
    for i in range(300):
        UsdGeom.Points.Define(stage, f"/World/P{i}").GetPointsAttr().Set([(0, 0, 0)] * (i + 1))
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(9)
    stage.Save()
    rc, text, _ = _run(capsys, "info", str(path))
    assert rc == 0
    assert len(text.splitlines()) < 20
    assert "301 prims: 300 Points, 1 Xform" in text
    assert "time codes 0..9" in text
    assert text.splitlines()[5].strip().startswith("/World/P299  [Points]  points 300")  # largest first
    rc, tree, _ = _run(capsys, "info", str(path), "--tree")
    assert rc == 0 and sum("[Points]" in line for line in tree.splitlines()) == 300
    rc, top, _ = _run(capsys, "info", str(path), "--tree", "1")
    assert rc == 0 and "/World  [Xform]" in top and "/World/P0" not in top


def test_sweep_asking_for_gpus_where_none_exist_fails_at_once_with_one_line(tmp_path, capsys, monkeypatch):
    import glob
    import time

    monkeypatch.setattr(glob, "glob", lambda pattern: [])  # no /dev/nvidiaN: no GPU on this machine
    t0 = time.perf_counter()
    rc, _, err = _run(
        capsys,
        "sweep",
        "fountain",
        "--param",
        "rate=10,20",
        "--out",
        str(tmp_path / "s"),
        "--backend",
        "ray",
        "--gpus-per-job",
        "0.25",
        "--no-progress",
    )
    assert rc == 2 and time.perf_counter() - t0 < 10
    assert len(err.strip().splitlines()) == 1 and "--gpus-per-job 0.25: this machine has no CUDA GPU" in err
    assert not (tmp_path / "s").exists()


def test_sweep_asking_a_ray_cluster_for_more_gpus_than_it_has_fails_before_any_job(tmp_path, capsys, monkeypatch):
    import types

    calls = []
    fake = types.SimpleNamespace(
        init=lambda **kw: calls.append(("init", kw.get("address"))),
        is_initialized=lambda: False,
        cluster_resources=lambda: {"CPU": 8.0},  # a cluster without GPUs
        remote=lambda fn: calls.append("remote") or fn,
        shutdown=lambda: calls.append("shutdown"),
    )
    monkeypatch.setitem(sys.modules, "ray", fake)
    rc, _, err = _run(
        capsys,
        "sweep",
        "fountain",
        "--param",
        "rate=10,20",
        "--out",
        str(tmp_path / "s"),
        "--backend",
        "ray",
        "--address",
        "ray://head:10001",
        "--gpus-per-job",
        "0.5",
        "--no-progress",
    )
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "--gpus-per-job 0.5: the Ray cluster has 0 GPUs" in err
    assert calls == [("init", "ray://head:10001")]  # connected, asked, and no task was made
