"""DOF mapping (the course's examples) and whole-rig evaluation."""

import math

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.io.cse169 import read_skel, read_skin
from warpanim.rig import DofMap, Joint, Morph, Rig, Skeleton, free_dofs, hinge_dof


def _hand():
    joints = [Joint("palm", -1, (0, 0, 0), free_dofs())]
    for f, x in enumerate((-0.02, 0.0, 0.02)):
        parent = 0
        for k in range(3):
            joints.append(
                Joint(
                    f"f{f}_{k}",
                    parent,
                    (x, 0.04, 0) if k == 0 else (0, 0.03, 0),
                    hinge_dof((1, 0, 0), lo=0.0, hi=1.6, name="bend"),
                )
            )
            parent = len(joints) - 1
    return Skeleton(joints, device="cpu")


def test_one_curl_dof_flexes_every_finger_joint_with_its_gain():
    hand = _hand()
    fingers = [n for n in hand.dof_names if n.endswith(".bend")]
    dm = DofMap(hand, ["curl"]).drive(fingers, "curl", gain=[1.0, 0.8, 0.6] * 3)
    dofs, _, _ = dm.evaluate([[0.5], [1.0], [3.0]])
    for k, name in enumerate(fingers):
        g = [1.0, 0.8, 0.6][k % 3]
        np.testing.assert_allclose(dofs[:, hand.dof_index(name)], [0.5 * g, 1.0 * g, 3.0 * g], rtol=1e-6)
    # the joints' own limits clamp in FK: curl 3.0 bends the first joints only to 1.6
    w = hand.fk(dofs)
    ref = hand.fk(hand.clamp(dofs))
    np.testing.assert_allclose(w, ref, atol=1e-6)
    tip = w[2, 3, :3, 3]  # f0_2 with 1.6, 1.6, 1.6 rad about x
    a = [1.6, 1.6, 1.6]
    y = 0.04 + 0.03 * math.cos(a[0]) + 0.03 * math.cos(a[0] + a[1])
    z = 0.03 * math.sin(a[0]) + 0.03 * math.sin(a[0] + a[1])
    np.testing.assert_allclose(tip, [-0.02, y, z], atol=1e-6)


def test_bend_dof_drives_the_elbow_and_a_corrective_shape(cse169):
    skel = read_skel(cse169 / "tube.skel")
    skin = read_skin(cse169 / "tube.skin", skel)
    rng = np.random.default_rng(0)
    idx = np.arange(0, skin.num_vertices, 3)
    skin.add_morph(Morph("bulge", skin.num_vertices, idx, rng.normal(0, 0.02, (len(idx), 3))))
    dm = DofMap(skel, ["bend"], morphs=["bulge"])
    dm.drive("elbow.rz", "bend")
    dm.drive_curve("morph:bulge", "bend", keys=[(0.0, 0.0), (1.5, 1.0)])
    rig = Rig(skel, skin, dm)
    for bend, weight in ((0.0, 0.0), (0.75, 0.5), (1.5, 1.0), (2.5, 1.0), (-1.0, 0.0)):
        dofs, mw, _ = dm.evaluate([[bend]])
        assert dofs[0, skel.dof_index("elbow.rz")] == pytest.approx(bend)
        assert (
            dofs[0, skel.dof_index("shoulder.rz")] == skel.pose_dofs()[skel.dof_index("shoulder.rz")]
        )  # undriven: pose
        assert mw[0, 0] == pytest.approx(weight)
        p, n = rig.evaluate([[bend]])
        q, m = skin.deform(skel.fk(dofs), mw)
        np.testing.assert_allclose(p, q, atol=1e-6)
        np.testing.assert_allclose(n, m, atol=1e-6)


def test_dofs_drive_a_colour_parameter():
    hand = _hand()
    dm = DofMap(hand, ["anger"], params={"red": 0.2, "green": 0.8})
    dm.drive_curve("param:red", "anger", keys=[(0, 0.2), (1, 1.0)])
    dm.drive("param:green", "anger", gain=-0.8, offset=0.8, lo=0.0, hi=1.0)
    _, _, params = dm.evaluate([[0.0], [0.5], [2.0]])
    np.testing.assert_allclose(params, [[0.2, 0.8], [0.6, 0.4], [1.0, 0.0]], atol=1e-6)


