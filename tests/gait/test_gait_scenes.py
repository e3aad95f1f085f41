"""The gaits and showcase scenes run end to end into USD, and the showcase look renders."""

import numpy as np
import pytest

from warpanim.scene import load_scene_module, run_scene


def _mesh_points(stage, path, t):
    from pxr import Usd, UsdGeom

    return np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath(path)).GetPointsAttr().Get(Usd.TimeCode(t)), float)


def test_gaits_scene_writes_both_skinned_creatures_with_their_gaits(tmp_path):
    from pxr import Usd

    mod = load_scene_module("gaits")
    cfg = mod.Config(device="cpu", frames=8, seconds_per_gait=0.1, size=20.0)
    out = run_scene(mod.build(cfg), tmp_path / "gaits.usda")
    stage = Usd.Stage.Open(str(out))
    for name in ("Quadruped", "Hexapod"):
        assert stage.GetPrimAtPath(f"/World/{name}/Skeleton") or any(
            p.GetTypeName() == "Skeleton" for p in stage.GetPrimAtPath(f"/World/{name}").GetChildren()
        )
        p0, p7 = _mesh_points(stage, f"/World/{name}Baked", 0), _mesh_points(stage, f"/World/{name}Baked", 7)
        assert np.all(np.isfinite(p7)) and np.linalg.norm(p7.mean(0) - p0.mean(0)) > 0.01  # it moved
    gait = stage.GetPrimAtPath("/World/Hexapod").GetAttribute("warpanim:gait")
    seen = {gait.Get(Usd.TimeCode(f)) for f in range(8)}
    assert {"wave", "ripple", "tripod"} <= seen  # 0.1 s per gait at 24 fps: each in turn
    hints = stage.GetRootLayer().customLayerData["warpanim:render"]
    assert hints["style"] == "showcase" and list(hints["follow"]) == ["/World/QuadrupedBaked", "/World/HexapodBaked"]
    assert list(hints["captions"]) == ["/World/Quadruped.warpanim:gait", "/World/Hexapod.warpanim:gait"]


def test_showcase_scene_renders_with_sky_checker_ground_and_shadow(tmp_path):
    from pxr import Usd

    from warpanim.render.showcase import ShowcaseRenderer
    from warpanim.render.view import make_renderer

    mod = load_scene_module("showcase")
    cfg = mod.Config(device="cpu", frames=6, wasp=False)
    out = run_scene(mod.build(cfg), tmp_path / "show.usdc")
    stage = Usd.Stage.Open(str(out))
    cape = _mesh_points(stage, "/World/Cape", 5)
    assert np.all(np.isfinite(cape))
    r = make_renderer(out, (192, 108))
    try:
        assert isinstance(r, ShowcaseRenderer)
        img = r.render(5.0).astype(float)
        assert [name for name, _ in r.captions] == ["Hexapod"]
        r.captions = []
        bare = r.render(5.0).astype(float)
    finally:
        r.close()
    top = img[:5].mean((0, 1))
    assert top[2] > top[0] + 20  # blue sky at the top
    # the caption ("Hexapod: wave") is drawn in the top-left corner and nowhere else
    changed = np.abs(img - bare).max(-1) > 0
    assert changed[:20, :80].mean() > 0.3 and not changed[30:].any() and not changed[:, 100:].any()
    bottom = img[-30:]
    assert bottom.std() > 8  # the checker shows on the ground near the camera
    # the camera follows the hexapod: its colour is in the middle of the frame
    mid = img[30:80, 50:140].reshape(-1, 3)
    orange = (mid[:, 0] > mid[:, 2] + 60) & (mid[:, 1] > mid[:, 2] + 20)
    assert orange.mean() > 0.01


@pytest.mark.parametrize("name", ["gaits", "showcase"])
def test_scene_modules_have_config_and_build(name):
    mod = load_scene_module(name)
    assert hasattr(mod, "Config") and callable(mod.build)


def test_showcase_needs_no_course_files_and_adds_the_wasp_when_given(monkeypatch, cse169):
    mod = load_scene_module("showcase")
    monkeypatch.delenv("WARPANIM_CSE169_DATA", raising=False)
    alone = mod.build(mod.Config(device="cpu", fountain=False, cape=False))
    assert alone.wasp is None and alone.walker.count == 1
    both = mod.build(mod.Config(device="cpu", fountain=False, cape=False, data_dir=str(cse169)))
    assert both.wasp is not None and [leg.name for leg in both.wasp.legs] == ["L1", "L2", "L3", "R1", "R2", "R3"]
