"""The command's promises: every bad input is one line and exit 2, checked before
anything is written; no NaN reaches a file; no signal leaves debris. One test per class of failure,
each asserting the exit status, that the message is one line naming the culprit, and what is
(not) left on disk."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd

from warpanim.cli import main
from warpanim.errors import Interrupted, ParseError, SimulationError, ValidationError
from warpanim.io.usd_cache import StaleFileWarning, UsdCache


def _run(capsys, *argv):
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def _lines(err: str) -> list[str]:
    """stderr lines of warpanim's own (Warp prints a CUDA-driver notice on machines without one)."""
    return [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("Warp CUDA warning")]


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _one_line_exit_2(capsys, needle, *argv):
    rc, _, err = _run(capsys, *argv)
    lines = _lines(err)
    assert rc == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("warpanim: error: ") and needle in lines[0], lines[0]
    return lines[0]


# -- bad settings: refused before the cache (or anything) is opened ---------------------------------
@pytest.mark.parametrize(
    "extra,needle",
    [
        (["--set", "rate=nan"], "rate=nan: must be a finite number"),
        (["--set", "rate=inf"], "rate=inf: must be a finite number"),
        (["--set", "lifetime=nan"], "lifetime=nan: must be a finite number"),
        (["--set", "radius=1e39"], "radius=1e+39: overflows float32"),
        (["--set", "fps=nan"], "fps=nan: must be a finite number"),
        (["--fps", "inf"], "--fps: must be a finite number"),
        (["--set", "fps=-24"], "fps=-24.0: must be > 0"),
        (["--set", "substeps=0"], "substeps=0: must be >= 1"),
        (["--substeps", "1000000000"], "substeps=1000000000: more than the budget max_substeps=4096"),
        (["--set", "seed=-3"], "seed=-3: must be >= 0"),
        (["--set", "frames=2.5"], "--set frames=2.5: expected int"),
        (["--set", "device=tpu"], "device='tpu': expected cpu, cuda or cuda:N"),
        (["--device", "cuda:99"], "cuda:99: this machine has"),
        (["--device", "cudax"], "expected cpu, cuda or cuda:N"),
    ],
)
def test_bad_settings_are_one_line_exit_2_and_leave_nothing_on_disk(capsys, tmp_path, extra, needle):
    out = tmp_path / "f.usdc"
    _one_line_exit_2(capsys, needle, "run", "fountain", "--frames", "3", "--out", out, "--no-progress", *extra)
    assert _listing(tmp_path) == []  # no cache, no .partial, no temporary file


