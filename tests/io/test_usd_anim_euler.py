"""The XYZ Euler decomposition used when a UsdSkel clip is read back as DOFs."""

import numpy as np

from warpanim.io.usd_anim import _euler_xyz


def _rot(axis: int, a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[:, axis, axis] = 1
    R[:, i, i], R[:, i, j], R[:, j, i], R[:, j, j] = c, -s, s, c
    return R


def _compose(x, y, z):
    return _rot(2, z) @ _rot(1, y) @ _rot(0, x)


def test_euler_angles_rebuild_float32_rotations_near_and_at_90_degree_pitch_to_1e_7():
    rng = np.random.default_rng(7)
    n = 20000
    x, z = rng.uniform(-np.pi, np.pi, (2, n))
    y = (np.pi / 2 - 10 ** rng.uniform(-9, 0, n)) * rng.choice([-1.0, 1.0], n)
    y[:16] = np.pi / 2  # exactly at the lock: only z - x is defined
    R = _compose(x, y, z).astype(np.float32).astype(np.float64)
    e = _euler_xyz(R)
    # asin-based pitch with separate atan2 roll and yaw was off by 2.4e-4 here (a ragdoll
    # tumbling through the lock showed it as 1.7e-5 of the model size in Blender's check)
    assert np.abs(_compose(*e.T) - R).max() < 1e-7


def test_euler_angles_recover_the_generating_angles_away_from_the_lock():
    rng = np.random.default_rng(8)
    x, z = rng.uniform(-3.1, 3.1, (2, 5000))
    y = rng.uniform(-1.4, 1.4, 5000)
    e = _euler_xyz(_compose(x, y, z))
    assert np.abs(e - np.stack([x, y, z], 1)).max() < 1e-9
