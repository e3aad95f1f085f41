"""BVH motion capture in and out (Biovision Hierarchy, the format of the public mocap
libraries and of Blender's, MotionBuilder's and Mixamo's exports).

A file is a ``HIERARCHY`` of ``ROOT``/``JOINT`` blocks (``OFFSET x y z``,
``CHANNELS n name ...``, children, ``End Site { OFFSET ... }``) then
``MOTION``, ``Frames: F``, ``Frame Time: dt`` (s) and F lines of channel
values in hierarchy order. Rotation channels are degrees about the parent
frame's axes, composed in the listed order as matrices on column vectors:
``CHANNELS 3 Zrotation Xrotation Yrotation`` is ``R = Rz Rx Ry`` (the last
listed applies first). A joint's local transform is ``T(p) R`` where ``p`` is
its OFFSET, except that position channels replace the OFFSET's components on
their axes (as Blender's importer reads them, ``io_anim_bvh/import_bvh.py``),
on the root or any other joint.

In warpanim a joint's DOFs are its position channels (``tx ty tz``, in the
file's order, default value the OFFSET's component) then its rotation
channels in the order they apply (``rx ry rz`` for ``Zrotation Xrotation
Yrotation`` is ``ry rx rz``), in radians; the FK of
:class:`~warpanim.rig.skeleton.Skeleton` (``L = T(offset + t) R_m ... R_1``)
is then exactly the BVH transform. End Sites become DOF-less joints named
``<parent>_end``. Lengths are the file's units times ``scale`` (``0.01`` for
centimetres, ``0.0254`` for inches); axes are the file's (most are Y up).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import ParseError, ValidationError
from .atomic import commit, temp_sibling
from .tokens import Tokens

_AXIS = {"X": 0, "Y": 1, "Z": 2}
CHANNEL_NAMES = tuple(f"{a}{k}" for k in ("position", "rotation") for a in "XYZ")
MAX_DEPTH = 256
_UNIT = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _channel_dof(name: str) -> str:
    return ("t" if name.endswith("position") else "r") + name[0].lower()


def _read_joint(tok: Tokens, keyword: str, parent: int, out: list, depth: int) -> None:
    line = tok.line
    if depth > MAX_DEPTH:
        raise tok.error(f"joints nested more than {MAX_DEPTH} levels deep")
    if keyword == "End":
        site = tok.next("'Site'")
        if site != "Site":
            raise tok.error(f"expected 'End Site', got 'End {site}'", line)
        name = f"{out[parent]['name']}_end"
    else:
        if tok.peek() in (None, "{"):
            raise tok.error(f"{keyword}: expected a joint name")
        name = tok.next("a joint name")
    tok.expect("{", f"to open {keyword} {name}")
    j = dict(name=name, parent=parent, line=line, offset=None, channels=[], end=keyword == "End")
    index = len(out)
    out.append(j)
    while True:
        if tok.at_end():
            raise tok.error(f"unexpected end of file: {keyword} {name} opened at line {line} is missing its '}}'")
        kline = tok.line
        key = tok.next()
        if key == "}":
            break
        if key == "OFFSET":
            j["offset"] = tok.numbers(3, "a number after OFFSET")
        elif key == "CHANNELS" and not j["end"]:
            if j["channels"]:
                raise tok.error(f"{name}: CHANNELS given twice", kline)
            n = tok.count("a channel count")
            if n > 6:
                raise tok.error(f"CHANNELS {n}: a joint has at most 6 channels", kline)
            for _ in range(n):
                cl = tok.line
                c = tok.next("a channel name")
                if c not in CHANNEL_NAMES:
                    raise tok.error(f"unknown channel {c!r}; use Xposition ... Zrotation", cl)
                if c in j["channels"]:
                    raise tok.error(f"{name}: channel {c} listed twice", cl)
                j["channels"].append(c)
            if not n:
                j["channels"] = []
        elif key in ("JOINT", "End") and not j["end"]:
            _read_joint(tok, key, index, out, depth + 1)
        else:
            where = "an End Site" if j["end"] else f"{keyword} {name}"
            raise tok.error(f"unexpected {key!r} in {where}", kline)
    if j["offset"] is None:
        raise ParseError(tok.path, line, f"{keyword} {name}: no OFFSET")


def _frame_header(tok: Tokens, path):
    """``Frames: F`` and ``Frame Time: dt`` (also glued, ``Frames:120``); returns ``(F, dt, line)``."""
    line = tok.line
    t = tok.next("'Frames:'")
    if t == "Frames:":
        frames = tok.count("a frame count")
    elif t.startswith("Frames:"):
        tok.i -= 1
        tok.toks[tok.i] = t[len("Frames:") :]
        frames = tok.count("a frame count")
    else:
        raise tok.error(f"expected 'Frames:', got {t!r}", line)
    tline = tok.line
    t = tok.next("'Frame Time:'")
    t2 = tok.next("'Time:'") if t == "Frame" else ""
    if t != "Frame" or not t2.startswith("Time:"):
        raise tok.error(f"expected 'Frame Time:', got {(t + ' ' + t2).strip()!r}", tline)
    if t2 != "Time:":
        tok.i -= 1
        tok.toks[tok.i] = t2[len("Time:") :]
    dt = tok.number("a frame time")
    if not dt > 0:
        raise ParseError(path, tline, f"Frame Time: must be > 0 s, got {dt}")
    return frames, dt, line


def read_bvh(path, scale: float = 1.0, device=None):
    """Read a BVH file into ``(Skeleton, BakedClip)``.

    Args:
        path: the ``.bvh`` file (UTF-8 with or without BOM; LF, CRLF or CR line ends).
        scale: multiplies every length (OFFSETs and position channels): 0.01 reads
            centimetres as metres.

    Returns:
        ``skeleton`` with ``original_names`` the file's joint names
        (``mixamorig:Hips``; ``joint_names`` are USD-safe) and ``bvh_channels``
        (each joint's channels in file order, None for End Sites), and a
        :class:`~warpanim.anim.clip.BakedClip` of the DOF values with
        ``clip.evaluate(k * frame_time)`` frame ``k`` (``clip.frame_time`` is the
        file's, in seconds). Malformed files raise :class:`~warpanim.errors.ParseError`
        naming ``file:line``.
    """
    from ..anim.clip import BakedClip
    from ..rig.skeleton import DOF, Joint, Skeleton

    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValidationError(f"scale: must be a finite number > 0, got {scale!r}")
    tok = Tokens(path)
    line = tok.line
    if tok.next("'HIERARCHY'") != "HIERARCHY":
        raise tok.error("expected 'HIERARCHY' at the start of a BVH file", line)
    raw: list = []
    while tok.peek() == "ROOT":
        tok.next()
        _read_joint(tok, "ROOT", -1, raw, 1)
    if not raw:
        raise tok.error(f"expected 'ROOT', got {tok.peek()!r}" if not tok.at_end() else "no ROOT joint")
    line = tok.line
    got = tok.next("'MOTION'")
    if got != "MOTION":
        raise tok.error(f"expected 'MOTION' or another 'ROOT', got {got!r}", line)
    frames, dt, fline = _frame_header(tok, path)
    width = sum(len(j["channels"]) for j in raw)
    data = np.zeros((frames, width))
    for f in range(frames):
        if tok.at_end():
            raise tok.error(f"Frames: says {frames} but the file ends after {f} frames")
        row_line = tok.line
        for c in range(width):
            if tok.at_end() or tok.line != row_line:
                raise tok.error(f"frame {f} has {c} values; the hierarchy has {width} channels", row_line)
            data[f, c] = tok.number("a channel value")
        if not tok.at_end() and tok.line == row_line:
            raise tok.error(f"frame {f} has more than the hierarchy's {width} channel values")
    if not tok.at_end():
        raise tok.error(f"more data than Frames: {frames} (declared at line {fline})")
    if frames == 0:
        raise ParseError(path, fline, "Frames: 0; a clip needs at least one frame")

    joints, columns, defaults = [], [], []
    col = 0
    for j in raw:
        offset = [scale * v for v in j["offset"]]
        dofs, perm = [], []
        pos = [(k, c) for k, c in enumerate(j["channels"]) if c.endswith("position")]
        rot = [(k, c) for k, c in enumerate(j["channels"]) if c.endswith("rotation")]
        for k, c in pos:
            a = _AXIS[c[0]]
            dofs.append(DOF(_channel_dof(c), offset[a]))
            offset[a] = 0.0
            perm.append((col + k, scale))
        for k, c in reversed(rot):
            dofs.append(DOF(_channel_dof(c), 0.0))
            perm.append((col + k, math.pi / 180.0))
        col += len(j["channels"])
        columns += perm
        defaults += [d.value for d in dofs]
        with _at(path, j["line"]):
            joints.append(Joint(j["name"], j["parent"], tuple(offset), dofs))
    with _at(path, raw[0]["line"]):
        skeleton = Skeleton(joints, device=device, source=str(path))
    skeleton.bvh_channels = [None if j["end"] else list(j["channels"]) for j in raw]
    idx = np.array([c for c, _ in columns], dtype=np.int64)
    mul = np.array([m for _, m in columns])
    values = data[:, idx] * mul if len(idx) else np.zeros((frames, 0))
    if values.shape[1] == 0:
        raise ParseError(path, fline, "the hierarchy has no channels; nothing to animate")
    # position channels are the joint's translation; in the FK they add to the zeroed offset
    with _at(path, fline):
        clip = BakedClip(values, 1.0 / dt, 0.0, name=Path(path).stem, device=device)
    clip.frame_time = dt
    return skeleton, clip


class _at:
    def __init__(self, path, line):
        self.path, self.line = path, line

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if exc is not None and isinstance(exc, ValidationError) and not isinstance(exc, ParseError):
            raise ParseError(self.path, self.line, str(exc)) from None
        return False


# -- writing -------------------------------------------------------------------------


def _num(x) -> str:
    r = repr(float(x))
    return "0" if r in ("0.0", "-0.0") else r.removesuffix(".0") if r.endswith(".0") else r


def _joint_channels(skeleton, j: int) -> list[str]:
    """Joint j's BVH channels in file order (from the reader's record, else from its DOFs)."""
    dofs = [skeleton.dofs[d] for d in range(skeleton.dof_start[j], skeleton.dof_start[j + 1])]
    for d in dofs:
        if d.name not in ("tx", "ty", "tz", "rx", "ry", "rz") or d.axis != _UNIT[d.name[1]]:
            raise ValidationError(
                f"write_bvh: joint {skeleton.joint_names[j]} DOF {d.name} is not a coordinate-axis "
                "rotation or translation (BVH has only X/Y/Z position and rotation channels)"
            )
    trans = [d.name for d in dofs if d.kind == "translate"]
    rots = [d.name for d in dofs if d.kind == "rotate"]
    if len(set(trans)) != len(trans) or len(set(rots)) != len(rots):
        raise ValidationError(f"write_bvh: joint {skeleton.joint_names[j]} repeats a DOF axis")
    if dofs and [d.kind for d in dofs] != ["translate"] * len(trans) + ["rotate"] * len(rots):
        raise ValidationError(f"write_bvh: joint {skeleton.joint_names[j]}: translations must come before rotations")
    name = {"t": "position", "r": "rotation"}
    derived = [f"{n[1].upper()}{name['t']}" for n in trans] + [f"{n[1].upper()}{name['r']}" for n in reversed(rots)]
    rec = getattr(skeleton, "bvh_channels", None)
    if rec is not None and len(rec) == skeleton.num_joints and rec[j] is not None:
        mine = list(rec[j])
        want_t = [f"{n[1].upper()}position" for n in trans]
        want_r = [f"{n[1].upper()}rotation" for n in reversed(rots)]
        if [c for c in mine if c.endswith("position")] == want_t and [
            c for c in mine if c.endswith("rotation")
        ] == want_r:
            return mine
    return derived


def bvh_text(skeleton, clip, fps: float | None = None) -> str:
    """The BVH text of ``skeleton`` playing ``clip`` (see :func:`write_bvh`)."""
    frames, frame_time = _frames(skeleton, clip, fps)
    J = skeleton.num_joints
    children = [[] for _ in range(J)]
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            children[p].append(j)
    names = skeleton.original_names
    chans = [_joint_channels(skeleton, j) for j in range(J)]
    lines = ["HIERARCHY"]
    columns = []  # (dof index, added constant or None for a rotation) per written channel

    def is_end(j):
        p = skeleton.parents[j]
        return (
            p >= 0
            and not children[j]
            and skeleton.dof_start[j] == skeleton.dof_start[j + 1]
            and names[j] == f"{names[p]}_end"
        )

    def emit(j, depth):
        ind = "  " * depth
        dofs = list(range(skeleton.dof_start[j], skeleton.dof_start[j + 1]))
        offset = skeleton.offsets[j].copy()
        for d in dofs:
            if skeleton.dofs[d].kind == "translate":
                offset["xyz".index(skeleton.dofs[d].name[1])] += skeleton.dof_default[d]
        if is_end(j):
            lines.extend(
                [f"{ind}End Site", f"{ind}{{", f"{ind}  OFFSET {' '.join(_num(c) for c in offset)}", f"{ind}}}"]
            )
            return
        name = names[j] if names[j] else skeleton.joint_names[j]
        if any(c.isspace() for c in name) or "{" in name or "}" in name:
            name = skeleton.joint_names[j]
        lines.append(f"{ind}{'ROOT' if skeleton.parents[j] < 0 else 'JOINT'} {name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {' '.join(_num(c) for c in offset)}")
        lines.append(f"{ind}  CHANNELS {len(chans[j])}{''.join(' ' + c for c in chans[j])}")
        by_name = {skeleton.dofs[d].name: d for d in dofs}
        for c in chans[j]:
            d = by_name[_channel_dof(c)]
            # a position channel is the whole translation: the skeleton's offset plus the DOF
            columns.append((d, skeleton.offsets[j]["xyz".index(c[0].lower())] if c.endswith("position") else None))
        for c in children[j]:
            emit(c, depth + 1)
        lines.append(f"{ind}}}")

    for r in range(J):
        if skeleton.parents[r] < 0:
            emit(r, 0)
    lines.extend(["MOTION", f"Frames: {len(frames)}", f"Frame Time: {_num(frame_time)}"])
    idx = [d for d, _ in columns]
    vals = frames[:, idx]
    is_rot = np.array([m is None for _, m in columns], dtype=bool)
    vals[:, is_rot] = np.degrees(vals[:, is_rot])
    vals[:, ~is_rot] += np.array([m for _, m in columns if m is not None])
    lines.extend(" ".join(_num(v) for v in row) for row in vals)
    return "\n".join(lines) + "\n"


def _frames(skeleton, clip, fps):
    from ..anim.clip import BakedClip

    if clip.num_channels != skeleton.num_dofs:
        raise ValidationError(
            f"write_bvh: the clip has {clip.num_channels} channels, the skeleton {skeleton.num_dofs} DOFs"
        )
    if isinstance(clip, BakedClip) and fps is None:
        return clip.frames.astype(np.float64), getattr(clip, "frame_time", 1.0 / clip.fps)
    fps = 30.0 if fps is None else float(fps)
    if not fps > 0:
        raise ValidationError(f"fps: must be > 0, got {fps}")
    t0, t1 = clip.range
    n = int(np.floor((t1 - t0) * fps + 1e-9)) + 1
    return clip.evaluate(t0 + np.arange(n) / fps).astype(np.float64), 1.0 / fps


def write_bvh(path, skeleton, clip, fps: float | None = None) -> Path:
    """Write ``skeleton`` and ``clip`` as a BVH file, atomically; returns the path.

    Each joint's DOFs must be coordinate-axis translations (position channels)
    then rotations (``rx ry rz`` in any order; radians, written in degrees);
    DOF-less leaf joints named ``<parent>_end`` become End Sites; joints keep
    their ``original_names`` (a name with whitespace or braces, which BVH
    cannot hold, is written as its USD-safe ``joint_names`` entry). Channels keep
    the order the file was read with (``skeleton.bvh_channels``) where it
    agrees with the DOFs. A :class:`~warpanim.anim.clip.BakedClip` is written
    frame for frame (``Frame Time`` its ``frame_time`` or ``1 / fps``); other
    clips are sampled at ``fps`` (default 30) over their range. Numbers are
    shortest round-trip decimals, so :func:`read_bvh` reads back the same
    skeleton and frames (up to the degree conversion's last bit).
    """
    path = Path(path)
    text = bvh_text(skeleton, clip, fps)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(path)
    try:
        tmp.write_text(text)
        commit(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