SCENE = textwrap.dedent(
    """
    import dataclasses
    import warpanim as wa
    from warpanim.scene import Scene, SceneConfig

    @dataclasses.dataclass
    class Config(SceneConfig):
        height: float = 2.0
        start: tuple[float, float, float] = (0.0, 0.0, 0.0)
        count: int = dataclasses.field(default=4, metadata={"min": 1, "max": 64})
        shape: str = dataclasses.field(default="ball", metadata={"choices": ("ball", "box")})
        bug: bool = False

    class Drop(Scene):
        def __init__(self, cfg):
            super().__init__(cfg)
            if cfg.bug:
                1 / 0
            self.sys = wa.ParticleSystem([[0, cfg.height, 0]], [[0, 0, 0]], device=cfg.device)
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


@pytest.mark.parametrize(
    "setting,needle",
    [
        ("height=nan", "--set height=nan: must be a finite number"),
        ("start=0,inf,0", "--set start[1]=inf: must be a finite number"),
        ("start=0,1", "--set start=(0.0, 1.0): expected 3 values, got 2"),
        ("count=0", "--set count=0: must be >= 1"),
        ("count=65", "--set count=65: must be <= 64"),
        ("shape=cone", "--set shape='cone': expected one of ball, box"),
        ("bug=maybe", "--set bug=maybe: expected bool (true or false)"),
    ],
)
def test_a_new_scenes_config_fields_are_checked_by_their_annotations(capsys, tmp_path, setting, needle):
    scene = tmp_path / "drop.py"
    scene.write_text(SCENE)
    out = tmp_path / "out" / "d.usdc"
    _one_line_exit_2(capsys, needle, "run", scene, "--frames", "2", "--out", out, "--no-progress", "--set", setting)
    assert _listing(tmp_path) == ["drop.py"]


def test_a_bug_in_a_scene_is_a_traceback_with_a_request_to_report_it_exit_3(capsys, tmp_path):
    scene = tmp_path / "drop.py"
    scene.write_text(SCENE)
    rc, _, err = _run(capsys, "run", scene, "--frames", "2", "--out", tmp_path / "d.usdc", "--set", "bug=true")
    assert rc == 3
    assert "Traceback" in err and "ZeroDivisionError" in err
    assert _lines(err)[-1].startswith("warpanim: internal error") and "please report it" in _lines(err)[-1]
    assert _listing(tmp_path) == ["drop.py"]


# -- output paths: refused before the run -------------------------------------------------------------
def test_output_under_a_file_is_refused_before_the_run(capsys, tmp_path):
    (tmp_path / "afile").write_text("x")
    _one_line_exit_2(
        capsys, "afile is a file, not a folder", "run", "fountain", "--frames", "2", "--out", tmp_path / "afile/a.usdc"
    )
    assert _listing(tmp_path) == ["afile"]


def test_output_that_is_a_directory_is_refused_before_the_run_and_strands_nothing(capsys, tmp_path):
    (tmp_path / "d.usdc").mkdir()
    _one_line_exit_2(capsys, "d.usdc: is a directory", "run", "fountain", "--frames", "2", "--out", tmp_path / "d.usdc")
    assert _listing(tmp_path) == ["d.usdc"]


def test_output_under_proc_is_refused_in_one_line():
    if not Path("/proc").is_dir():
        pytest.skip("no /proc on this system")
    r = subprocess.run(
        [sys.executable, "-m", "warpanim.cli", "run", "fountain", "--frames", "2", "--out", "/proc/warpanim.usdc"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = _lines(r.stderr)
    assert r.returncode == 2 and len(lines) == 1 and "cannot write in /proc" in lines[0], r.stderr


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes into read-only folders")
def test_output_in_a_read_only_folder_is_refused(capsys, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _one_line_exit_2(capsys, "cannot write in", "run", "fountain", "--frames", "2", "--out", ro / "a.usdc")
        assert _listing(ro) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["convert", "X.skel", "--out", "{t}/afile/x.usdc"], "afile is a file, not a folder"),
        (["render", "{t}/ok.usda", "--out", "{t}/d.png"], "d.png: is a directory"),
        (["render", "{t}/ok.usda", "--out", "{t}/x.gif"], "unknown extension '.gif'"),
    ],
)
def test_render_and_convert_check_their_output_first(capsys, tmp_path, argv, needle):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "d.png").mkdir()
    (tmp_path / "ok.usda").write_text("#usda 1.0\n")
    _one_line_exit_2(capsys, needle, *[a.format(t=tmp_path) for a in argv])


# -- reading files USD cannot read ----------------------------------------------------------------------
@pytest.mark.parametrize("cmd", ["info", "render"])
@pytest.mark.parametrize(
    "kind,needle",
    [
        ("text", "not a USD file"),
        ("skel", "not a USD file"),
        ("truncated", "USD cannot read it"),
        ("garbage", "USD cannot read it"),
        ("folder", "is a directory"),
    ],
)
def test_info_and_render_refuse_non_usd_and_truncated_files_in_one_line(capsys, tmp_path, cmd, kind, needle):
    good = tmp_path / "good.usdc"
    with UsdCache(good) as cache:
        cache.points("/World/P").write(0, np.zeros((50, 3)))
        cache.end_frame(0)
    path = {
        "text": tmp_path / "notes.txt",
        "skel": tmp_path / "a.skel",
        "truncated": tmp_path / "cut.usdc",
        "garbage": tmp_path / "junk.usda",
        "folder": tmp_path / "dir.usdc",
    }[kind]
    if kind == "truncated":
        path.write_bytes(good.read_bytes()[: good.stat().st_size // 3])
    elif kind == "folder":
        path.mkdir()
    else:
        path.write_text("balljoint root { offset 0 0 0 }\n")
    extra = ["--out", tmp_path / "x.png"] if cmd == "render" else []
    _one_line_exit_2(capsys, needle, cmd, path, *extra)
    assert not (tmp_path / "x.png").exists()


# -- course files: non-finite counts, deep nesting, BOM, folders -------------------------------------------
TUBE_SKEL = """balljoint shoulder {
\toffset 0 0.5 0
\tpose 0 0 0
\tballjoint elbow {
\t\toffset 0 -0.5 0
\t\tpose 0 0 1
\t}
}
"""
TUBE_SKIN = """positions 3 {
0 0 0
1 0 0
0 1 0
}
skinweights 3 {
1 0 1
1 1 1
2 0 0.5 1 0.5
}
triangles 1 {
0 1 2
}
bindings 2 {
matrix { 1 0 0 0 1 0 0 0 1 0 -0.5 0 }
matrix { 1 0 0 0 1 0 0 0 1 0 0 0 }
}
"""
ANIM = """animation {
\trange 0 1
\tnumchannels 1
\tchannel {
\t\textrapolate constant constant
\t\tkeys 1 {
\t\t\t0 0 smooth smooth
\t\t}
\t}
}
"""


@pytest.mark.parametrize(
    "name,text,needle",
    [
        ("bad.skin", TUBE_SKIN.replace("positions 3", "positions nan"), "bad.skin:1: expected a count after positions"),
        ("bad.skin", TUBE_SKIN.replace("positions 3", "positions inf"), "bad.skin:1: expected a count after positions"),
        ("bad.skin", TUBE_SKIN.replace("triangles 1", "triangles -4"), "bad.skin:11: expected a count after triangles"),
        ("bad.skin", TUBE_SKIN.replace("2 0 0.5 1 0.5", "2 0 0.5 1e300 0.5"), "bad.skin:9: expected a joint index"),
        ("bad.skel", TUBE_SKEL.replace("pose 0 0 1", "pose nan 0 1"), "bad.skel:6: expected a number after pose"),
        (
            "bad.skel",
            TUBE_SKEL.replace("offset 0 -0.5 0", "offset 1e39 0 0"),
            "bad.skel:5: expected a number after offset",
        ),
        (
            "bad.skel",
            TUBE_SKEL.replace("offset 0 -0.5 0", "offset 0 inf 0"),
            "bad.skel:5: expected a number after offset",
        ),
        ("deep.skel", "balljoint a {\n" * 5000 + "}\n" * 5000, "deep.skel:257: joints nested more than 256 levels"),
        ("bad.anim", ANIM.replace("numchannels 1", "numchannels nan"), "bad.anim:3: expected a channel count"),
        ("bad.anim", ANIM.replace("0 0 smooth", "1e39 0 smooth"), "bad.anim:7: expected a key time"),
    ],
)
def test_bad_course_files_name_file_and_line_in_one_line(capsys, tmp_path, name, text, needle):
    (tmp_path / "ok.skel").write_text(TUBE_SKEL)
    (tmp_path / "ok.skin").write_text(TUBE_SKIN)
    (tmp_path / name).write_text(text)
    files = {
        ".skel": [name],
        ".skin": ["ok.skel", name],
        ".anim": ["ok.skel", name],
    }[Path(name).suffix]
    out = tmp_path / "o.usda"
    line = _one_line_exit_2(capsys, needle, "convert", *[tmp_path / f for f in files], "--out", out)
    assert str(tmp_path / name) in line
    assert not out.exists() and not list(tmp_path.glob(".o.tmp-*"))


def test_a_folder_given_as_a_course_file_is_a_parse_error_naming_it(tmp_path):
    from warpanim.io.cse169 import read_skel

    (tmp_path / "x.skel").mkdir()
    with pytest.raises(ParseError, match=r"x\.skel:0: is a directory"):
        read_skel(tmp_path / "x.skel", device="cpu")


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    from warpanim.io.cse169 import read_anim, read_skel, read_skin

    (tmp_path / "b.skel").write_bytes(b"\xef\xbb\xbf" + TUBE_SKEL.encode())
    (tmp_path / "b.skin").write_bytes(b"\xef\xbb\xbf" + TUBE_SKIN.encode())
    (tmp_path / "b.anim").write_bytes(b"\xef\xbb\xbf" + ANIM.encode())
    skel = read_skel(tmp_path / "b.skel", device="cpu")
    assert skel.num_joints == 2 and skel.num_dofs == 9
    assert read_skin(tmp_path / "b.skin", skel).num_vertices == 3
    assert read_anim(tmp_path / "b.anim", device="cpu").num_channels == 1


# -- checks that used to come too late -----------------------------------------------------------------------
@pytest.mark.parametrize("bad", [0, 0.5, -2, math.nan, True, "4"])
def test_advance_refuses_substeps_that_are_not_a_positive_integer(bad):
    import warpanim as wa

    ps = wa.ParticleSystem([[0.0, 1.0, 0.0]], [[0.0, 0.0, 0.0]], device="cpu")
    with pytest.raises(ValidationError, match="substeps"):
        ps.advance(1 / 24, substeps=bad)
    ps.advance(1 / 24, substeps=np.int64(2))
    assert ps.step_count == 2


def test_clip_evaluate_refuses_times_beyond_float32():
    from warpanim.anim.channel import Channel
    from warpanim.anim.clip import Clip

    clip = Clip([Channel([(0.0, 1.0, "linear", "linear"), (1.0, 3.0, "linear", "linear")])], device="cpu")
    assert clip.evaluate([0.5])[0, 0] == pytest.approx(2.0)
    for t in (1e39, math.nan, -math.inf):
        with pytest.raises(ValidationError, match="times"):
            clip.evaluate([0.0, t])


def test_skin_deform_refuses_non_finite_matrices(tmp_path):
    from warpanim.io.cse169 import read_skel, read_skin

    (tmp_path / "a.skel").write_text(TUBE_SKEL)
    (tmp_path / "a.skin").write_text(TUBE_SKIN)
    skel = read_skel(tmp_path / "a.skel", device="cpu")
    skin = read_skin(tmp_path / "a.skin", skel)
    world = np.tile(np.eye(4, dtype=np.float32), (2, 1, 1))
    pts, _ = skin.deform(world)
    assert np.isfinite(pts).all()
    world[1, 0, 3] = np.nan
    with pytest.raises(ValidationError, match=r"world\[0, 1\]: matrix of joint 1 is not finite"):
        skin.deform(world)
    big = np.tile(np.eye(4), (2, 1, 1))
    big[0, 1, 3] = 1e39  # finite in float64, overflows the float32 device copy
    with pytest.raises(ValidationError, match=r"world\[0, 0\]: matrix of joint 0 is not finite"):
        skin.deform(big)


# -- no NaN reaches a file ----------------------------------------------------------------------------------------
def _no_nan_anywhere(path: Path) -> None:
    stage = Usd.Stage.Open(str(path))
    assert math.isfinite(stage.GetTimeCodesPerSecond())
    for prim in stage.TraverseAll():
        for attr in prim.GetAttributes():
            for t in attr.GetTimeSamples() or [Usd.TimeCode.Default()]:
                v = attr.Get(t)
                if v is not None and hasattr(v, "__len__") and not isinstance(v, str):
                    a = np.asarray(v, dtype=np.float64) if len(v) else np.zeros(0)
                    assert np.isfinite(a).all(), f"{attr.GetPath()} at {t}"


@pytest.mark.parametrize(
    "write,needle",
    [
        (lambda c: c.points("/World/P").write(1, np.zeros((3, 3)), widths=[0.1, np.nan, 0.1]), r"widths\[1\]"),
        (lambda c: c.points("/World/P").write(1, np.zeros((3, 3)), velocities=np.full((3, 3), np.inf)), "velocities"),
        (lambda c: c.curves("/World/H", [3]).write(1, np.zeros((3, 3)), widths=np.nan), r"widths\[0\]"),
        (
            lambda c: c.dynamic_mesh("/World/S").write(1, np.eye(3), [[0, 1, 2]], normals=[[0, 0, np.nan]] * 3),
            r"normals\[0\]",
        ),
        (lambda c: c.mesh("/World/M", [3], [0, 1, 2]).write(1, np.eye(3), np.full((3, 3), np.nan)), r"normals\[0\]"),
        (lambda c: c.attribute("/World", "warpanim:energy", "float").write(1, math.nan), "not finite"),
    ],
)
def test_usd_cache_refuses_every_non_finite_attribute_and_keeps_only_complete_frames(tmp_path, write, needle):
    path = tmp_path / "c.usdc"
    with pytest.raises(SimulationError, match=needle):
        with UsdCache(path) as cache:
            cache.points("/World/Ok").write(0, np.ones((2, 3)))
            cache.end_frame(0)
            write(cache)
    partial = tmp_path / "c.partial.usdc"
    assert _listing(tmp_path) == ["c.partial.usdc"]
    _no_nan_anywhere(partial)
    stage = Usd.Stage.Open(str(partial))
    assert stage.GetRootLayer().customLayerData["warpanim:frames"] == 1
    for prim in stage.TraverseAll():
        for attr in prim.GetAttributes():
            assert all(t <= 0 for t in attr.GetTimeSamples()), attr.GetPath()


@pytest.mark.parametrize("fps", [math.nan, math.inf, -1.0, 0.0])
def test_usd_cache_refuses_a_non_finite_or_non_positive_fps_before_creating_a_file(tmp_path, fps):
    with pytest.raises(ValidationError, match="fps"):
        UsdCache(tmp_path / "c.usdc", fps=fps)
    assert _listing(tmp_path) == []


def test_static_mesh_with_nan_points_is_refused(tmp_path):
    with pytest.raises(ValidationError, match=r"/World/G: points\[1\]"):
        with UsdCache(tmp_path / "c.usda") as cache:
            cache.static_mesh("/World/G", [(0, 0, 0), (1, np.nan, 0), (0, 0, 1)], [3], [0, 1, 2])
    assert _listing(tmp_path) == []  # nothing complete: no partial either


# -- the substep budget ----------------------------------------------------------------------------------------------
def test_stiff_cloth_stops_before_it_starts_naming_the_stiffest_spring(capsys, tmp_path):
    t0 = time.perf_counter()
    line = _one_line_exit_2(
        capsys,
        "over the budget max_substeps=4096",
        "run",
        "drape",
        "--frames",
        "2",
        "--out",
        tmp_path / "d.usdc",
        "--set",
        "n=8",
        "--set",
        "stiffness=1e9",
    )
    assert time.perf_counter() - t0 < 60
    assert "k_s 1e+09 N/m" in line and "spring " in line
    n = int(line.split("asks for ")[1].split()[0])
    assert n > 4096
    assert _listing(tmp_path) == []


def test_drape_auto_integrator_switches_to_implicit_over_the_budget():
    from warpanim.scenes import drape

    stiff = drape.build(drape.Config(n=8, stiffness=1e9, integrator="auto", device="cpu"))
    soft = drape.build(drape.Config(n=8, integrator="auto", device="cpu"))
    assert stiff.integrator == "implicit" and stiff.substeps == 4
    assert soft.integrator == "symplectic" and 1 <= soft.substeps <= 4096


# -- signals ------------------------------------------------------------------------------------------------------------
def _start_long_run(out: Path) -> subprocess.Popen:
    argv = ["run", "fountain", "--frames", "100000", "--set", "rate=100", "--substeps", "1", "--device", "cpu"]
    return subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-m", "warpanim.cli", *argv, "--out", str(out), "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A runner started in the background (CI, `pytest &`) passes SIGINT down as ignored, and
        # Python then installs no KeyboardInterrupt handler: give the child the default back.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_frames(out: Path, proc: subprocess.Popen, timeout: float = 90.0) -> None:
    """Wait until the run's temporary file has had an incremental save (16 frames)."""
    tmp = out.with_name(f".{out.stem}.tmp-{proc.pid}{out.suffix}")
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if tmp.exists() and tmp.stat().st_size > 2000:
            time.sleep(0.3)
            return
        if proc.poll() is not None:
            pytest.fail(f"run ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the run wrote nothing in time")


@pytest.mark.parametrize("sig,status,name", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "SIGINT")])
def test_sigterm_and_sigint_keep_complete_frames_as_partial_and_leave_nothing_else(tmp_path, sig, status, name):
    out = tmp_path / "run.usdc"
    proc = _start_long_run(out)
    _wait_for_frames(out, proc)
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate(timeout=30)
        pytest.fail(f"the run did not stop within 60 s of {name}:\n{err[-3000:]}")
    lines = _lines(err)
    assert proc.returncode == status, err
    assert len(lines) == 1 and lines[0].startswith(f"warpanim: interrupted by {name}; "), err
    assert _listing(tmp_path) == ["run.partial.usdc"]
    stage = Usd.Stage.Open(str(tmp_path / "run.partial.usdc"))
    data = stage.GetRootLayer().customLayerData
    kept = data["warpanim:frames"]
    assert data["warpanim:partial"] is True and f"{kept} complete frames kept" in lines[0]
    assert kept >= 16 and stage.GetEndTimeCode() == kept - 1
    for prim in stage.TraverseAll():  # every animated attribute has every kept frame, none beyond
        for attr in prim.GetAttributes():
            ts = attr.GetTimeSamples()
            assert ts in ([], [float(f) for f in range(kept)]), (attr.GetPath(), ts[-3:])


