"""Writer for the CSE169 course's ``.anim`` format (the inverse of
:func:`~warpanim.io.cse169.read_anim`).

``animation { range t0 t1  numchannels N  channel { extrapolate IN OUT  keys K { t v tin tout ... } } ... }``;
tangent rules are ``flat``, ``linear``, ``smooth`` or a number (a fixed slope, units per second).
Numbers are written with Python's ``repr`` (shortest round-trip decimal), so ``read_anim`` reads
back exactly the keys written. The file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ValidationError
from .atomic import commit, temp_sibling


def _num(x) -> str:
    return repr(float(x))


def _rule(r) -> str:
    return r if isinstance(r, str) else _num(r)


def anim_text(clip) -> str:
    """The ``.anim`` text of a :class:`~warpanim.anim.clip.Clip` (its keyed channels and range)."""
    channels = getattr(clip, "channels", None)
    if not channels:
        raise ValidationError(f"write_anim: {type(clip).__name__} has no keyed channels (a Clip of Channels is needed)")
    t0, t1 = clip.range
    out = ["animation {", f"  range {_num(t0)} {_num(t1)}", f"  numchannels {len(channels)}"]
    for ch in channels:
        out.append("  channel {")
        out.append(f"    extrapolate {ch.extrapolate[0]} {ch.extrapolate[1]}")
        out.append(f"    keys {len(ch.times)} {{")
        for t, v, a, b in zip(ch.times, ch.values, ch.tin, ch.tout):
            out.append(f"      {_num(t)} {_num(v)} {_rule(a)} {_rule(b)}")
        out.append("    }")
        out.append("  }")
    out.append("}")
    return "\n".join(out) + "\n"


def write_anim(path, clip) -> Path:
    """Write ``clip`` as a course ``.anim`` file at ``path``; returns the path."""
    path = Path(path)
    text = anim_text(clip)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(path)
    tmp.write_text(text)
    commit(tmp, path)
    return path
