"""A scene's settings as text: name, type, default, unit, range and meaning of each ``Config`` field.

``warpanim run SCENE --help`` and the docs' scene gallery print this table. The
range and unit come from the field's metadata (``min``, ``max``, ``choices``,
``unit``, ``help``); a field without ``help`` takes the one-line meaning from
the comment that trails it in the source (read with :mod:`ast` and
:mod:`tokenize`), and a comment ending in ``, UNIT`` gives the unit.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import io
import re
import textwrap
import tokenize
import typing

# a unit in a field's comment: "..., m/s" or "... (m)" at the end, or "m/s, ..." / "m: ..." / "kg m^2" at the start
_U = r"(?:kg m\^2|kg/m\^3|m/s\^2|m\^2/s|N s/m|N/m|m/s|rad/s|frames/s|1/s|Hz|kg|m|s|N|Pa|deg|rad)"
_UNIT_AT = (
    re.compile(rf",\s*({_U})\s*$"),
    re.compile(rf"\(({_U})\)\s*$"),
    re.compile(rf"^({_U})(?:\s*[,:;]|\s*$)"),
)


def _unit(comment: str) -> str:
    for pattern in _UNIT_AT:
        m = pattern.search(comment)
        if m:
            return m.group(1)
    return "-"


@dataclasses.dataclass
class Setting:
    """One field of a scene's ``Config``."""

    name: str
    type: str
    default: object
    unit: str
    range: str
    meaning: str


def _type_name(kind) -> str:
    if isinstance(kind, str):
        return kind
    if isinstance(kind, type) and not typing.get_args(kind):
        return kind.__name__
    return str(kind).replace("typing.", "")


def _field_comments(cls) -> dict[str, str]:
    """``{field: comment}`` from the source of ``cls`` and its dataclass bases (nearest class wins)."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            src = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        out.update(_comments_in(src))
    return out


def _comments_in(src: str) -> dict[str, str]:
    tree = ast.parse(src)
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    comments: dict[int, str] = {}
    standalone: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            row = tok.start[0]
            comments[row] = tok.string.lstrip("#").strip()
            if not tok.line[: tok.start[1]].strip():
                standalone.add(row)
    out = {}
    stmts = [s for s in body if isinstance(s, (ast.AnnAssign, ast.Assign, ast.Expr, ast.FunctionDef))]
    for k, stmt in enumerate(stmts):
        if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
            continue
        rows = range(stmt.lineno, stmt.end_lineno + 1)
        text = [comments[r] for r in rows if r in comments and r not in standalone]
        nxt = stmts[k + 1].lineno if k + 1 < len(stmts) else 1 << 30
        r = stmt.end_lineno + 1
        while text and r < nxt and r in standalone:  # a comment continued on the lines below
            text.append(comments[r])
            r += 1
        if text:
            out[stmt.target.id] = " ".join(text)
    return out


def _range(meta) -> str:
    if "choices" in meta:
        return "one of " + ", ".join(str(c) for c in meta["choices"])
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None and hi is not None:
        return f"{lo:g}..{hi:g}"
    if lo is not None:
        return f">= {lo:g}"
    if hi is not None:
        return f"<= {hi:g}"
    return "-"


def settings(config_cls) -> list[Setting]:
    """The settings of a scene's ``Config`` class, in field order (the shared ones first)."""
    comments = _field_comments(config_cls)
    hints = typing.get_type_hints(config_cls)
    rows = []
    for f in dataclasses.fields(config_cls):
        meta = dict(f.metadata or {})
        meaning = meta.get("help") or comments.get(f.name, "")
        unit = meta.get("unit", "")
        unit = unit or _unit(meaning)
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = "(required)"
        rows.append(Setting(f.name, _type_name(hints.get(f.name, f.type)), default, unit, _range(meta), meaning))
    return rows


def settings_table(config_cls, width: int = 100) -> str:
    """The settings as aligned text: one line per field, the meaning wrapped below it when long."""
    rows = settings(config_cls)
    cells = [(s.name, s.type, _show(s.default), s.unit, s.range) for s in rows]
    heads = ("setting", "type", "default", "unit", "range")
    w = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    line = lambda c: "  ".join(x.ljust(w[i]) for i, x in enumerate(c)).rstrip()
    lead = sum(w) + 2 * len(w)
    out = [line(heads) + "  meaning"]
    for c, s in zip(cells, rows):
        first = line(c).ljust(lead)
        room = max(30, width - lead)
        parts = textwrap.wrap(s.meaning, room) or [""]
        out.append((first + parts[0]).rstrip())
        out.extend(" " * lead + p for p in parts[1:])
    return "\n".join(out)


def _show(value) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def description(module) -> str:
    """The first paragraph of a scene module's docstring, as one line."""
    doc = inspect.cleandoc(module.__doc__ or "")
    return " ".join(doc.split("\n\n", 1)[0].split())
