"""Writers for the CSE169 course's ``.skel`` and ``.skin`` formats (see FORMATS.md).

Numbers are written with Python's ``repr`` (shortest round-trip decimal), so
:func:`~warpanim.io.cse169.read_skel` / :func:`~warpanim.io.cse169.read_skin`
read back exactly what was written. Files are written atomically.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ValidationError
from .atomic import commit, temp_sibling

_BALL = ["rx", "ry", "rz"]
_FREE = ["tx", "ty", "tz", "rx", "ry", "rz"]


def _num(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_num(c) for c in v)


def _write(path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(path)
    tmp.write_text(text)
    commit(tmp, path)
    return path


def skel_text(skeleton) -> str:
    """The ``.skel`` text of ``skeleton``.

    Joints must be in depth-first order (as the reader numbers them); each has
    no DOFs (written ``joint``) or the ball joint's rx, ry, rz (``balljoint``);
    a root may also have the free root's tx, ty, tz (at 0) ahead of them, which
    ``read_skel(root="free")`` adds back.
    """
    sk = skeleton
    J = sk.num_joints
    children = [[] for _ in range(J)]
    roots = []
    for j, p in enumerate(sk.parents):
        (roots if p < 0 else children[p]).append(j)
    order = []
    stack = list(reversed(roots))
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    if order != list(range(J)):
        raise ValidationError("write_skel: joints must be in depth-first order (the .skel reader numbers them so)")
    lines = []

    def emit(j, depth):
        pad = "  " * depth
        dofs = sk.dofs[sk.dof_start[j] : sk.dof_start[j + 1]]
        names = [d.name for d in dofs]
        axes_ok = all(d.kind == ("rotate" if d.name[0] == "r" else "translate") for d in dofs) and np.allclose(
            [d.axis for d in dofs] if dofs else np.zeros((0, 3)),
            np.tile(np.eye(3), (len(dofs) // 3, 1)) if len(dofs) in (3, 6) else np.zeros((len(dofs), 3)),
        )
        free_root = sk.parents[j] < 0 and names == _FREE
        if names and not ((names == _BALL or free_root) and axes_ok):
            raise ValidationError(
                f"write_skel: joint {sk.joint_names[j]} has DOFs {names}; the format holds ball joints (rx, ry, rz)"
            )
        if free_root:
            if any(d.value != 0 or d.min != -math.inf or d.max != math.inf for d in dofs[:3]):
                raise ValidationError(f"write_skel: root {sk.joint_names[j]}'s translations must be 0 and unlimited")
            dofs = dofs[3:]
        kind = "balljoint" if dofs else "joint"
        name = sk.original_names[j] or sk.joint_names[j]
        lines.append(f"{pad}{kind} {name} {{")
        lines.append(f"{pad}  offset {_vec(sk.offsets[j])}")
        lines.append(f"{pad}  boxmin {_vec(sk.boxes[j, 0])}")
        lines.append(f"{pad}  boxmax {_vec(sk.boxes[j, 1])}")
        for axis, d in zip("xyz", dofs):
            if d.min != -math.inf or d.max != math.inf:
                lines.append(f"{pad}  rot{axis}limit {_num(d.min)} {_num(d.max)}")
        if dofs:
            lines.append(f"{pad}  pose {_vec([d.value for d in dofs])}")
        for c in children[j]:
            emit(c, depth + 1)
        lines.append(f"{pad}}}")

    for r in roots:
        emit(r, 0)
    return "\n".join(lines) + "\n"


def write_skel(path, skeleton) -> Path:
    """Write ``skeleton`` as a course ``.skel`` file (atomically); see :func:`skel_text`."""
    return _write(path, skel_text(skeleton))


def skin_text(skin) -> str:
    """The ``.skin`` text of ``skin``: positions, normals, skin weights (non-zero influences),
    texcoords when present, triangles and the bind matrices (axis columns, then translation)."""
    p, n = skin.rest_points, skin.rest_normals
    out = [f"positions {len(p)} {{"]
    out += [f"  {_vec(v)}" for v in p]
    out += ["}", f"normals {len(n)} {{"]
    out += [f"  {_vec(v)}" for v in n]
    out += ["}", f"skinweights {len(p)} {{"]
    for idx, w in zip(skin.joint_indices, skin.joint_weights):
        keep = w > 0
        pairs = " ".join(f"{int(i)} {_num(x)}" for i, x in zip(idx[keep], w[keep]))
        out.append(f"  {int(keep.sum())} {pairs}")
    out.append("}")
    if skin.texcoords is not None:
        out.append(f"texcoords {len(p)} {{")
        out += [f"  {_vec(v)}" for v in skin.texcoords]
        out.append("}")
    for m in skin.materials:
        if m.get("first_triangle", 0) != 0:
            raise ValidationError("write_skin: only a material on the first triangle is supported")
        out.append(f"material {m['name']} {{" + (f" texture {m['texture']}" if m.get("texture") else "") + " }")
    t = skin.triangles
    out.append(f"triangles {len(t)} {{")
    out += [f"  {a} {b} {c}" for a, b, c in t]
    out += ["}", f"bindings {len(skin.bind_matrices)} {{"]
    for b in skin.bind_matrices:
        out.append(f"  matrix {{ {_vec(b[:3, 0])}  {_vec(b[:3, 1])}  {_vec(b[:3, 2])}  {_vec(b[:3, 3])} }}")
    out.append("}")
    return "\n".join(out) + "\n"


def write_skin(path, skin) -> Path:
    """Write ``skin`` as a course ``.skin`` file (atomically); see :func:`skin_text`."""
    return _write(path, skin_text(skin))