def test_a_killed_runs_temporary_file_is_removed_by_the_next_run_which_says_so(tmp_path, capsys):
    out = tmp_path / "run.usdc"
    proc = _start_long_run(out)
    _wait_for_frames(out, proc)
    proc.kill()
    proc.communicate(timeout=30)
    stale = [p.name for p in tmp_path.iterdir()]
    assert stale == [f".run.tmp-{proc.pid}.usdc"]  # SIGKILL: no handler runs
    rc, _, err = _run(capsys, "run", "fountain", "--frames", "2", "--set", "rate=50", "--out", out, "--no-progress")
    assert rc == 0
    warn = [ln for ln in _lines(err) if "warning" in ln]
    assert len(warn) == 1 and stale[0] in warn[0] and "killed" in warn[0]
    assert _listing(tmp_path) == ["run.usdc"]


def test_stale_temporary_files_of_live_runs_are_left_alone(tmp_path, recwarn):
    live = tmp_path / f".c.tmp-{os.getppid()}.usdc"  # the parent process is alive
    live.write_bytes(b"x")
    with UsdCache(tmp_path / "c.usdc") as cache:
        cache.end_frame(0)
    assert live.exists() and not [w for w in recwarn if w.category is StaleFileWarning]


def test_a_second_interrupt_during_the_partial_save_does_not_lose_the_partial(tmp_path, monkeypatch):
    real = UsdCache._drop_incomplete_frame

    def interrupted_twice(self):
        os.kill(os.getpid(), signal.SIGINT)  # the user presses Ctrl-C again while the partial is saved
        time.sleep(0.05)
        real(self)

    monkeypatch.setattr(UsdCache, "_drop_incomplete_frame", interrupted_twice)
    with pytest.raises(RuntimeError, match="first failure"):
        with UsdCache(tmp_path / "c.usdc") as cache:
            tr = cache.points("/World/P")
            tr.write(0, np.zeros((2, 3)))
            cache.end_frame(0)
            tr.write(1, np.ones((2, 3)))  # frame 1 half-written: points but no end_frame
            raise RuntimeError("first failure")
    assert _listing(tmp_path) == ["c.partial.usdc"]
    stage = Usd.Stage.Open(str(tmp_path / "c.partial.usdc"))
    assert stage.GetPrimAtPath("/World/P").GetAttribute("points").GetTimeSamples() == [0.0]


