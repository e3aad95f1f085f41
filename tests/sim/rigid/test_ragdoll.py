"""Ragdolls from course skeletons: every course .skel (and a held-out one) builds without
edits, joints sit on their anchors with the DOF limits, a falling ragdoll keeps its
joints together and comes to rest, limits hold, the hand-over from a clip starts from
the clip's pose and velocities, and the ragdoll scene writes one continuous character."""

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from scipy.spatial.transform import Rotation

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.rig.skeleton import Joint, Skeleton, ball_dofs
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.joints import BallJoints
from warpanim.sim.rigid.ragdoll import fit_boxes_to_skin, ragdoll_from_skel

# a skeleton the ragdoll code has never seen: unnamed and fixed joints, limits, odd keyword order
HELD_OUT = """balljoint pelvis {
  boxmax 0.15 0.1 0.1
  boxmin -0.15 -0.1 -0.1
  rotylimit -0.5 0.5
  balljoint { offset 0 0.1 0 boxmin -0.1 0 -0.08 boxmax 0.1 0.4 0.08 }
  joint tailbone { offset 0 -0.1 0.1 boxmin -0.02 -0.02 0 boxmax 0.02 0.02 0.3 }
  balljoint thigh {
    offset 0.1 -0.1 0 pose 0.3 0 0.2
    boxmin -0.05 -0.4 -0.05 boxmax 0.05 0 0.05
    rotxlimit -1 1 rotzlimit 0 0.5
  }
}
"""


def _placed(y):
    P = np.eye(4)
    P[1, 3] = y
    return P


def _skel(cse169, name):
    return wa.read_skel(cse169 / f"{name}.skel", device="cpu")


@pytest.mark.parametrize("name", ["wasp", "test", "chain", "tube", "head"])
def test_course_skeletons_build_without_edits(cse169, tmp_path, name):
    # the held-out skeleton and the package's own run in every clone (test_ragdoll_everywhere.py)
    sk = _skel(cse169, name)
    P = _placed(2.0)
    rd = ragdoll_from_skel(sk, placement=P, device="cpu")
    J = sk.num_joints
    assert rd.system.count == J
    assert rd.joints.count == int((sk.parents >= 0).sum())
    np.testing.assert_allclose(rd.half_extents, np.maximum(0.5 * (sk.boxes[:, 1] - sk.boxes[:, 0]), 0.01))
    # bodies reproduce the skeleton's FK, and every joint's two anchors coincide
    np.testing.assert_allclose(rd.joint_world(), P @ sk.fk(sk.pose_dofs())[0], atol=2e-5)
    if rd.joints.count:
        assert rd.anchor_gaps().max() < 1e-5
    np.testing.assert_allclose(rd.joint_local(), _local_ref(sk, P), atol=2e-5)


def _local_ref(sk, P):
    L = sk.fk_local(sk.pose_dofs())[0].astype(np.float64)
    L[sk.parents < 0] = P @ L[sk.parents < 0]
    return L


