"""The skeleton-dependent blend checks of test_player_and_blend.py (clamp, mirror, rotation
mask) on .skel files the package and the tests write, so they run in every clone."""

import numpy as np
import warp as wp

from warpanim.anim import MirrorMap, clamp, mirror
from warpanim.anim.blend import rotation_mask
from warpanim.io.cse169 import read_skel
from warpanim.io.cse169_write import skel_text
from warpanim.rig.creatures import creature


def test_clamp_uses_a_written_skeletons_limits(course_format):
    skel = read_skel(course_format["boxes"])  # limits on some axes, none on others, a pose beyond them
    x = np.random.default_rng(3).uniform(-5, 5, (4, skel.num_dofs))
    out = clamp(wp.array(x, dtype=float, device="cpu"), skel).numpy()
    np.testing.assert_allclose(out, np.clip(x, skel.dof_min, skel.dof_max), atol=1e-6)
    assert (out != x.astype(np.float32)).any() and (out == x.astype(np.float32)).any()


def _mirrorable_hexapod(tmp_path):
    # the course's naming (hip_01_l / hip_01_r) for the built-in hexapod's legs
    sk = creature("hexapod", device="cpu").skeleton
    text = skel_text(sk)
    for k in (1, 2, 3):
        text = text.replace(f"_L{k} ", f"_0{k}_l ").replace(f"_R{k} ", f"_0{k}_r ")
    path = tmp_path / "hexapod_lr.skel"
    path.write_text(text)
    return read_skel(path)


def test_mirroring_a_written_hexapod_twice_is_the_identity_and_swaps_left_and_right(tmp_path):
    skel = _mirrorable_hexapod(tmp_path)
    m = MirrorMap(skel)
    assert m.partner[skel.joint_names.index("hip_01_l")] == skel.joint_names.index("hip_01_r")
    assert sum(m.partner[j] != j for j in range(skel.num_joints)) == 18  # every leg joint has a partner
    x = np.random.default_rng(1).uniform(-1, 1, (4, skel.num_dofs))
    X = wp.array(x, dtype=float, device="cpu")
    np.testing.assert_array_equal(mirror(mirror(X, m), m).numpy(), X.numpy())
    w = skel.fk(x)
    wm = skel.fk(mirror(X, m).numpy())
    S = np.diag([-1.0, 1.0, 1.0])
    for j, pj in enumerate(m.partner):
        np.testing.assert_allclose(wm[:, pj, :3, 3], w[:, j, :3, 3] @ S, atol=1e-5)


def test_rotation_mask_marks_the_rotation_dofs_of_a_written_creature(tmp_path):
    skel = _mirrorable_hexapod(tmp_path)
    m = rotation_mask(skel)
    assert m[:3].sum() == 0 and m[3:].all()
    np.testing.assert_array_equal(m, (np.asarray(skel.dof_kind) == 0).astype(m.dtype))