def test_an_interrupt_during_the_final_save_finishes_the_file_then_stops(tmp_path, monkeypatch):
    import warpanim.io.usd_cache as uc

    real = uc.commit

    def commit_interrupted(tmp, path):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        real(tmp, path)

    monkeypatch.setattr(uc, "commit", commit_interrupted)
    with pytest.raises(Interrupted):
        with UsdCache(tmp_path / "c.usdc") as cache:
            cache.points("/World/P").write(0, np.zeros((2, 3)))
            cache.end_frame(0)
    assert _listing(tmp_path) == ["c.usdc"]
    assert Usd.Stage.Open(str(tmp_path / "c.usdc")).GetEndTimeCode() == 0


def test_a_simulation_blow_up_stays_exit_1_and_names_the_partial(capsys, tmp_path):
    scene = tmp_path / "drop.py"
    scene.write_text(SCENE.replace("self.sys.add_force(wa.Gravity())", "self.sys.add_force(wa.Gravity((0, 3e38, 0)))"))
    rc, _, err = _run(capsys, "run", scene, "--frames", "200", "--out", tmp_path / "d.usdc", "--no-progress")
    lines = _lines(err)
    assert rc == 1 and len(lines) == 1, err
    assert lines[0].startswith("warpanim: simulation failed: frame ") and "complete frames kept in" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.partial.usdc", "drop.py"]
    _no_nan_anywhere(tmp_path / "d.partial.usdc")


