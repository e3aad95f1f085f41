"""Readers for the CSE169 course's text formats: ``.skel``, ``.skin``, ``.morph``.

The formats are described in FORMATS.md (shipped beside the course data).
Keywords may appear in any order inside a block and take their defaults when
missing; every syntax or range error names the file and line.
"""

from __future__ import annotations

import contextlib
import math
import warnings

import numpy as np

from ..errors import ParseError, ValidationError
from .tokens import Tokens

_JOINT_KEYWORDS = ("balljoint", "joint")
_LIMIT_AXIS = {"rotxlimit": 0, "rotylimit": 1, "rotzlimit": 2}
MAX_DEPTH = 256  # joint nesting; deeper files are refused (the course's deepest is 12)


@contextlib.contextmanager
def _at(path, line: int):
    """Re-raise a :class:`ValidationError` from building the object as a ParseError at ``path:line``."""
    try:
        yield
    except ParseError:
        raise
    except ValidationError as exc:
        raise ParseError(path, line, str(exc)) from None


# -- .skel -------------------------------------------------------------------------
def _read_joint(tok: Tokens, kind: str, parent: int, out: list, depth: int = 1) -> None:
    line = tok.line
    if depth > MAX_DEPTH:
        raise tok.error(f"joints nested more than {MAX_DEPTH} levels deep")
    name = None
    if tok.peek() != "{":
        name = tok.next("a joint name")
    tok.expect("{", f"to open {kind} {name or ''}".rstrip())
    j = dict(
        kind=kind,
        name=name,
        parent=parent,
        line=line,
        offset=[0.0, 0.0, 0.0],
        boxmin=[-0.1, -0.1, -0.1],
        boxmax=[0.1, 0.1, 0.1],
        limits=[[-math.inf, math.inf] for _ in range(3)],
        pose=[0.0, 0.0, 0.0],
    )
    index = len(out)
    out.append(j)
    while True:
        if tok.at_end():
            raise tok.error(
                f"unexpected end of file: {kind} {name or '(unnamed)'} opened at line {line} is missing its '}}'"
            )
        kline = tok.line
        key = tok.next()
        if key == "}":
            return
        if key in ("offset", "boxmin", "boxmax", "pose"):
            j[key] = tok.numbers(3, f"a number after {key}")
        elif key in _LIMIT_AXIS:
            lo, hi = tok.numbers(2, f"a number after {key}")
            if lo > hi:
                raise tok.error(f"{key}: min {lo} is above max {hi}", kline)
            j["limits"][_LIMIT_AXIS[key]] = [lo, hi]
        elif key in _JOINT_KEYWORDS:
            _read_joint(tok, key, index, out, depth + 1)
        else:
            raise tok.error(f"unknown keyword {key!r} in {kind} {name or '(unnamed)'}", kline)


def read_skel(path, root: str = "free", device=None):
    """Read a ``.skel`` file into a :class:`~warpanim.rig.skeleton.Skeleton`.

    Joints are numbered depth first in file order (as ``.skin`` indices are).
    ``balljoint`` has DOFs rx, ry, rz (X applied first: ``L = T(offset) Rz Ry Rx``);
    ``joint`` is fixed. With ``root="free"`` (default) each root also gets
    translations tx, ty, tz ahead of its rotations, so the DOF vector matches a
    ``.anim`` clip's channels (3 root translations, then 3 rotations per joint);
    ``root="ball"`` keeps exactly the file's DOFs. Poses are clamped to limits.
    """
    from ..rig.skeleton import DOF, Joint, Skeleton

    if root not in ("free", "ball"):
        raise ValueError(f"root: expected 'free' or 'ball', got {root!r}")
    tok = Tokens(path)
    raw: list = []
    while not tok.at_end():
        line = tok.line
        key = tok.next()
        if key not in _JOINT_KEYWORDS:
            raise tok.error(f"expected 'balljoint' or 'joint', got {key!r}", line)
        _read_joint(tok, key, -1, raw)
    if not raw:
        raise ParseError(path, 1, "no joints in file")
    joints = []
    for j in raw:
        dofs = []
        if j["parent"] < 0 and root == "free":
            dofs += [DOF(n, 0.0) for n in ("tx", "ty", "tz")]
        if j["kind"] == "balljoint":
            for axis, n in enumerate(("rx", "ry", "rz")):
                lo, hi = j["limits"][axis]
                dofs.append(DOF(n, j["pose"][axis], lo, hi))
        with _at(path, j["line"]):
            joints.append(Joint(j["name"], j["parent"], j["offset"], dofs, box=(j["boxmin"], j["boxmax"])))
    with _at(path, raw[0]["line"]):
        return Skeleton(joints, device=device, source=str(path))


