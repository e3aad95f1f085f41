"""Rigid bodies in USD: Xforms with time-sampled translate/orient, the PointInstancer,
the tumble scene's interface (a prim named Body over 60 s at 30 fps whose orientation
flips at the reference times), and non-finite poses refused."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from warpanim.errors import SimulationError
from warpanim.io.usd_cache import UsdCache
from warpanim.scene import load_scene_module, run_scene
from warpanim.sim.rigid.bodies import RigidBodyBuilder, quat_to_matrix
from warpanim.sim.rigid.forces import BodyGravity


def _mixed():
    b = RigidBodyBuilder()
    rng = np.random.default_rng(5)
    for k in range(6):
        q = rng.normal(size=4)
        kw = dict(x=(k, 2.0, 0.0), q=q / np.linalg.norm(q), w=rng.normal(size=3), name=f"b{k}")
        if k % 3 == 0:
            b.add_box((0.2, 0.3, 0.4), **kw)
        elif k % 3 == 1:
            b.add_sphere(0.3, **kw)
        else:
            b.add_capsule(0.2, 0.3, **kw)
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    return s


def _world_points(prim, t):
    """A body's Shape mesh points in world space at time t, through USD's own xform math."""
    mesh = UsdGeom.Mesh(prim.GetChild("Shape"))
    pts = np.array(mesh.GetPointsAttr().Get(t), float)
    M = np.array(UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(t), float)  # row-vector
    return pts @ M[:3, :3] + M[3, :3]


def test_body_xforms_carry_the_simulated_pose(tmp_path):
    s = _mixed()
    out = tmp_path / "bodies.usda"
    with UsdCache(out, fps=30) as cache:
        track = cache.bodies("/World/Bodies", s)
        poses = []
        for f in range(4):
            if f:
                s.advance(1 / 30, 4)
            track.write(f, s.positions(), s.orientations())
            poses.append((s.positions(), s.orientations()))
            cache.end_frame(f)
    st = Usd.Stage.Open(str(out))
    for b in range(s.count):
        prim = st.GetPrimAtPath(f"/World/Bodies/b{b}")
        assert prim.GetAttribute("xformOp:orient").GetNumTimeSamples() == 4
        assert UsdGeom.Xformable(prim).GetXformOpOrderAttr().Get() == ["xformOp:translate", "xformOp:orient"]
        for f, (x, q) in enumerate(poses):
            R = quat_to_matrix(q[b])
            local = np.array(UsdGeom.Mesh(prim.GetChild("Shape")).GetPointsAttr().Get(f), float)
            np.testing.assert_allclose(_world_points(prim, f), local @ R.T + x[b], atol=1e-5)


def test_point_instancer_positions_and_orientations(tmp_path):
    s = _mixed()
    out = tmp_path / "inst.usdc"
    with UsdCache(out, fps=30) as cache:
        track = cache.body_instancer("/World/Bodies", s)
        for f in range(3):
            if f:
                s.advance(1 / 30, 4)
            track.write(f, s.positions(), s.orientations())
            cache.end_frame(f)
        x, q = s.positions(), s.orientations()
    st = Usd.Stage.Open(str(out))
    inst = UsdGeom.PointInstancer(st.GetPrimAtPath("/World/Bodies"))
    assert len(inst.GetPrototypesRel().GetTargets()) == 3  # box, sphere, capsule shared
    np.testing.assert_array_equal(inst.GetProtoIndicesAttr().Get(), [0, 1, 2, 0, 1, 2])
    np.testing.assert_allclose(np.array(inst.GetPositionsAttr().Get(2)), x, atol=1e-5)
    qs = np.array(
        [
            [o.GetImaginary()[0], o.GetImaginary()[1], o.GetImaginary()[2], o.GetReal()]
            for o in inst.GetOrientationsAttr().Get(2)
        ]
    )
    np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", qs, q)), 1.0, atol=2e-3)  # half precision
    # USD's own instance transforms agree with the bodies' rotations
    xf = inst.ComputeInstanceTransformsAtTime(2, 2)
    for b in range(s.count):
        M = np.array(xf[b], float)
        np.testing.assert_allclose(M[:3, :3].T, quat_to_matrix(q[b]), atol=3e-3)


def test_non_finite_pose_is_refused_and_no_file_is_left(tmp_path):
    s = _mixed()
    out = tmp_path / "bad.usdc"
    with pytest.raises(SimulationError, match=r"body_x\[2\] is not finite"):
        with UsdCache(out) as cache:
            track = cache.bodies("/World/Bodies", s)
            x = s.positions()
            x[2, 1] = np.nan
            track.write(0, x, s.orientations())
    assert not out.exists()


def test_tumble_scene_writes_body_for_60_s_and_flips_at_the_reference_times(tmp_path):
    mod = load_scene_module("tumble")
    cfg = mod.Config(device="cpu")
    assert (cfg.frames - 1) / cfg.fps >= 60.0 and cfg.fps == 30.0
    out = run_scene(mod.build(cfg), tmp_path / "tumble.usdc")
    st = Usd.Stage.Open(str(out))
    body = [p for p in st.Traverse() if p.GetName() == "Body"]
    assert len(body) == 1
    orient, trans = body[0].GetAttribute("xformOp:orient"), body[0].GetAttribute("xformOp:translate")
    assert orient.GetNumTimeSamples() == cfg.frames and trans.GetNumTimeSamples() == cfg.frames
    t = np.arange(cfg.frames) / cfg.fps
    q = np.array([[*o.GetImaginary(), o.GetReal()] for o in (orient.Get(f) for f in range(cfg.frames))])
    R = quat_to_matrix(q)
    L = np.diag([1.0, 2.0, 3.0]) @ np.array([0.01, 1.0, 0.01])
    pi_y = R[:, :, 1] @ L  # body-frame angular momentum about the intermediate axis
    z = np.flatnonzero(np.sign(pi_y[1:]) != np.sign(pi_y[:-1]))
    flips = t[z] + (t[1] - t[0]) * pi_y[z] / (pi_y[z] - pi_y[z + 1])
    assert len(flips) == 3
    assert flips[0] == pytest.approx(10.92, rel=0.02)
    np.testing.assert_allclose(np.diff(flips), 19.55, rtol=0.02)
    np.testing.assert_allclose(np.array(trans.Get(cfg.frames - 1)), [0.0, 3.0, 0.0], atol=1e-6)  # no forces


def test_warpanim_run_tumble_writes_the_body_prim(tmp_path, capsys):
    from warpanim.cli import main

    out = tmp_path / "F.usdc"
    assert main(["run", "tumble", "--out", str(out), "--frames", "31", "--no-progress", "--set", "device=cpu"]) in (
        0,
        None,
    )
    st = Usd.Stage.Open(str(out))
    prim = st.GetPrimAtPath("/World/Tumble/Body")
    assert prim.IsA(UsdGeom.Xform) and st.GetTimeCodesPerSecond() == 30.0
    q = prim.GetAttribute("xformOp:orient").Get(30)
    w = np.array([0.01, 1.0, 0.01])  # body starts aligned: after 1 s it has turned about 1 rad about y
    angle = 2 * np.arccos(min(1.0, abs(q.GetReal())))
    assert angle == pytest.approx(np.linalg.norm(w) * 1.0, abs=0.05)