def test_every_shipped_scenes_defaults_pass_the_config_checks():
    from warpanim.scene import check_config, load_scene_module, scene_names

    names = scene_names()
    assert {"fountain", "drape", "flag"} <= set(names)
    for name in names:
        mod = load_scene_module(name)
        check_config(mod.Config(device="cpu"))  # raises ConfigError naming the field if a default were bad


def test_a_usd_error_anywhere_in_a_command_is_one_line_exit_2(capsys, tmp_path, monkeypatch):
    import warpanim.io.info as info

    def deep_usd_failure(path, **kw):
        return Usd.Stage.Open(str(tmp_path / "gone.usda"))  # raises Tf.ErrorException, many lines of C++ context

    monkeypatch.setattr(info, "summarize", deep_usd_failure)  # `info FILE` prints the summary
    line = _one_line_exit_2(capsys, "USD: Failed to open layer", "info", tmp_path / "x.usdc")
    assert "gone.usda" in line and "pxrInternal" not in line


def test_an_os_error_anywhere_in_a_command_is_one_line_naming_the_file(capsys, tmp_path, monkeypatch):
    import warpanim.io.info as info

    def denied(path, **kw):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(info, "summarize", denied)
    line = _one_line_exit_2(capsys, "Permission denied", "info", tmp_path / "x.usdc")
    assert f"{tmp_path / 'x.usdc'}: Permission denied" in line