# -- .skin -------------------------------------------------------------------------
def read_skin(path, skeleton, normalize: bool = True):
    """Read a ``.skin`` file bound to ``skeleton`` into a :class:`~warpanim.rig.skin.Skin`.

    Weights that do not sum to 1 (by more than 1e-4) are normalised, with one
    warning that counts the vertices (``normalize=False`` refuses them
    instead); a vertex whose weights sum to 0 is always an error.
    """
    from ..rig.skin import Skin

    tok = Tokens(path)
    sec: dict = {}
    materials = []
    nj = skeleton.num_joints
    while not tok.at_end():
        line = tok.line
        key = tok.next()
        if key in ("positions", "normals", "texcoords"):
            n = tok.count(f"a count after {key}")
            width = 2 if key == "texcoords" else 3
            sec[key] = (np.array(tok.count_block(key, n, width, line), dtype=np.float64).reshape(n, width), line)
        elif key == "skinweights":
            n = tok.count("a count after skinweights")
            tok.expect("{", f"after skinweights {n}")
            rows, wlines = [], []
            for v in range(n):
                if tok.peek() == "}":
                    raise tok.error(f"skinweights: count says {n} but the block ends after {v}")
                wlines.append(tok.line)
                k = tok.integer("an attachment count")
                if k < 1:
                    raise tok.error(f"skinweights: vertex {v} has {k} attachments")
                pairs = []
                for _ in range(k):
                    jl = tok.line
                    jidx = tok.integer("a joint index")
                    w = tok.number("a weight")
                    if not 0 <= jidx < nj:
                        raise tok.error(f"vertex {v}: joint index {jidx} but the skeleton has {nj} joints", jl)
                    if not (w >= 0.0 and math.isfinite(w)):
                        raise tok.error(f"vertex {v}: weight {w} must be finite and >= 0", jl)
                    pairs.append((jidx, w))
                rows.append(pairs)
            if tok.peek() != "}":
                raise tok.error(f"skinweights: more values than the count {n} (block opened at line {line})")
            tok.next()
            sec["skinweights"] = (rows, wlines)
        elif key == "material":
            name = tok.next("a material name")
            tok.expect("{", f"after material {name}")
            mat = {"name": name, "texture": None, "first_triangle": 0}
            while tok.peek() != "}":
                kl = tok.line
                k = tok.next("a material keyword")
                if k == "texture":
                    mat["texture"] = tok.next("a texture file name")
                else:
                    raise tok.error(f"unknown keyword {k!r} in material {name}", kl)
                if tok.at_end():
                    raise tok.error(f"unexpected end of file in material {name}")
            tok.next()
            mat["first_triangle"] = len(sec["triangles"][0]) if "triangles" in sec else 0
            materials.append(mat)
        elif key == "triangles":
            n = tok.count("a count after triangles")
            tri_lines: list = []
            tris = np.array(tok.count_block(key, n, 3, line, tri_lines), dtype=np.float64).reshape(n, 3)
            if np.any(tris != np.round(tris)):
                raise tok.error(f"triangles: indices must be integers (block at line {line})", line)
            sec["triangles"] = (tris.astype(np.int64), tri_lines)
        elif key == "bindings":
            n = tok.count("a count after bindings")
            tok.expect("{", f"after bindings {n}")
            mats = []
            for b in range(n):
                if tok.peek() == "}":
                    raise tok.error(f"bindings: count says {n} but the block ends after {b}")
                tok.expect("matrix", "in bindings")
                tok.expect("{", "after matrix")
                vals = tok.numbers(12, "a matrix number")
                tok.expect("}", "to close the matrix (12 numbers)")
                m = np.eye(4)
                m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = vals[0:3], vals[3:6], vals[6:9], vals[9:12]
                mats.append(m)
            if tok.peek() != "}":
                raise tok.error(f"bindings: more matrices than the count {n}")
            tok.next()
            sec["bindings"] = (np.array(mats).reshape(n, 4, 4), line)
        else:
            raise tok.error(f"unknown keyword {key!r}", line)

    for need in ("positions", "skinweights", "triangles", "bindings"):
        if need not in sec:
            raise ParseError(path, tok.last_line, f"missing the {need} section")
    pos, _ = sec["positions"]
    nv = len(pos)
    for key in ("normals", "texcoords", "skinweights"):
        if key in sec and len(sec[key][0]) != nv:
            where = sec[key][1] if isinstance(sec[key][1], int) else sec[key][1][0] - 1
            raise ParseError(path, where, f"{key}: {len(sec[key][0])} entries but there are {nv} positions")
    tris, tri_lines = sec["triangles"]
    bad = np.flatnonzero((tris < 0).any(1) | (tris >= nv).any(1))
    if bad.size:
        t = int(bad[0])
        raise ParseError(path, tri_lines[t], f"triangle {t}: vertex index {tris[t].tolist()} out of range [0, {nv})")
    binds, bline = sec["bindings"]
    if len(binds) != nj:
        raise ParseError(path, bline, f"bindings: {len(binds)} matrices but the skeleton has {nj} joints")
    rows, wlines = sec["skinweights"]
    sums = np.array([sum(w for _, w in r) for r in rows])
    zero = np.flatnonzero(sums <= 0)
    if zero.size:
        v = int(zero[0])
        raise ParseError(path, wlines[v], f"vertex {v}: weights sum to 0")
    off = np.flatnonzero(np.abs(sums - 1.0) > 1e-4)
    if off.size:
        if not normalize:
            v = int(off[0])
            raise ParseError(
                path, wlines[v], f"vertex {v}: weights sum to {sums[v]:.6g}, not 1 ({off.size} vertices in all)"
            )
        warnings.warn(f"{path}: normalised the skin weights of {off.size} vertices that did not sum to 1", stacklevel=2)
    normals = sec["normals"][0] if "normals" in sec else None
    texcoords = sec["texcoords"][0] if "texcoords" in sec else None
    with _at(path, sec["positions"][1]):
        return Skin(
            skeleton,
            pos,
            rows,
            tris,
            binds,
            normals=normals,
            texcoords=texcoords,
            materials=materials,
            source=str(path),
        )


