"""Shipped scenes build and run; their physics holds the invariants they rely on."""

import numpy as np
import pytest

from warpanim.errors import ConfigError
from warpanim.scene import apply_overrides, load_scene_module, run_scene, scene_names


@pytest.mark.parametrize(
    "name, prim, count",
    [
        ("fountain", "/World/Fountain", lambda cfg, f: round(cfg.rate * f / cfg.fps)),  # 2500/s: 104 a frame
        ("orbits", "/World/Bodies", lambda cfg, f: cfg.bodies + 2),  # the disk, the star and the planet
    ],
    ids=["fountain", "orbits"],
)
def test_each_shipped_scene_runs_a_few_frames(tmp_path, name, prim, count):
    from pxr import Usd, UsdGeom

    mod = load_scene_module(name)
    cfg = apply_overrides(mod.Config(device="cpu"), ["frames=4"])
    stage = Usd.Stage.Open(str(run_scene(mod.build(cfg), tmp_path / f"{name}.usdc")))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0, 3, cfg.fps)
    pts = UsdGeom.Points(stage.GetPrimAtPath(prim))
    assert pts.GetPointsAttr().GetTimeSamples() == [0, 1, 2, 3]
    frames = []
    for f in range(4):
        x, ids = np.asarray(pts.GetPointsAttr().Get(f)), np.asarray(pts.GetIdsAttr().Get(f))
        v = np.asarray(pts.GetVelocitiesAttr().Get(f))
        assert len(x) == len(ids) == len(v) == count(cfg, f) and len(np.unique(ids)) == len(ids)
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(v))
        frames.append((x.astype(np.float64), ids, v.astype(np.float64)))
    for (x0, i0, v0), (x1, i1, v1) in zip(frames[1:], frames[2:]):  # every particle moves, as its velocity says
        _, a, b = np.intersect1d(i0, i1, return_indices=True)
        assert len(a) == len(i0)  # nobody lost
        step = np.linalg.norm(x1[b] - x0[a], axis=1)
        dt = getattr(cfg, "time_scale", 1.0) / cfg.fps  # simulated seconds a frame (orbits runs 2x)
        speed = 0.5 * np.linalg.norm(v0[a] + v1[b], axis=1) * dt
        assert step.min() > 1e-4 and np.median(np.abs(step / speed - 1)) < 0.05


def test_fountain_gust_pushes_droplets_downwind():
    mod = load_scene_module("fountain")
    calm = mod.build(mod.Config(device="cpu", gust=0.0))
    windy = mod.build(mod.Config(device="cpu"))
    for f in range(1, 5 * 24):
        calm.advance(f)
        windy.advance(f)
    xc = calm.system.positions()[calm.system.alive_mask(), 0].mean()
    xw = windy.system.positions()[windy.system.alive_mask(), 0].mean()
    assert abs(xc) < 0.05 and xw > 0.3


def test_orbits_conserve_total_momentum():
    mod = load_scene_module("orbits")
    sc = mod.build(mod.Config(device="cpu", bodies=200))
    m = sc.system.model.mass_host
    p0 = (m[:, None] * sc.system.velocities()).sum(0)
    for f in range(1, 11):
        sc.advance(f)
    p1 = (m[:, None] * sc.system.velocities().astype(np.float64)).sum(0)
    assert np.abs(p1 - p0).max() < 1e-5


def test_override_types_follow_the_config_fields():
    mod = load_scene_module("fountain")
    cfg = apply_overrides(mod.Config(), ["frames=7", "rate=12.5", "device=cpu"])
    assert (cfg.frames, cfg.rate, cfg.device) == (7, 12.5, "cpu")
    with pytest.raises(ConfigError, match="--set frames=1.5: expected int"):
        apply_overrides(mod.Config(), ["frames=1.5"])
    assert scene_names() == sorted(scene_names())


def test_scenes_write_usd_only_through_warpanim_io():
    """No scene imports pxr or touches a USD prim or stage itself: colours, double-sided
    sheets and volumes are options of the UsdCache writers."""
    import ast
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "scenes"
    files = sorted(folder.glob("*.py"))
    assert len(files) > 20
    found = []
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                found += [
                    f"{f.name}:{node.lineno} import {a.name}" for a in node.names if a.name.split(".")[0] == "pxr"
                ]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "pxr":
                found.append(f"{f.name}:{node.lineno} from {node.module} import")
            elif isinstance(node, ast.Attribute) and node.attr in ("prim", "stage"):
                found.append(f"{f.name}:{node.lineno} .{node.attr}")
    assert not found, "scenes reach past warpanim.io: " + ", ".join(found)
