"""The reach scene: every solver's arms chase their targets, written as UsdSkel."""

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel

from warpanim.scene import apply_overrides, load_scene_module, run_scene

from .reference import fk


def test_reach_scene_writes_every_arm_and_the_arms_close_in_on_their_targets(tmp_path):
    mod = load_scene_module("reach")
    cfg = apply_overrides(mod.Config(device="cpu"), ["frames=6", "arms_per_solver=2"])
    scene = mod.build(cfg)
    start = np.linalg.norm(
        np.array([fk(scene.skel, d)[-1, :3, 3] for d in scene.dofs]) - scene.target_positions(0.0), axis=1
    )
    path = run_scene(scene, tmp_path / "reach.usdc")
    stage = Usd.Stage.Open(str(path))
    roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root) and p.GetPath().pathString.startswith("/World/Crowd/")]
    assert len(roots) == 8  # 4 solvers x 2 arms
    methods = [r.GetAttribute("warpanim:ikMethod").Get(0) for r in roots]
    assert sorted(set(methods)) == ["ccd", "dls", "jacobian_transpose", "pseudo_inverse"]
    pts = UsdGeom.Points(stage.GetPrimAtPath("/World/Targets")).GetPointsAttr()
    np.testing.assert_allclose(np.array(pts.Get(5)), scene.target_positions(5 * scene.frame_dt), atol=1e-5)
    # what was written is what the solvers report, and the float64 FK agrees
    hands = np.array([fk(scene.skel, d)[-1, :3, 3] for d in scene.dofs])
    err = np.linalg.norm(hands - scene.targets, axis=1)
    written = np.array([r.GetAttribute("warpanim:ikError").Get(5) for r in roots])
    np.testing.assert_allclose(written, err, atol=1e-4)
    assert (err < start).all()
    # the shoulders stay where the scene put them (their translations are locked)
    np.testing.assert_array_equal(scene.dofs[:, :3], scene.base.astype(np.float32))
    assert np.isfinite(scene.dofs).all()
    lo, hi = scene.skel.dof_min, scene.skel.dof_max
    assert ((scene.dofs >= lo - 1e-6) & (scene.dofs <= hi + 1e-6)).all()