# -- .morph ------------------------------------------------------------------------
def read_morph(path, skin, name: str | None = None):
    """Read a ``.morph`` target for ``skin`` into a :class:`~warpanim.rig.morph.Morph`.

    Listed vertices get absolute target positions and normals; the deltas
    ``v_i - v_base`` are stored sparsely. Vertices listed with a position but
    no normal keep the base normal.
    """
    from pathlib import Path

    from ..rig.morph import Morph

    tok = Tokens(path)
    nv = skin.num_vertices
    data = {}
    while not tok.at_end():
        line = tok.line
        key = tok.next()
        if key not in ("positions", "normals"):
            raise tok.error(f"unknown keyword {key!r}", line)
        n = tok.count(f"a count after {key}")
        tok.expect("{", f"after {key} {n}")
        idx, vals = [], []
        for k in range(n):
            if tok.peek() == "}":
                raise tok.error(f"{key}: count says {n} but the block ends after {k}")
            il = tok.line
            i = tok.integer("a vertex index")
            if not 0 <= i < nv:
                raise tok.error(f"{key}: vertex index {i} but the skin has {nv} vertices", il)
            idx.append(i)
            vals.append(tok.numbers(3, f"a number in {key}"))
        if tok.peek() != "}":
            raise tok.error(f"{key}: more values than the count {n} (block opened at line {line})")
        tok.next()
        data[key] = (np.array(idx, dtype=np.int64), np.array(vals, dtype=np.float64).reshape(-1, 3), line)
    if "positions" not in data:
        raise ParseError(path, tok.last_line, "missing the positions section")
    with _at(path, data["positions"][2]):
        return Morph.from_targets(
            skin,
            *data["positions"][:2],
            normals=data["normals"][:2] if "normals" in data else None,
            name=name or Path(path).stem,
        )


