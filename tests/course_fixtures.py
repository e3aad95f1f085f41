"""Course-format files written by the tests themselves, so the course-file comparisons run
in a clone without ``../shared``: the built-in hexapod as ``.skel``/``.skin``
(:meth:`~warpanim.rig.creatures.Creature.write_course_files`), two ``.morph`` targets
for it, and a small ``.skel`` with boxes, limits and a pose outside them.

:func:`read_morph_f64` is an independent float64 reader of the ``.morph`` text (the
reference the blend-shape tests compare against; it shares no code with warpanim).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# A .skel exercising what the wasp lacks: boxes (asymmetric), limits, a pose beyond them,
# a fixed end joint, CRLF line ends. Boxes listed here, in depth-first order, are the oracle.
BOXES_SKEL = (
    "balljoint pelvis {\r\n"
    "  offset 0.1 0.9 -0.2\r\n"
    "  boxmin -0.25 -0.1 -0.15\r\n"
    "  boxmax 0.2 0.12 0.1\r\n"
    "  pose 0.1 -0.2 0.3\r\n"
    "  balljoint thigh {\r\n"
    "    offset 0.12 -0.1 0\r\n"
    "    boxmin -0.06 -0.45 -0.07\r\n"
    "    boxmax 0.05 0 0.08\r\n"
    "    rotxlimit -1.5 0.5\r\n"
    "    pose -2.5 0 0\r\n"
    "    balljoint shin {\r\n"
    "      offset 0 -0.45 0\r\n"
    "      boxmin -0.04 -0.4 -0.05\r\n"
    "      boxmax 0.04 0.0 0.05\r\n"
    "      rotxlimit 0 2.4\r\n"
    "      rotylimit 0 0\r\n"
    "      rotzlimit 0 0\r\n"
    "      pose 0.8 0.7 -0.3\r\n"
    "      joint toe { offset 0 -0.4 0.1 boxmin -0.03 -0.02 0 boxmax 0.03 0.02 0.12 }\r\n"
    "    }\r\n"
    "  }\r\n"
    "  balljoint spine {\r\n"
    "    offset 0 0.12 0\r\n"
    "    rotzlimit -0.4 0.4\r\n"
    "  }\r\n"
    "}\r\n"
)
BOXES = {  # joint: (boxmin, boxmax); spine has none: the format's default
    "pelvis": ((-0.25, -0.1, -0.15), (0.2, 0.12, 0.1)),
    "thigh": ((-0.06, -0.45, -0.07), (0.05, 0.0, 0.08)),
    "shin": ((-0.04, -0.4, -0.05), (0.04, 0.0, 0.05)),
    "toe": ((-0.03, -0.02, 0.0), (0.03, 0.02, 0.12)),
    "spine": ((-0.1, -0.1, -0.1), (0.1, 0.1, 0.1)),
}


# A limited chain in the course's layout (a ball root, ball links, a fixed end), unlike
# chain.skel in its lengths, uneven limits and an offset end marker.
CHAIN_SKEL = "".join(
    [
        "balljoint link_1 {\n  offset 0 0 0\n  rotxlimit -1.2 1.4\n  rotylimit -1.57 1.57\n  rotzlimit -1.0 1.3\n",
        *(
            f"  balljoint link_{k} {{\n  offset 0 {length} 0\n  rotxlimit -1.4 1.2\n  rotylimit -1.0 1.0\n"
            "  rotzlimit -1.3 1.1\n"
            for k, length in ((2, 0.9), (3, 0.8), (4, 0.7), (5, 0.6))
        ),
        "  joint end { offset 0 0.5 0 }\n",
        "}\n" * 5,
    ]
)


def _morph_text(idx, pos, nrm) -> str:
    rows = lambda a: "\n".join(f"  {i} " + " ".join(repr(float(c)) for c in v) for i, v in zip(idx, a))  # noqa: E731
    return f"positions {len(idx)} {{\n{rows(pos)}\n}}\nnormals {len(idx)} {{\n{rows(nrm)}\n}}\n"


def write_hexapod_files(folder) -> dict:
    """Write ``hexapod.skel``, ``hexapod.skin``, ``hexapod_a.morph`` (the head swells along its
    normals, which tilt) and ``hexapod_b.morph`` (the abdomen stretches back; overlaps ``a``
    on the neck) into ``folder``; returns ``{kind: path}``."""
    from warpanim.rig.creatures import creature

    folder = Path(folder)
    c = creature("hexapod", device="cpu")
    skel_path, skin_path = c.write_course_files(folder)
    sk, s = c.skeleton, c.skin
    p = s.rest_points.astype(np.float64)
    n = s.rest_normals / np.linalg.norm(s.rest_normals, axis=1, keepdims=True)
    heavy = s.joint_indices[np.arange(s.num_vertices), np.argmax(s.joint_weights, 1)]
    head, abdomen = sk.joint_names.index("head"), sk.joint_names.index("abdomen")
    thorax = sk.joint_names.index("thorax")
    zc = p[heavy == thorax, 2].mean()
    a = np.flatnonzero((heavy == head) | ((heavy == thorax) & (p[:, 2] > zc)))  # head and the front of the thorax
    b = np.flatnonzero((heavy == abdomen) | ((heavy == thorax) & (p[:, 2] > zc - 0.05)))
    rng = np.random.default_rng(11)
    pa = p[a] + 0.03 * n[a] * (1 + np.sin(7 * p[a, 0]))[:, None]
    na = n[a] + rng.normal(0, 0.2, (len(a), 3))
    pb = p[b] + np.array([0.0, 0.02, -0.06]) * (1 + p[b, 1:2])
    nb = n[b] + np.array([0.0, 0.3, 0.0])
    out = dict(skel=skel_path, skin=skin_path, morph_a=folder / "hexapod_a.morph", morph_b=folder / "hexapod_b.morph")
    out["morph_a"].write_text(_morph_text(a, pa, na))
    out["morph_b"].write_text(_morph_text(b, pb, nb))
    return out


def write_boxes_skel(folder) -> Path:
    path = Path(folder) / "boxes.skel"
    path.write_bytes(BOXES_SKEL.encode())
    return path


def write_chain_skel(folder) -> Path:
    path = Path(folder) / "chain.skel"
    path.write_text(CHAIN_SKEL)
    return path


def read_morph_f64(path, num_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(indices, target positions, target normals)`` of a ``.morph`` file in float64 (vertices
    listed with a position but no normal keep NaN normals, i.e. the base's)."""
    tok = Path(path).read_text().split()
    k, blocks = 0, {}
    while k < len(tok):
        key, count = tok[k], int(tok[k + 1])
        assert tok[k + 2] == "{", path
        vals = np.array(tok[k + 3 : k + 3 + 4 * count], dtype=np.float64).reshape(count, 4)
        assert tok[k + 3 + 4 * count] == "}", path
        blocks[key] = vals
        k += 4 + 4 * count
    idx = blocks["positions"][:, 0].astype(int)
    assert np.all((idx >= 0) & (idx < num_vertices))
    nrm = np.full((len(idx), 3), np.nan)
    if "normals" in blocks:
        where = {int(i): r for r, i in enumerate(blocks["normals"][:, 0])}
        for r, i in enumerate(idx):
            if int(i) in where:
                nrm[r] = blocks["normals"][where[int(i)], 1:]
    return idx, blocks["positions"][:, 1:], nrm


def blend_f64(points, normals, morphs, weights) -> tuple[np.ndarray, np.ndarray]:
    """``v' = v + sum_i phi_i (v_i - v)`` for positions and normals (FORMATS.md), float64;
    ``morphs`` as :func:`read_morph_f64` returns them. Normals are not renormalised."""
    p, n = np.array(points, dtype=np.float64), np.array(normals, dtype=np.float64)
    dp, dn = np.zeros_like(p), np.zeros_like(n)
    for (idx, tp, tn), w in zip(morphs, weights):
        dp[idx] += w * (tp - p[idx])
        has = ~np.isnan(tn[:, 0])
        dn[idx[has]] += w * (tn[has] - n[idx[has]])
    return p + dp, n + dn
