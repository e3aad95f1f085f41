"""Independent float64 numpy references for FK and skinning (the course's equations)."""

import numpy as np


def rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def fk_ball_skeleton(parents, offsets, dofs, free_root=True, fixed=()):
    """World matrices for a course skeleton: L = T(offset [+ t]) Rz Ry Rx, W = W_parent L;
    joints in ``fixed`` (the .skel's ``joint``) have no DOFs: L = T(offset)."""
    J = len(parents)
    W = np.zeros((J, 4, 4))
    k = 0
    for j in range(J):
        t = np.array(offsets[j], dtype=np.float64)
        if parents[j] < 0 and free_root:
            t = t + dofs[k : k + 3]
            k += 3
        x = y = z = 0.0
        if j not in fixed:
            x, y, z = dofs[k : k + 3]
            k += 3
        L = np.eye(4)
        L[:3, :3] = rz(z) @ ry(y) @ rx(x)
        L[:3, 3] = t
        W[j] = L if parents[j] < 0 else W[parents[j]] @ L
    assert k == len(dofs), (k, len(dofs))
    return W


def box_bounds(W, boxes):
    """Axis-aligned bounds of every joint's box ``[J, 2, 3]`` posed by world matrices ``W [J, 4, 4]``."""
    corners = np.array([[b[(c >> a) & 1][a] for a in range(3)] for b in boxes for c in range(8)]).reshape(-1, 8, 3)
    p = np.einsum("jab,jcb->jca", W[:, :3, :3], corners) + W[:, None, :3, 3]
    return p.reshape(-1, 3).min(0), p.reshape(-1, 3).max(0)


def lbs(points, normals, idx, w, world, bind):
    """v'' = sum w_i W_i B_i^-1 v', normals by the inverse transpose of the blend."""
    M = world @ np.linalg.inv(bind)
    A = np.einsum("vk,vkab->vab", w, M[idx])
    p = np.einsum("vab,vb->va", A[:, :3, :3], points) + A[:, :3, 3]
    n = np.einsum("vba,vb->va", np.linalg.inv(A[:, :3, :3]), normals)  # (A^-1)^T n
    return p, n / np.linalg.norm(n, axis=1, keepdims=True)
