"""Gradients through Rig.evaluate_device (FK, blend shapes, linear blend skinning) on a tape."""

import numpy as np
import pytest
import warp as wp

import warpanim as wa
from warpanim.rig import DofMap, Morph


@pytest.fixture(scope="module")
def biped():
    c = wa.creature("biped", device="cpu")
    return c.skeleton, c.skin


def interior_pose(sk, rng):
    """A random pose whose DOFs sit inside their limits (the clamp's kinks are not crossed)."""
    lo = np.maximum(sk.dof_min, sk.pose_dofs() - 1.0)
    hi = np.minimum(sk.dof_max, sk.pose_dofs() + 1.0)
    return lo + (hi - lo) * rng.uniform(0.1, 0.9, sk.num_dofs)


def points_loss(rig, inputs, g):
    b = rig.evaluate_device(wp.array(inputs[None], dtype=float, device="cpu", requires_grad=True))
    return float((b["points"].numpy()[0].astype(np.float64) * g).sum())


def tape_gradient(rig, inputs, g):
    x = wp.array(inputs[None], dtype=float, device="cpu", requires_grad=True)
    with wp.Tape() as tape:
        b = rig.evaluate_device(x)
    tape.backward(grads={b["points"]: wp.array(g[None].astype(np.float32), dtype=wp.vec3, device="cpu")})
    return x.grad.numpy()[0].astype(np.float64), b


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_points_gradient_reaches_the_dofs_and_matches_central_differences(biped, seed):
    sk, skin = biped
    rig = wa.Rig(sk, skin)
    rng = np.random.default_rng(seed)
    d = interior_pose(sk, rng)
    g = rng.normal(size=(skin.num_vertices, 3))
    grad, _ = tape_gradient(rig, d, g)
    moving = sk.dof_max > sk.dof_min  # a locked DOF (a knee's rx, ry) has no gradient
    assert np.abs(grad[moving]).min() > 0 and np.all(grad[~moving] == 0)
    eps = 1e-3
    fd = np.array(
        [(points_loss(rig, d + eps * e, g) - points_loss(rig, d - eps * e, g)) / (2 * eps) for e in np.eye(sk.num_dofs)]
    )
    assert np.linalg.norm(grad - fd) <= 0.01 * np.linalg.norm(fd)


def test_differentiable_evaluation_gives_the_same_points_and_normals(biped):
    sk, skin = biped
    rig = wa.Rig(sk, skin)
    d = interior_pose(sk, np.random.default_rng(5))[None]
    p, n = rig.evaluate(d)
    b = rig.evaluate_device(wp.array(d, dtype=float, device="cpu", requires_grad=True))
    np.testing.assert_allclose(b["points"].numpy(), p, atol=2e-6)
    np.testing.assert_allclose(b["normals"].numpy(), n, atol=2e-5)
    np.testing.assert_allclose(b["world"].numpy(), sk.fk(d), atol=2e-6)


def test_blend_shape_weights_get_gradients_too():
    c = wa.creature("biped", device="cpu")  # a fresh creature: the morph stays in this test
    sk, skin = c.skeleton, c.skin
    rng = np.random.default_rng(7)
    idx = np.arange(0, skin.num_vertices, 3)
    skin.add_morph(Morph("bulge", skin.num_vertices, idx, rng.normal(0, 0.02, (len(idx), 3))))
    rig = wa.Rig(sk, skin)
    x = np.concatenate([interior_pose(sk, rng), [0.4]])
    g = rng.normal(size=(skin.num_vertices, 3))
    grad, b = tape_gradient(rig, x, g)
    p, _ = rig.evaluate(x[None])
    np.testing.assert_allclose(b["points"].numpy(), p, atol=2e-6)
    eps = 1e-2
    e = np.zeros_like(x)
    e[-1] = 1.0
    fd = (points_loss(rig, x + eps * e, g) - points_loss(rig, x - eps * e, g)) / (2 * eps)
    assert grad[-1] == pytest.approx(fd, rel=0.01)


def test_paths_without_an_adjoint_raise_instead_of_a_zero_gradient(biped):
    sk, skin = biped
    x = wp.zeros((1, sk.num_dofs), dtype=float, device="cpu", requires_grad=True)
    with pytest.raises(wa.GradientError, match="DOF map"):
        wa.Rig(sk, skin, DofMap.identity(sk)).evaluate_device(x)
    dq = wa.Skin(
        sk,
        skin.rest_points,
        (skin.joint_indices, skin.joint_weights),
        skin.triangles,
        skin.bind_matrices,
        skinning_method="dualQuaternion",
    )
    with pytest.raises(wa.GradientError, match="dualQuaternion"):
        wa.Rig(sk, dq).evaluate_device(x)
    with wp.Tape():  # the in-place, thread-split kernels refuse a tape when gradients are asked
        with pytest.raises(wa.GradientError, match="fk_tape"):
            sk.fk_device(x)
        world = wp.zeros((1, sk.num_joints), dtype=wp.mat44, device="cpu", requires_grad=True)
        points = wp.zeros((1, skin.num_vertices), dtype=wp.vec3, device="cpu")
        with pytest.raises(wa.GradientError, match="deform_tape"):
            skin.deform_device(skin.skinning_matrices(world), skin.morph_weight_array(None, 1), points)


def test_hand_reaches_a_marker_by_gradient_descent_like_the_dls_solver(biped):
    sk, skin = biped
    rig = wa.Rig(sk, skin)
    hand = sk.joint_names.index("hand_L")
    arm = np.array([k for k, n in enumerate(sk.dof_names) if n.startswith(("shoulder_L.", "elbow_L."))])
    rest = sk.pose_dofs().astype(np.float64)
    hidden = rest.copy()
    hidden[arm] += 0.3
    marker = sk.joint_positions(sk.clamp(hidden[None]))[0, hand]
    assert np.linalg.norm(sk.joint_positions(rest[None])[0, hand] - marker) > 0.05
    d = rest.copy()
    iterations = 0
    while iterations < 400:
        x = wp.array(d[None], dtype=float, device="cpu", requires_grad=True)
        with wp.Tape() as tape:
            world = rig.evaluate_device(x)["world"]
        err = world.numpy()[0, hand, :3, 3].astype(np.float64) - marker
        if np.linalg.norm(err) < 1e-3:
            break
        seed = np.zeros((1, sk.num_joints, 4, 4), dtype=np.float32)
        seed[0, hand, :3, 3] = 2.0 * err  # d |p - marker|^2 / d W[hand]
        tape.backward(grads={world: wp.array(seed, dtype=wp.mat44, device="cpu")})
        d[arm] -= 2.0 * x.grad.numpy()[0, arm]
        iterations += 1
    assert np.linalg.norm(err) < 1e-3 and iterations < 400  # measured: 242 iterations
    locked = [k for k in range(sk.num_dofs) if k not in set(arm)]
    dls = wa.ik.solve(sk, rest[None], "hand_L", marker[None], method="dls", locked=locked)
    assert dls.error[0] < 1e-3  # the DLS solver reaches it too, in far fewer (second-order) steps
    assert dls.iterations[0] < iterations
    np.testing.assert_allclose(sk.joint_positions(d[None])[0, hand], marker, atol=1e-3)