def test_dof_limits_become_joint_limits(cse169, tmp_path):
    sk = _skel(cse169, "test")
    rd = ragdoll_from_skel(sk, device="cpu")
    knee = list(rd.joints.child).index(sk.joint_names.index("knee_r"))
    # rotxlimit -2 0, rotylimit 0 0, rotzlimit 0 0; the pose (-3, 1, 2) clamps to (-2, 0, 0)
    np.testing.assert_allclose(rd.joints.lower[knee], [-2.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(rd.joints.upper[knee], [0.0, 0.0, 0.0], atol=1e-6)
    head = list(rd.joints.child).index(sk.joint_names.index("head"))  # no limits in the file
    np.testing.assert_allclose(rd.joints.lower[head], -np.pi)
    path = tmp_path / "h.skel"
    path.write_text(HELD_OUT)
    sk2 = wa.read_skel(path, device="cpu")
    rd2 = ragdoll_from_skel(sk2, device="cpu")
    tail = list(rd2.joints.child).index(sk2.joint_names.index("tailbone"))
    np.testing.assert_allclose(rd2.joints.lower[tail], 0.0)  # a fixed joint locks every axis
    np.testing.assert_allclose(rd2.joints.upper[tail], 0.0)
    thigh = list(rd2.joints.child).index(sk2.joint_names.index("thigh"))
    np.testing.assert_allclose(rd2.joints.upper[thigh], [1.0, np.pi, 0.5], atol=1e-6)  # no rotylimit: free
    # the pose's rotation vector (x 0.3, z 0.2 combined) lies inside the limits
    th = Rotation.from_matrix(sk2.fk_local(sk2.pose_dofs())[0][sk2.joint_names.index("thigh"), :3, :3]).as_rotvec()
    assert np.all(th >= rd2.joints.lower[thigh] - 1e-9) and np.all(th <= rd2.joints.upper[thigh] + 1e-9)


def _drop(rd, seconds, fps=30, substeps=8):
    rd.system.add_force(BodyGravity())
    gaps, speeds, energy = [], [], []
    for _ in range(int(seconds * fps)):
        rd.system.advance(1 / fps, substeps)
        gaps.append(rd.anchor_gaps().max())
        speeds.append(np.abs(rd.system.state.body_v.numpy()[: rd.num_joints]).max())
        energy.append(rd.system.kinetic_energy()[: rd.num_joints].sum())
    return np.array(gaps), np.array(speeds), np.array(energy)


@pytest.mark.parametrize("name,height", [("test", 1.0), ("wasp", 1.5)])
def test_falling_ragdoll_keeps_its_joints_and_comes_to_rest(cse169, name, height):
    sk = _skel(cse169, name)
    low = sk.bounds(sk.pose_dofs())[0][0, 1]
    rd = ragdoll_from_skel(sk, placement=_placed(height - low), device="cpu")
    gaps, speeds, energy = _drop(rd, 5.0)
    fall = int(np.sqrt(2 * (height - 0.3) / 9.81) * 30)  # frames before the lowest box nears the ground
    assert gaps[:fall].max() < 1e-3  # free fall: the joints hold to a millimetre
    assert gaps.max() < 0.05  # through the impact: within 5 cm
    assert gaps[-1] < 5e-3
    assert speeds[-15:].max() < 0.05  # at rest over the last half second
    assert energy[-1] < 1e-3 * energy.max()
    y = rd.system.positions()[:, 1]
    assert y.min() > -0.01 and np.all(np.isfinite(rd.system.positions()))


def test_joint_limits_hold_when_the_chain_lands(cse169):
    sk = _skel(cse169, "chain")  # five links, every axis limited to +-1.57
    q = Rotation.from_euler("z", 80, degrees=True).as_matrix()
    P = np.eye(4)
    P[:3, :3] = q
    P[:3, 3] = (0.0, 1.5, 0.0)
    rd = ragdoll_from_skel(sk, placement=P, device="cpu")
    _drop(rd, 3.0)
    L = rd.joint_local()
    for n, j in enumerate(rd.joints.child):
        th = Rotation.from_matrix(L[j, :3, :3]).as_rotvec()
        assert np.all(th >= rd.joints.lower[n] - 0.05) and np.all(th <= rd.joints.upper[n] + 0.05)


def test_hand_over_starts_from_the_clip_pose_and_velocities(cse169):
    sk = _skel(cse169, "wasp")
    skin = wa.read_skin(cse169 / "wasp.skin", sk)
    clip = wa.read_anim(cse169 / "wasp_walk.anim", device="cpu")
    check_hand_over(sk, skin, clip)


def check_hand_over(sk, skin, clip):
    """A ragdoll built from ``clip`` at 1.3 s starts from its pose and velocities (also run on
    package-made files by test_ragdoll_everywhere.py)."""
    P = _placed(5.0)
    world = lambda t: P[None] @ sk.fk(clip.evaluate([t]))[0].astype(np.float64)  # noqa: E731
    t, h = 1.3, 1e-3
    rd = ragdoll_from_skel(sk, dofs=clip.evaluate([t])[0], placement=P, boxes=fit_boxes_to_skin(skin), device="cpu")
    rd.set_pose(world(t), world(t - h), world(t + h), 2 * h)
    # the pose is the clip's: joint matrices and the skin agree
    np.testing.assert_allclose(rd.joint_world(), world(t), atol=2e-5)
    p_rd = skin.deform(rd.world_from_local(rd.joint_local())[None])[0]
    p_clip = skin.deform(world(t)[None])[0]
    assert np.abs(p_rd - p_clip).max() < 1e-4
    # velocities are the clip's derivatives (a finer difference agrees)
    x_a, _ = rd.body_poses(world(t - h / 4))
    x_b, _ = rd.body_poses(world(t + h / 4))
    v = rd.system.state.body_v.numpy()
    np.testing.assert_allclose(v, (x_b - x_a) / (h / 2), atol=2e-3)
    assert np.abs(v).max() > 0.3  # the legs swing: not a trivial zero
    # momenta follow the velocities
    np.testing.assert_allclose(rd.system.state.body_P.numpy(), rd.system.model.mass_host[:, None] * v, rtol=1e-5)
    # one frame on, free of the ground, the skin moves on with the clip's motion (no jump)
    rd.system.add_force(BodyGravity())
    rd.system.advance(1 / 30, 8)
    p_next = skin.deform(rd.world_from_local(rd.joint_local())[None])[0]
    assert np.abs(p_next - skin.deform(world(t + 1 / 30)[None])[0]).max() < 0.05
    assert np.abs(p_next - p_rd).max() > 1e-3


def test_bad_ragdoll_input_is_refused(cse169):
    sk = Skeleton([Joint("a", -1, (0, 0, 0), ball_dofs(), box=((0.1, 0, 0), (-0.1, 1, 1)))], device="cpu")
    with pytest.raises(ValidationError, match="joint a: boxmin"):
        ragdoll_from_skel(sk, device="cpu")
    wasp = _skel(cse169, "wasp")
    dofs = wasp.pose_dofs()
    dofs[4] = np.nan
    with pytest.raises(ValidationError, match="dofs"):
        ragdoll_from_skel(wasp, dofs=dofs, device="cpu")
    with pytest.raises(ValidationError, match="to itself"):
        BallJoints([0], [0], [(0, 0, 0)], [(0, 0, 0)])


def test_ragdoll_scene_writes_one_continuous_skinned_character(cse169, tmp_path):
    from warpanim.scene import load_scene_module, run_scene

    mod = load_scene_module("ragdoll")
    cfg = mod.Config(device="cpu", frames=8, switch_time=0.1)
    out = run_scene(mod.build(cfg), tmp_path / "ragdoll.usdc")
    st = Usd.Stage.Open(str(out))
    anim = st.GetPrimAtPath("/World/Wasp/Anim")
    assert anim.GetAttribute("rotations").GetNumTimeSamples() == 8
    states = [st.GetPrimAtPath("/World/Wasp").GetAttribute("warpanim:state").Get(f) for f in range(8)]
    assert states[:3] == ["walk"] * 3 and states[-1] == "ragdoll"
    baked = UsdGeom.Mesh(st.GetPrimAtPath("/World/WaspBaked"))
    pts = np.array([np.array(baked.GetPointsAttr().Get(f)) for f in range(8)])
    step = np.abs(np.diff(pts, axis=0)).max(axis=(1, 2))
    assert step.max() < 0.1  # no frame-to-frame jump at the switch (frame 3)
    body = st.GetPrimAtPath("/World/RagdollBodies")
    assert UsdGeom.Imageable(body).GetPurposeAttr().Get() == UsdGeom.Tokens.guide


def test_joint_damping_decays_relative_spin_exponentially_and_keeps_angular_momentum():
    from warpanim.sim.rigid.bodies import RigidBodyBuilder, RigidBodySolver
    from warpanim.sim.rigid.ragdoll import JointDamping

    b = RigidBodyBuilder()
    b.add_sphere(0.2, mass=2.0, w=(0.0, 3.0, 1.0))
    b.add_sphere(0.3, mass=5.0, x=(1, 0, 0), w=(1.0, -1.0, 0.0))
    joints = BallJoints([0], [1], [(0.5, 0, 0)], [(-0.5, 0, 0)])
    rate = 1.5
    s = b.build(solver=RigidBodySolver(stages=[JointDamping(joints, rate)]), device="cpu")
    L0 = s.state.body_L.numpy().astype(float).sum(0)
    w0 = s.state.body_w.numpy().astype(float)
    s.advance(1.0, 100)
    w1 = s.state.body_w.numpy().astype(float)
    np.testing.assert_allclose(w1[1] - w1[0], (w0[1] - w0[0]) * np.exp(-rate * 1.0), rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(s.state.body_L.numpy().astype(float).sum(0), L0, atol=1e-5)


def test_rotation_vector_matches_scipy():
    from warpanim.sim.rigid.ragdoll import rotation_vector

    r = Rotation.random(500, random_state=3)
    np.testing.assert_allclose(rotation_vector(r.as_matrix()), r.as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(rotation_vector(np.eye(3)), 0.0)


def test_ragdoll_scene_wasp_falls_down_the_stairs(cse169):
    from warpanim.scene import load_scene_module

    mod = load_scene_module("ragdoll")
    sc = mod.build(mod.Config(device="cpu", frames=180))
    rd, J = sc.ragdoll, sc.skel.num_joints
    start = None
    gaps = []
    for f in range(1, 180):
        sc.advance(f)
        if sc.switched:
            start = sc.ragdoll.system.positions()[0].copy() if start is None else start
            gaps.append(rd.anchor_gaps().max())
    end = rd.system.positions()[:J]
    assert start[1] > sc.top  # walking on the platform at the switch
    assert end[0, 1] < sc.top - 1.0 and end[0, 0] > sc.edge_x + 1.0  # down the flight, past its edge
    assert end[:, 1].min() > -0.01 and max(gaps) < 0.05