def test_an_interrupt_whose_exception_python_drops_still_stops_the_run_at_the_frame_end(capsys, tmp_path, monkeypatch):
    dropped = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: dropped.append(u.exc_type))
    scene = tmp_path / "drop.py"
    assert "        self.tr.write(frame, self.sys.positions())\n" in SCENE
    scene.write_text(
        SCENE.replace(
            "        self.tr.write(frame, self.sys.positions())\n",
            textwrap.indent(
                textwrap.dedent(
                    """
                    self.tr.write(frame, self.sys.positions())
                    if frame == 3:
                        import signal, threading, time
                        class Dropper:
                            def __del__(self):  # a signal handled in here has its exception printed and dropped
                                # to the main thread itself: os.kill may hand the signal to another thread
                                # (Warp's workers), whose handler can run only after this method returns
                                signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
                                time.sleep(0.05)
                        Dropper()
                    """
                ),
                " " * 8,
            ),
        )
    )
    rc, _, err = _run(capsys, "run", scene, "--frames", "50", "--out", tmp_path / "d.usdc", "--no-progress")
    assert rc == 130, err
    assert dropped == [Interrupted]  # Python did drop the exception raised in __del__
    assert (
        _lines(err)[-1] == f"warpanim: interrupted by SIGINT; 4 complete frames kept in {tmp_path / 'd.partial.usdc'}"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.partial.usdc", "drop.py"]


def test_stale_removal_also_takes_the_temporary_of_a_usd_save_a_killed_process_left(tmp_path):
    from warpanim.io.atomic import remove_stale

    dead = 2**22 + 12345  # above Linux's default pid_max: no such process
    names = [
        f".cache.tmp-{dead}.usdc",
        f".cache.tmp-{dead}.Ab3x9Q",
        f".cache.tmp-{dead}.json",
        f".other.tmp-{dead}.Ab3x9Q",
    ]
    live = f".cache.tmp-{os.getppid()}.Zz9x8Y"  # a running process's save in progress stays
    for n in [*names, live, "cache.usdc"]:
        (tmp_path / n).write_text("x")
    removed = sorted(p.name for p in remove_stale(tmp_path / "cache.usdc"))
    assert removed == sorted(names[:2])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([names[2], names[3], live, "cache.usdc"])