# -- .anim -------------------------------------------------------------------------
def read_anim(path, device=None):
    """Read a ``.anim`` clip into a :class:`~warpanim.anim.clip.Clip`.

    Channel order is the course's: 3 root translations, then 3 rotations per
    joint in ``.skel`` order, which is the DOF order of
    ``read_skel(..., root="free")``. Keys must have strictly increasing times;
    unknown tangent or extrapolation rules, wrong counts and unsorted keys
    are errors naming the file and line.
    """
    from ..anim.channel import EXTRAPOLATIONS, TANGENTS, Channel
    from ..anim.clip import Clip

    tok = Tokens(path)
    line = tok.line
    if tok.next("'animation'") != "animation":
        raise tok.error("expected 'animation'", line)
    tok.expect("{", "after animation")
    time_range, declared, channels = None, None, []
    while True:
        if tok.at_end():
            raise tok.error("unexpected end of file: animation block is missing its '}'")
        kline = tok.line
        key = tok.next()
        if key == "}":
            break
        if key == "range":
            time_range = tuple(tok.numbers(2, "a number after range"))
            if time_range[0] > time_range[1]:
                raise tok.error(f"range: start {time_range[0]} is after end {time_range[1]}", kline)
        elif key == "numchannels":
            declared = (tok.count("a channel count"), kline)
        elif key == "channel":
            if tok.peek() != "{":
                tok.integer("a channel number")
            tok.expect("{", "to open a channel")
            extrap, keys, key_lines = ("constant", "constant"), None, []
            while True:
                if tok.at_end():
                    raise tok.error(
                        f"unexpected end of file: channel {len(channels)} opened at line {kline} is missing its '}}'"
                    )
                cl = tok.line
                k = tok.next()
                if k == "}":
                    break
                if k == "extrapolate":
                    extrap = (tok.next("an extrapolation rule"), tok.next("an extrapolation rule"))
                    for r in extrap:
                        if r not in EXTRAPOLATIONS:
                            raise tok.error(f"unknown extrapolation {r!r}; use one of {', '.join(EXTRAPOLATIONS)}", cl)
                elif k == "keys":
                    count = tok.count("a key count")
                    tok.expect("{", f"after keys {count}")
                    keys = []
                    for i in range(count):
                        if tok.peek() == "}":
                            raise tok.error(f"keys: count says {count} but the block ends after {i}")
                        key_lines.append(tok.line)
                        t = tok.number("a key time")
                        v = tok.number("a key value")
                        rules = []
                        for _ in range(2):
                            rl = tok.line
                            r = tok.next("a tangent rule")
                            if r not in TANGENTS:
                                try:
                                    r = float(r)
                                except ValueError:
                                    raise tok.error(
                                        f"unknown tangent rule {r!r}; use flat, linear, smooth or a number", rl
                                    ) from None
                            rules.append(r)
                        keys.append((t, v, *rules))
                    if tok.peek() != "}":
                        raise tok.error(f"keys: more values than the count {count}")
                    tok.next()
                else:
                    raise tok.error(f"unknown keyword {k!r} in channel", cl)
            if not keys:
                raise tok.error(f"channel {len(channels)} has no keys", kline)
            try:
                channels.append(Channel(keys, extrapolate=extrap, name=f"channel {len(channels)}"))
            except ValidationError as exc:
                bad = np.flatnonzero(np.diff([k[0] for k in keys]) <= 0)
                at = key_lines[int(bad[0]) + 1] if bad.size else kline
                raise ParseError(path, at, str(exc)) from None
        else:
            raise tok.error(f"unknown keyword {key!r} in animation", kline)
    if not tok.at_end():
        raise tok.error(f"unexpected {tok.peek()!r} after the animation block")
    if declared is not None and declared[0] != len(channels):
        raise ParseError(path, declared[1], f"numchannels says {declared[0]} but the file has {len(channels)} channels")
    from pathlib import Path

    with _at(path, 1):
        return Clip(channels, time_range, name=Path(path).stem, device=device)
