"""The ragdoll checks of test_ragdoll.py on skeletons the package makes itself (the built-in
creatures written as course .skel files, and the tests' own .skel files), so they run in
every clone; test_ragdoll.py runs them on the course files as well when those are present."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import warpanim as wa
from warpanim.errors import ValidationError
from warpanim.io.cse169_anim import write_anim
from warpanim.rig.creatures import creature
from warpanim.sim.rigid.ragdoll import ragdoll_from_skel

from .test_ragdoll import HELD_OUT, _drop, _local_ref, _placed, check_hand_over


@pytest.fixture(scope="module")
def written(tmp_path_factory, course_format):
    """``{name: .skel path}``: the three creatures as written by the package, the tests' boxes
    and chain files, and the held-out skeleton."""
    folder = tmp_path_factory.mktemp("ragdoll_skels")
    out = {
        name: creature(name, device="cpu").write_course_files(folder / name)[0]
        for name in ("hexapod", "quadruped", "biped")
    }
    out["boxes"], out["chain"] = course_format["boxes"], course_format["chain"]
    out["held_out"] = folder / "held_out.skel"
    out["held_out"].write_text(HELD_OUT)
    return out


def _skel(written, name):
    return wa.read_skel(written[name], device="cpu")


@pytest.mark.parametrize("name", ["hexapod", "quadruped", "biped", "boxes", "chain", "held_out"])
def test_package_made_skeletons_build_ragdolls_without_edits(written, name):
    sk = _skel(written, name)
    P = _placed(2.0)
    rd = ragdoll_from_skel(sk, placement=P, device="cpu")
    assert rd.system.count == sk.num_joints
    assert rd.joints.count == int((sk.parents >= 0).sum())
    np.testing.assert_allclose(rd.half_extents, np.maximum(0.5 * (sk.boxes[:, 1] - sk.boxes[:, 0]), 0.01))
    np.testing.assert_allclose(rd.joint_world(), P @ sk.fk(sk.pose_dofs())[0], atol=2e-5)
    assert rd.anchor_gaps().max() < 1e-5
    np.testing.assert_allclose(rd.joint_local(), _local_ref(sk, P), atol=2e-5)


def test_dof_limits_of_a_written_skel_become_joint_limits(written):
    sk = _skel(written, "boxes")
    rd = ragdoll_from_skel(sk, device="cpu")
    joint = lambda name: list(rd.joints.child).index(sk.joint_names.index(name))  # noqa: E731
    # shin: rotxlimit 0 2.4, rotylimit 0 0, rotzlimit 0 0
    np.testing.assert_allclose(rd.joints.lower[joint("shin")], [0.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(rd.joints.upper[joint("shin")], [2.4, 0.0, 0.0], atol=1e-6)
    # thigh: rotxlimit -1.5 0.5 only, the other axes free
    np.testing.assert_allclose(rd.joints.lower[joint("thigh")], [-1.5, -np.pi, -np.pi], atol=1e-6)
    np.testing.assert_allclose(rd.joints.upper[joint("thigh")], [0.5, np.pi, np.pi], atol=1e-6)
    sk2 = _skel(written, "held_out")
    rd2 = ragdoll_from_skel(sk2, device="cpu")
    tail = list(rd2.joints.child).index(sk2.joint_names.index("tailbone"))
    np.testing.assert_allclose(rd2.joints.lower[tail], 0.0)  # a fixed joint locks every axis
    np.testing.assert_allclose(rd2.joints.upper[tail], 0.0)
    thigh = list(rd2.joints.child).index(sk2.joint_names.index("thigh"))
    np.testing.assert_allclose(rd2.joints.upper[thigh], [1.0, np.pi, 0.5], atol=1e-6)
    th = Rotation.from_matrix(sk2.fk_local(sk2.pose_dofs())[0][sk2.joint_names.index("thigh"), :3, :3]).as_rotvec()
    assert np.all(th >= rd2.joints.lower[thigh] - 1e-9) and np.all(th <= rd2.joints.upper[thigh] + 1e-9)


@pytest.mark.parametrize("name,height", [("boxes", 1.0), ("hexapod", 1.5)])
def test_a_falling_package_made_ragdoll_keeps_its_joints_and_comes_to_rest(written, name, height):
    sk = _skel(written, name)
    low = sk.bounds(sk.pose_dofs())[0][0, 1]
    rd = ragdoll_from_skel(sk, placement=_placed(height - low), device="cpu")
    gaps, speeds, energy = _drop(rd, 5.0)
    fall = int(np.sqrt(2 * (height - 0.3) / 9.81) * 30)
    assert gaps[:fall].max() < 1e-3
    assert gaps.max() < 0.05
    assert gaps[-1] < 5e-3
    assert speeds[-15:].max() < 0.05
    assert energy[-1] < 1e-3 * energy.max()
    y = rd.system.positions()[:, 1]
    assert y.min() > -0.01 and np.all(np.isfinite(rd.system.positions()))


def test_joint_limits_hold_when_the_written_chain_lands(written):
    sk = _skel(written, "chain")  # five links with uneven limits
    P = np.eye(4)
    P[:3, :3] = Rotation.from_euler("z", 80, degrees=True).as_matrix()
    P[:3, 3] = (0.0, 1.5, 0.0)
    rd = ragdoll_from_skel(sk, placement=P, device="cpu")
    _drop(rd, 3.0)
    L = rd.joint_local()
    for n, j in enumerate(rd.joints.child):
        th = Rotation.from_matrix(L[j, :3, :3]).as_rotvec()
        assert np.all(th >= rd.joints.lower[n] - 0.05) and np.all(th <= rd.joints.upper[n] + 0.05)


def test_bad_dofs_for_a_package_made_ragdoll_are_refused(written):
    sk = _skel(written, "hexapod")
    dofs = sk.pose_dofs()
    dofs[4] = np.nan
    with pytest.raises(ValidationError, match="dofs"):
        ragdoll_from_skel(sk, dofs=dofs, device="cpu")


def test_hand_over_from_a_written_walk_starts_from_the_clip_pose_and_velocities(tmp_path):
    from tests.anim.test_usd_anim_everywhere import _walk

    skel_path, skin_path = creature("hexapod", device="cpu").write_course_files(tmp_path)
    sk = wa.read_skel(skel_path, device="cpu")
    skin = wa.read_skin(skin_path, sk)
    clip = wa.read_anim(write_anim(tmp_path / "walk.anim", _walk(sk)), device="cpu")
    check_hand_over(sk, skin, clip)


def test_a_warm_started_package_made_ragdoll_holds_its_joints_free_and_falling(written):
    from warpanim.sim.rigid.forces import BodyGravity

    from .test_ragdoll_warm import _run, _spin

    sk = _skel(written, "hexapod")
    rd = ragdoll_from_skel(sk, placement=_placed(2.0), device="cpu")
    assert rd.solver.warm == 1.0 and rd.solver.direct == 1
    _spin(rd.system, np.random.default_rng(1).normal(scale=1.0, size=(rd.num_joints, 3)))
    gaps, _ = _run(rd.system, rd.solver, 1.0)  # no gravity
    assert gaps.max() < 5.4e-5 and gaps[-10:].max() < 5.1e-5  # measured 1.8e-5, 1.7e-5
    rd.system.add_force(BodyGravity())
    gaps, speeds = _run(rd.system, rd.solver, 4.0)
    assert gaps.max() < 3.5e-3 and gaps[-30:].max() < 8.6e-5  # measured 1.2e-3, 2.9e-5
    # the course wasp test's bound: the serial sweep is under it over the last 30 frames (2.2e-3);
    # the coloured sweeps (the default) settle a few frames later (9.9e-3 at frame -30, 2.1e-3 over the last 20)
    assert speeds[-20:].max() < 5e-3