def test_driven_curve_is_piecewise_linear_between_keys_and_flat_beyond():
    hand = _hand()
    keys = [(-1.0, 0.5), (0.0, 0.0), (0.3, 1.2), (1.0, 1.0), (2.0, -0.4)]
    dm = DofMap(hand, ["x"], params={"y": 0.0}).drive_curve("param:y", "x", keys)
    xs = np.linspace(-3, 4, 701)
    _, _, y = dm.evaluate(xs[:, None])
    kx, ky = np.array(keys).T
    np.testing.assert_allclose(y[:, 0], np.interp(xs, kx, ky), atol=1e-6)
    # second differences vanish inside each span (linear), not at the keys
    inside = (xs > 0.32) & (xs < 0.98)
    assert np.abs(np.diff(y[inside, 0], 2)).max() < 1e-5


def test_expressions_chain_add_and_multiply_in_driver_order():
    hand = _hand()
    dm = DofMap(hand, ["a", "b"], params={"p": 0.0, "q": 0.0})
    dm.drive("param:p", "a", gain=2.0, offset=1.0, hi=4.0)  # p = min(2a + 1, 4)
    dm.drive("param:p", "b", mode="mul")  # p *= b
    dm.drive("param:q", "param:p", gain=0.5)  # q reads the result so far
    dm.drive("param:q", "a", mode="add")  # q += a
    _, _, pr = dm.evaluate([[1.0, 3.0], [5.0, 0.5]])
    np.testing.assert_allclose(pr, [[9.0, 5.5], [2.0, 6.0]], atol=1e-6)


@pytest.fixture(params=["hexapod", "wasp"])
def skinned(request):
    """``(skel, skin, prefix of the joints a driver flaps)``: the hexapod's course-format files
    (written by the tests, every clone) or the course's wasp (skipped without ../shared)."""
    if request.param == "hexapod":
        f = request.getfixturevalue("course_format")
        skel = read_skel(f["skel"])
        return skel, read_skin(f["skin"], skel), "hip"
    d = request.getfixturevalue("cse169")
    skel = read_skel(d / "wasp.skel")
    return skel, read_skin(d / "wasp.skin", skel), "wing"


def test_rig_without_dofmap_takes_dofs_then_morph_weights(skinned):
    skel, skin, _ = skinned
    rig = Rig(skel, skin)
    assert rig.num_inputs == skel.num_dofs
    poses = np.random.default_rng(2).uniform(-1, 1, (50, skel.num_dofs))
    p, n = rig.evaluate(poses)
    q, m = skin.deform(skel.fk(poses))
    np.testing.assert_array_equal(p, q)
    assert p.shape == (50, skin.num_vertices, 3)


def test_identity_map_with_an_extra_driver_matches_direct_skinning(skinned):
    skel, skin, flapping = skinned
    idx = np.arange(0, skin.num_vertices, 4)
    skin.add_morph(Morph("bulge", skin.num_vertices, idx, np.full((len(idx), 3), 0.01)))
    dm = DofMap.identity(skel, morphs=["bulge"], extra_inputs=["flap"])
    wings = [n for n in skel.dof_names if n.startswith(flapping) and n.endswith(".rz")]
    assert len(wings) >= 4
    dm.drive(wings, "flap", gain=0.5, mode="add")
    rig = Rig(skel, skin, dm)
    x = np.random.default_rng(5).uniform(-1, 1, (6, rig.num_inputs))
    dofs = x[:, : skel.num_dofs].copy()
    for w in wings:
        dofs[:, skel.dof_index(w)] += 0.5 * x[:, -1]
    p, n = rig.evaluate(x)
    q, m = skin.deform(skel.fk(dofs), x[:, skel.num_dofs : skel.num_dofs + 1])
    np.testing.assert_allclose(p, q, atol=1e-5)
    np.testing.assert_allclose(n, m, atol=1e-5)


def test_bad_dofmap_and_rig_inputs_are_refused(course_format):
    hand = _hand()
    with pytest.raises(ValidationError, match="unknown output 'nose.rx'"):
        DofMap(hand, ["a"]).drive("nose.rx", "a")
    with pytest.raises(ValidationError, match="unknown source 'b'"):
        DofMap(hand, ["a"]).drive("f0_0.bend", "b")
    with pytest.raises(ValidationError, match="key x values must increase"):
        DofMap(hand, ["a"]).drive_curve("f0_0.bend", "a", [(0, 0), (0, 1)])
    with pytest.raises(ValidationError, match="unknown output 'a'"):
        DofMap(hand, ["a"]).drive("a", "a")  # inputs are not outputs
    rig = Rig(hand)
    with pytest.raises(ValidationError, match=r"inputs\[0, 2\]: not finite"):
        rig.evaluate([[0, 0, np.nan] + [0] * (hand.num_dofs - 3)])
    other = read_skel(course_format["boxes"])
    with pytest.raises(ValidationError, match="different skeleton"):
        Rig(hand, dofmap=DofMap(other, ["a"]))
