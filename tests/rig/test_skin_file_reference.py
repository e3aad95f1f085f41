"""Smooth skinning against a float64 reference that reads the .skin text itself (positions,
normals, the file's own skin weights normalised by the reference, bind matrices): nothing of
the package's packed, normalised influence tables is fed to the reference."""

import numpy as np
import pytest

from warpanim.io.cse169 import read_skel, read_skin


def read_skin_f64(path):
    """``(points, normals, [(joints, weights)] per vertex, bind [J, 4, 4])`` from the text."""
    tok = open(path).read().replace("{", " { ").replace("}", " } ").split()
    out, k = {}, 0
    while k < len(tok):
        key = tok[k]
        if key == "material":  # material NAME { ... }
            k = tok.index("}", k) + 1
            continue
        n = int(tok[k + 1])
        assert tok[k + 2] == "{", (path, key)
        k += 3
        if key in ("positions", "normals", "texcoords", "triangles"):
            width = {"texcoords": 2, "triangles": 3}.get(key, 3)
            out[key] = np.array(tok[k : k + width * n], dtype=np.float64).reshape(n, width)
            k += width * n
        elif key == "skinweights":
            rows = []
            for _ in range(n):
                m = int(tok[k])
                vals = np.array(tok[k + 1 : k + 1 + 2 * m], dtype=np.float64).reshape(m, 2)
                rows.append((vals[:, 0].astype(int), vals[:, 1]))
                k += 1 + 2 * m
            out[key] = rows
        elif key == "bindings":
            mats = []
            for _ in range(n):
                assert tok[k] == "matrix" and tok[k + 1] == "{"
                cols = np.array(tok[k + 2 : k + 14], dtype=np.float64).reshape(4, 3)
                B = np.eye(4)
                B[:3, :] = cols.T  # axis columns, then the translation
                mats.append(B)
                k += 15
            out[key] = np.array(mats)
        assert tok[k] == "}", (path, key, tok[k])
        k += 1
    return out["positions"], out["normals"], out["skinweights"], out["bindings"]


def _lbs(points, normals, influences, world, bind):
    M = world @ np.linalg.inv(bind)
    P, N = np.zeros_like(points), np.zeros_like(normals)
    for v, (js, ws) in enumerate(influences):
        A = np.einsum("k,kab->ab", ws / ws.sum(), M[js])
        P[v] = A[:3, :3] @ points[v] + A[:3, 3]
        N[v] = np.linalg.solve(A[:3, :3].T, normals[v])
    return P, N / np.linalg.norm(N, axis=1, keepdims=True)


@pytest.fixture(params=["hexapod", "wasp"])
def skin_files(request):
    if request.param == "hexapod":
        f = request.getfixturevalue("course_format")
        return f["skel"], f["skin"]
    d = request.getfixturevalue("cse169")
    return d / "wasp.skel", d / "wasp.skin"


def test_skinning_matches_float64_lbs_computed_from_the_skin_files_text(skin_files):
    skel_path, skin_path = skin_files
    skel = read_skel(skel_path)
    skin = read_skin(skin_path, skel)
    pts, nrm, infl, bind = read_skin_f64(skin_path)
    assert len(infl) == len(pts) == skin.num_vertices and len(bind) == skel.num_joints
    world = skel.fk(np.random.default_rng(5).uniform(-1.2, 1.2, (4, skel.num_dofs)))
    p, n = skin.deform(world)
    size = np.linalg.norm(pts.max(0) - pts.min(0))
    worst_p = worst_n = 0.0
    for k in range(len(world)):
        rp, rn = _lbs(pts, nrm, infl, world[k].astype(np.float64), bind)
        worst_p = max(worst_p, float(np.abs(p[k] - rp).max() / size))
        worst_n = max(worst_n, float(np.abs(n[k] - rn).max()))
    # measured 1.5e-7 and 1.9e-7 (hexapod), 6.4e-8 and 1.4e-7 (wasp), float32 against float64
    assert worst_p < 4.6e-7 and worst_n < 5.7e-7, (worst_p, worst_n)
