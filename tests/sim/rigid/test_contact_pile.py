"""The pile scene: bodies poured onto y = 0, every body's pose written each frame,
the cloth dropped on top; `warpanim run pile` through the CLI."""

import subprocess
import sys

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.errors import ConfigError
from warpanim.scene import apply_overrides, load_scene_module, run_scene

SMALL = ["writer=instancer", "frames=24", "bodies=45", "height=3", "cloth_frame=16", "cloth_n=10", "cloth_size=1.5"]


def _lowest_points(system):
    """Each body's lowest world y (m): boxes, spheres and capsules (along body +y) exactly."""
    from scipy.spatial.transform import Rotation

    model = system.model
    R = Rotation.from_quat(system.orientations().astype(np.float64)).as_matrix()  # xyzw
    up = R[:, 1, :]  # row y of each rotation: the world-y component of each body axis
    size, kind, y = model.shape_size_host, model.shape_type_host, system.positions()[:, 1].astype(np.float64)
    low = np.empty(len(y))
    for i, k in enumerate(kind):
        if k == 1:  # box: half-extents
            low[i] = y[i] - np.abs(up[i]) @ size[i]
        elif k == 0:  # sphere
            low[i] = y[i] - size[i][0]
        elif k == 2:  # capsule: radius, half-height along body +y
            low[i] = y[i] - size[i][0] - abs(up[i][1]) * size[i][1]
        else:
            raise AssertionError(f"body {i}: shape kind {k} not in the pile's mix")
    return low


def test_pile_writes_every_body_each_frame_above_the_ground(tmp_path):
    mod = load_scene_module("pile")
    scene = mod.build(apply_overrides(mod.Config(device="cpu"), SMALL))
    path = run_scene(scene, tmp_path / "pile.usdc")
    stage = Usd.Stage.Open(str(path))
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Pile"))
    times = inst.GetPositionsAttr().GetTimeSamples()
    assert times == list(range(24))
    for t in (0, 23):
        p = np.asarray(inst.GetPositionsAttr().Get(t))
        q = np.asarray(inst.GetOrientationsAttr().Get(t))
        assert p.shape == (45, 3) and q.shape == (45, 4)
    p = np.asarray(inst.GetPositionsAttr().Get(23))
    np.testing.assert_allclose(p, scene.system.positions(), atol=1e-5)
    q = np.asarray(inst.GetOrientationsAttr().Get(23), dtype=np.float64)  # (i, j, k, real) = xyzw, half floats
    dots = np.abs(np.sum(q / np.linalg.norm(q, axis=1, keepdims=True) * scene.system.orientations(), axis=1))
    assert np.min(dots) > 0.999
    # on or above the ground y = 0: every body's lowest point, from its shape and orientation
    lowest = _lowest_points(scene.system)
    # resting contacts settle within the solver's slop (2 mm): measured -2.0 mm
    assert lowest.min() > -1.25 * scene.contacts.slop, lowest.min()
    assert len(set(np.asarray(inst.GetProtoIndicesAttr().Get()).tolist())) > 3  # mixed shapes
    cloth = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Cloth"))
    c = np.asarray(cloth.GetPointsAttr().Get(23))
    assert c.shape == (100, 3) and np.all(np.isfinite(c)) and c[:, 1].min() > -1e-3


def test_pile_as_xforms_and_bad_settings(tmp_path):
    mod = load_scene_module("pile")
    cfg = apply_overrides(mod.Config(device="cpu"), ["frames=3", "bodies=6", "cloth=false"])
    path = run_scene(mod.build(cfg), tmp_path / "x.usdc")
    stage = Usd.Stage.Open(str(path))
    xf = [p for p in stage.Traverse() if p.GetTypeName() == "Xform" and str(p.GetPath()).startswith("/World/Pile/")]
    assert len(xf) == 6
    assert xf[0].GetAttribute("xformOp:translate").GetTimeSamples() == [0, 1, 2]
    with pytest.raises(ConfigError, match="writer"):
        mod.build(apply_overrides(mod.Config(device="cpu"), ["writer=points"]))


def test_warpanim_run_pile_from_the_command_line(tmp_path):
    out = tmp_path / "p.usdc"
    args = ["run", "pile", "--out", str(out), "--set", "frames=3", "--set", "bodies=9", "--set", "cloth=false"]
    r = subprocess.run([sys.executable, "-m", "warpanim.cli", *args], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    # the file holds the 9 bodies' 3 frames, the same poses an in-process run of the same settings writes
    mod = load_scene_module("pile")
    ref = run_scene(mod.build(apply_overrides(mod.Config(device="cpu"), ["frames=3", "bodies=9", "cloth=false"])),
                    tmp_path / "ref.usdc")  # fmt: skip
    got, want = Usd.Stage.Open(str(out)), Usd.Stage.Open(str(ref))
    paths = sorted(str(p.GetPath()) for p in want.Traverse() if str(p.GetPath()).startswith("/World/Pile/"))
    assert len([p for p in paths if p.count("/") == 3]) == 9
    compared = 0
    for path in paths:
        for name in ("xformOp:translate", "xformOp:orient"):
            a, b = got.GetPrimAtPath(path).GetAttribute(name), want.GetPrimAtPath(path).GetAttribute(name)
            if b:
                compared += 1
                assert a.GetTimeSamples() == b.GetTimeSamples() == [0, 1, 2], path
                for t in (0, 1, 2):
                    np.testing.assert_array_equal(np.asarray(a.Get(t)), np.asarray(b.Get(t)))  # measured: identical
    assert compared >= 9


def test_pile_at_its_defaults_comes_to_rest_above_the_ground(tmp_path):
    """`warpanim run pile` as shipped (300 bodies, 8 s, the cloth; about 20 s here): rolling
    resistance stops the spheres and capsules and the settled islands sleep, so the last
    frame's speeds (from the written poses) have a 95th percentile below 0.05 m/s."""
    mod = load_scene_module("pile")
    cfg = mod.Config(device="cpu")
    scene = mod.build(cfg)
    stage = Usd.Stage.Open(str(run_scene(scene, tmp_path / "pile.usdc")))
    prims = [p for p in stage.Traverse() if p.GetTypeName() == "Xform" and str(p.GetPath()).startswith("/World/Pile/")]
    assert len(prims) == cfg.bodies
    last, before = cfg.frames - 1, cfg.frames - 2
    x1 = np.array([p.GetAttribute("xformOp:translate").Get(last) for p in prims], dtype=np.float64)
    x0 = np.array([p.GetAttribute("xformOp:translate").Get(before) for p in prims], dtype=np.float64)
    speed = np.linalg.norm(x1 - x0, axis=1) * cfg.fps
    assert np.percentile(speed, 95) < 0.05
    assert np.all(x1[:, 1] > 0.0)
    r = scene.system.model.shape_radius.numpy()
    assert np.all(x1[:, 1] + r > 0.0) and np.min(x1[:, 1]) > 0.03  # centres above the ground, none sunk in
