"""Shipped scenes build and run; their physics holds the invariants they rely on."""

import numpy as np
import pytest

from warpanim.errors import ConfigError
from warpanim.scene import apply_overrides, load_scene_module, run_scene, scene_names


@pytest.mark.parametrize("name", ["fountain", "orbits"])
def test_each_shipped_scene_runs_a_few_frames(tmp_path, name):
    mod = load_scene_module(name)
    cfg = apply_overrides(mod.Config(device="cpu"), ["frames=4"])
    path = run_scene(mod.build(cfg), tmp_path / f"{name}.usdc")
    assert path.exists()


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
