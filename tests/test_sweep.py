"""warpanim sweep: parameter grids, the local pool, resume after a kill, failures, Ray, the contact sheet."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import warpanim as wa
from warpanim.batch import is_complete, parse_param
from warpanim.cli import main
from warpanim.errors import ConfigError

SMALL = ["nx=6", "ny=4"]  # a 6 x 4 flag: each 3-frame job takes ~0.05 s once a worker has loaded its kernels


def _points(path, time_code):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Flag")).GetPointsAttr().Get(time_code))


def _direct_run(tmp_path, sets, frames=3):
    """The same job as `warpanim run flag --set ... --frames N`, in this process."""
    from warpanim.scene import apply_overrides, load_scene_module, run_scene

    mod = load_scene_module("flag")
    cfg = apply_overrides(mod.Config(device="cpu"), sets)
    cfg.frames = frames
    return run_scene(mod.build(cfg), tmp_path / "direct.usdc")


def test_parse_param_lists_ranges_and_tuples():
    assert parse_param("wind=2,4.5, 8") == ("wind", ["2", "4.5", "8"])
    assert parse_param("wind=2:10:5") == ("wind", ["2", "4", "6", "8", "10"])
    assert parse_param("gust=0:1:3") == ("gust", ["0", "0.5", "1"])
    assert parse_param("center=0,1,2;3,4,5") == ("center", ["0,1,2", "3,4,5"])
    assert parse_param(("wind", [2, 2.5, True])) == ("wind", ["2", "2.5", "true"])
    for bad in ("wind", "wind=", "=1,2", "wind=1:2", "wind=1:2:0", "wind=a:b:3", "wind=1,,2", "wind=1,1", "w=1:nan:2"):
        with pytest.raises(ConfigError, match="--param"):
            parse_param(bad)


def test_two_by_three_sweep_gives_six_outputs_and_a_correct_manifest(tmp_path):
    out = tmp_path / "sweep"
    m = wa.sweep("flag", {"wind": [2, 8], "gust": "0:3:3"}, out, sets=SMALL, frames=3, device="cpu", workers=2)
    ids = [f"wind-{w}_gust-{g}" for w in (2, 8) for g in ("0", "1.5", "3")]
    assert [j.id for j in m.jobs] == ids
    assert sorted(p.name for p in out.glob("*.usdc")) == sorted(f"{i}.usdc" for i in ids)
    data = json.loads((out / "manifest.json").read_text())
    assert data["summary"] == {"done": 6, "skipped": 0, "failed": 0, "pending": 0}
    assert [j["params"] for j in data["jobs"]] == [{"wind": w, "gust": g} for w in (2.0, 8.0) for g in (0.0, 1.5, 3.0)]
    for j in data["jobs"]:
        assert j["status"] == "done" and j["error"] is None and j["frames"] == 3 and j["attempts"] == 1
        assert j["wall_s"] > 0 and 0 < j["first_frame_s"] <= j["wall_s"]
        assert Path(j["output"]) == out / f"{j['id']}.usdc" and is_complete(j["output"], 3)
    assert sum(j["worker_job"] == 0 for j in data["jobs"]) <= 2  # two workers, each with one first job
    assert data["wall_s"] >= max(j["wall_s"] for j in data["jobs"])
    # each output is exactly what `warpanim run flag --set ...` writes for that job
    direct = _direct_run(tmp_path, [*SMALL, "wind=8", "gust=1.5"])
    np.testing.assert_array_equal(_points(out / "wind-8_gust-1.5.usdc", 2), _points(direct, 2))
    direct_points = {i: _points(out / f"{i}.usdc", 2) for i in ("wind-2_gust-0", "wind-8_gust-0", "wind-2_gust-3")}
    # a rerun skips every job; a changed setting makes every job run again
    again = wa.sweep("flag", {"wind": [2, 8], "gust": "0:3:3"}, out, sets=SMALL, frames=3, device="cpu", workers=2)
    assert again.count("skipped") == 6 and again["wind-2_gust-0"].wall_s == m["wind-2_gust-0"].wall_s
    changed = wa.sweep("flag", {"wind": [2, 8], "gust": "0:3:3"}, out, sets=["nx=5", "ny=4"], frames=3, workers=2)
    assert changed.count("done") == 6 and len(_points(out / "wind-2_gust-0.usdc", 2)) == 5 * 4
    direct = _direct_run(tmp_path, [*SMALL, "wind=2", "gust=0"])
    assert not is_complete(direct, 3, key=json.dumps({"x": 1})) and is_complete(direct, 3)
    # and the parameters reached the jobs: the wind and the gusts each change the cloth
    a, b, c = direct_points.values()
    assert np.abs(a - b).max() > 1e-4 and np.abs(a - c).max() > 1e-4


def test_killed_sweep_rerun_finishes_only_the_missing_jobs(tmp_path):
    out = tmp_path / "sweep"
    args = ["sweep", "flag", "--param", "wind=1,2,3,4,5,6", "--frames", "30", "--device", "cpu"]
    args += ["--workers", "1", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "warpanim.cli", *args],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while len(list(out.glob("wind-*.usdc"))) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, as a power cut would
    proc.wait()
    gone = time.monotonic() + 30
    while time.monotonic() < gone:  # until the workers are dead and reaped (their temporaries are then stale)
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.02)
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("wind-*.usdc")}
    assert 2 <= len(before) < 6, "the sweep was not stopped midway"
    m = wa.sweep("flag", ["wind=1,2,3,4,5,6"], out, frames=30, device="cpu", workers=1)
    assert m.ok and len(m.jobs) == 6, [j.error for j in m.jobs]
    assert {j.id + ".usdc" for j in m.jobs if j.status == "skipped"} == set(before)
    assert m.count("done") == 6 - len(before)
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("wind-*.usdc") if p.name in before} == before
    assert all(is_complete(j.output, 30) for j in m.jobs)
    left = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert not left, left  # the killed processes' temporaries are gone
    # and the resumed files are the same as an uninterrupted run
    direct = _direct_run(tmp_path, ["wind=6"], frames=30)
    np.testing.assert_array_equal(_points(out / "wind-6.usdc", 29), _points(direct, 29))


def test_sigterm_stops_a_sweep_with_one_line_and_the_manifest_says_what_is_left(tmp_path):
    out = tmp_path / "sweep"
    args = ["sweep", "flag", "--param", "wind=1,2,3,4,5,6", "--frames", "30", "--device", "cpu"]
    args += ["--workers", "1", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "warpanim.cli", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while not list(out.glob("wind-*.usdc")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)  # the sweep only: its worker finishes the job it has, the queue is dropped
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 143, err
    line = [ln for ln in err.splitlines() if ln.startswith("warpanim:")]
    assert len(line) == 1 and "sweep interrupted by SIGTERM" in line[0] and "run the same command again" in line[0]
    m = wa.Manifest.load(out)
    assert m.count("pending") >= 1 and m.count("failed") == 0
    assert all(is_complete(j.output, 30) for j in m.jobs if j.status == "done")
    rerun = wa.sweep("flag", ["wind=1,2,3,4,5,6"], out, frames=30, device="cpu", workers=1)
    assert rerun.ok and rerun.count("skipped") >= m.count("done")


def test_a_failing_job_is_recorded_with_its_error_while_the_others_finish(tmp_path, capsys):
    out = tmp_path / "sweep"
    # max_substeps=1 is a valid setting, but the flag's springs need more substeps than that: build() raises
    code = main(
        ["sweep", "flag", "--param", "max_substeps=1,4096", "--param", "wind=2,4", "--frames", "3"]
        + ["--device", "cpu", "--out", str(out), "--no-progress"]
        + [a for s in SMALL for a in ("--set", s)]
    )
    assert code == 1
    err = capsys.readouterr().err
    m = wa.Manifest.load(out)
    assert [j.status for j in m.jobs] == ["failed", "failed", "done", "done"]
    for j in m.failed:
        assert j.error.startswith("ConfigError: ") and "max_substeps=1" in j.error
        assert f"job {j.id} failed" in err
        assert not Path(j.output).exists()
    assert sorted(p.name for p in out.glob("*.usdc")) == [
        "max_substeps-4096_wind-2.usdc",
        "max_substeps-4096_wind-4.usdc",
    ]


@pytest.mark.parametrize(
    "params, message",
    [
        (["wnd=2,8"], "unknown setting"),
        (["wind=2,x"], "wind=x: expected float"),
        (["wind=2:8"], "start:stop:count"),
        (["nx=2:5:3"], "nx=3.5: expected int"),
        (["wind=1,2", "wind=3"], "given twice"),
        (["frames=0,3"], "frames=0"),
    ],
)
def test_bad_parameters_are_refused_before_any_job_starts(tmp_path, capsys, params, message):
    out = tmp_path / "sweep"
    argv = ["sweep", "flag", "--out", str(out), "--no-progress"] + [a for p in params for a in ("--param", p)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("warpanim: error: --param") and message in err and err.count("\n") == 1
    assert not out.exists()  # nothing written, not even the folder


def test_sweep_arguments_are_checked(tmp_path, capsys):
    assert main(["sweep", "flag", "--out", str(tmp_path / "a")]) == 2
    assert "at least one --param" in capsys.readouterr().err
    assert main(["sweep", "nosuch", "--param", "wind=1", "--out", str(tmp_path / "a")]) == 2
    assert "unknown scene" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["sweep", "flag", "--param", "wind=1", "--out", str(tmp_path / "file")]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert main(["sweep", "flag", "--param", "wind=1", "--gpus-per-job", "1", "--out", str(tmp_path / "a")]) == 2
    assert "only with --backend ray" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    with pytest.raises(ConfigError, match="--seeds and --param seed"):
        wa.sweep("flag", ["seed=1,2"], tmp_path / "b", seeds=2)


def test_ray_backend_gives_the_same_results_as_the_local_pool(tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'warpanim[ray]')")
    params = {"wind": [3, 7]}
    local = wa.sweep("flag", params, tmp_path / "local", seeds=2, sets=SMALL, frames=3, device="cpu", workers=2)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = wa.sweep("flag", params, tmp_path / "ray", seeds=2, sets=SMALL, frames=3, device="cpu", backend="ray")
        failing = wa.sweep(
            "flag", ["max_substeps=1,4096"], tmp_path / "fail", sets=SMALL, frames=3, device="cpu", backend="ray"
        )
    finally:
        ray.shutdown()
    assert local.ok and remote.ok and remote.backend == "ray"
    assert (
        [j.id for j in remote.jobs]
        == [j.id for j in local.jobs]
        == ["wind-3_seed-0", "wind-3_seed-1", "wind-7_seed-0", "wind-7_seed-1"]
    )
    for a, b in zip(local.jobs, remote.jobs):
        assert a.params == b.params and b.frames == 3
        for t in (0, 1, 2):
            np.testing.assert_array_equal(_points(a.output, t), _points(b.output, t))
    # seeds change the gusts: the two seeds' flags differ
    assert not np.array_equal(_points(local.jobs[0].output, 2), _points(local.jobs[1].output, 2))
    # a failing task is retried once, then recorded as failed; the other finishes
    assert [j.status for j in failing.jobs] == ["failed", "done"]
    assert failing.jobs[0].attempts == 2 and "ConfigError" in failing.jobs[0].error


def test_contact_sheet_tiles_the_last_frame_of_each_job_in_manifest_order(tmp_path, capsys):
    import imageio.v3 as iio

    from warpanim.render.contact_sheet import LABEL_H
    from warpanim.render.view import render_image

    out = tmp_path / "sweep"
    m = wa.sweep("flag", {"wind": [2, 8], "gust": [0, 3]}, out, sets=SMALL, frames=3, device="cpu", workers=2)
    (out / "wind-8_gust-0.usdc").unlink()  # a job whose file is gone is left off, not an error
    sheet = tmp_path / "sheet.png"
    assert main(["render", str(out), "--grid", "--size", "64x48", "--columns", "2", "--out", str(sheet)]) == 0
    img = iio.imread(sheet)
    assert img.shape == (2 * 48, 2 * 64, 3)
    kept = [j for j in m.jobs if j.id != "wind-8_gust-0"]
    for k, job in enumerate(kept):
        y, x = divmod(k, 2)
        tile = img[y * 48 : (y + 1) * 48, x * 64 : (x + 1) * 64]
        ref = iio.imread(render_image(job.output, tmp_path / f"{job.id}.png", frame=2, size=(64, 48)))
        np.testing.assert_array_equal(tile[LABEL_H:], ref[LABEL_H:, :, :3])  # the picture, below its label
        assert (tile[:LABEL_H] == 0).mean() > 0.5 and tile[:LABEL_H].max() > 200  # a black strip with text
    assert img[48:, 64:].max() == 0  # the fourth cell is empty
    assert main(["render", str(out), "--grid", "--out", str(tmp_path / "sheet.mp4")]) == 2
    assert "--grid writes a .png" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "nothing"), "--grid", "--out", str(sheet)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_capes_in_batches_match_the_whole_crowd_in_one_job_and_pins_follow_the_shoulders(tmp_path):
    from pxr import Usd, UsdGeom

    from warpanim.scene import apply_overrides, load_scene_module, run_scene

    small = ["nx=3", "ny=4"]
    m = wa.sweep("capes", {"first": [0, 2]}, tmp_path / "batches", sets=["count=2", *small], frames=3, device="cpu")
    assert m.ok and [j.id for j in m.jobs] == ["first-0", "first-2"]
    mod = load_scene_module("capes")
    cfg = apply_overrides(mod.Config(device="cpu", frames=3), ["count=4", *small])
    scene = mod.build(cfg)
    whole = run_scene(scene, tmp_path / "whole.usdc")

    def capes(path, t):
        stage = Usd.Stage.Open(str(path))
        return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath("/World/Capes")).GetPointsAttr().Get(t))

    for t in (0, 2):
        joined = np.concatenate([capes(j.output, t) for j in m.jobs])
        np.testing.assert_allclose(joined, capes(whole, t), rtol=0, atol=1e-6)  # a cape is the same in any batch
    x = capes(whole, 2)
    np.testing.assert_allclose(x[scene.pinned], scene.shoulder_targets(2 / cfg.fps), rtol=0, atol=1e-5)
    free = np.setdiff1d(np.arange(len(x)), scene.pinned)
    assert np.isfinite(x).all() and np.abs(x[free] - capes(whole, 0)[free]).max() > 1e-3  # the capes moved


CRASHING_SCENE = '''
"""A scene whose build kills its own process (SIGKILL, as the kernel's out-of-memory killer does) when crash=true."""
import dataclasses, os, signal
import numpy as np
from warpanim.scene import Scene, SceneConfig


@dataclasses.dataclass
class Config(SceneConfig):
    frames: int = 2
    crash: bool = False
    value: float = 1.0


class Dot(Scene):
    name = "dot"

    def define(self, cache):
        self.track = cache.points("/World/Dot")

    def advance(self, frame):
        pass  # nothing to simulate: write() derives the point from the frame and the swept value

    def write(self, cache, frame):
        self.track.write(frame, np.full((1, 3), self.cfg.value * frame, np.float32), widths=np.ones(1, np.float32))


def build(cfg):
    if cfg.crash:
        os.kill(os.getpid(), signal.SIGKILL)
    return Dot(cfg)
'''


def test_a_job_that_kills_its_worker_fails_alone_and_the_jobs_beside_it_finish(tmp_path):
    scene = tmp_path / "crashing.py"
    scene.write_text(CRASHING_SCENE)
    m = wa.sweep(str(scene), {"crash": [False, True], "value": [1, 2, 3]}, tmp_path / "out", workers=2, device="cpu")
    assert m.scene == "crashing"
    status = {j.id: j.status for j in m.jobs}
    assert status == {
        f"crash-{c}_value-{v}": "failed" if c == "true" else "done" for c in ("false", "true") for v in (1, 2, 3)
    }
    for j in m.failed:
        assert j.attempts == 2 and "worker process died" in j.error
    from pxr import Usd, UsdGeom

    for j in m.jobs:
        if j.status == "done":
            stage = Usd.Stage.Open(j.output)  # held: a prim of a released stage is invalid
            pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Dot")).GetPointsAttr().Get(1)
            assert tuple(pts[0]) == (j.params["value"],) * 3
