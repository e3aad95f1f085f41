"""Benchmark figures in the docs, filled from ``bench/results.json`` so prose and table agree.

A figure is written as a marker around its value::

    <!-- bench:ROW:COLUMN -->38.3x<!-- /bench -->

ROW is a row of the benchmark table (its first cell, e.g. ``cloth_implicit``) and
COLUMN one of ``ratio`` (all cores), ``ratio1`` (1 thread), ``ours``, ``ours1``,
``peer_time`` (each ``min / median``; add ``.min`` or ``.median`` for one), ``peer``
and ``what``. ``python scripts/docs_figures.py`` rewrites every marker's value in
README.md and docs/ (``scripts/bench.py`` runs it after each full run, with the
table between ``<!-- bench:start -->`` and ``<!-- bench:end -->``), and
``--check`` lists markers that name no row or show a stale value, and ratios or
times typed into prose by hand (code, inline code and the generated table are
not prose).
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results.json"
TABLE = ROOT / "bench" / "results.md"
COLUMNS = ("what", "ours1", "ours", "peer", "peer_time", "ratio1", "ratio")
MARKER = re.compile(r"<!-- bench:([A-Za-z0-9_.\-]+):([a-z_0-9]+(?:\.(?:min|median))?) -->(.*?)<!-- /bench -->", re.S)
START, END = "<!-- bench:start -->", "<!-- bench:end -->"
# figures that only a benchmark can give: ratios (6.6x) and times (38.6 ms, 15 us), jobs/min
BY_HAND = re.compile(r"(?<![\w.])\d[\d,]*(?:\.\d+)?(?:-\d+(?:\.\d+)?)?\s?(?:x(?![\w])|(?:ms|µs|us|ns)\b|jobs/min\b)")


def load_results(path: Path = RESULTS) -> dict:
    return json.loads(Path(path).read_text())


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split(" | ")]


def rows(results: dict) -> dict[str, dict[str, str]]:
    """``{row: {column: cell}}`` of every table line in the results (old 6-cell lines widened)."""
    out = {}
    for case in results.values():
        for line in case["lines"]:
            c = _cells(line)
            if len(c) == 6:  # stored before the 1-thread column: its times are 1-thread times
                c = c[:3] + ["-"] + c[3:5] + [c[5], "-"]
            if len(c) != 8:
                continue
            out[c[0]] = dict(zip(COLUMNS, c[1:]))
    return out


def value(results: dict, row: str, column: str) -> str | None:
    """The text of ``column`` in ``row``; None when there is no such row or column."""
    cells = rows(results).get(row)
    base, _, part = column.partition(".")
    if cells is None or base not in cells:
        return None
    text = cells[base]
    if part:
        halves = [h.strip() for h in text.split(" / ")]
        if len(halves) != 2:
            return None
        text = halves[0] if part == "min" else halves[1]
    return None if text == "-" else text


def _prose(text: str) -> str:
    """``text`` with code blocks, inline code, comments, markers and the generated table blanked."""
    blank = lambda m: re.sub(r"[^\n]", " ", m.group(0))
    if START in text and END in text:
        text = re.sub(re.escape(START) + r".*?" + re.escape(END), blank, text, flags=re.S)
    text = re.sub(r"^(```|~~~).*?^\1", blank, text, flags=re.S | re.M)
    text = MARKER.sub(blank, text)
    text = re.sub(r"<!--.*?-->", blank, text, flags=re.S)
    return re.sub(r"`[^`\n]*`", blank, text)


def check(path: Path, results: dict) -> list[str]:
    """Problems in one file: markers naming no row or column, stale values, figures typed by hand."""
    text = Path(path).read_text()
    name = Path(path).name
    problems = []
    for m in MARKER.finditer(text):
        row, column, shown = m.groups()
        line = text.count("\n", 0, m.start()) + 1
        want = value(results, row, column)
        if want is None:
            problems.append(f"{name}:{line}: bench:{row}:{column} has no source row in bench/results.json")
        elif shown != want:
            problems.append(f"{name}:{line}: bench:{row}:{column} shows {shown!r}, stale (the results say {want!r})")
    prose = _prose(text)
    for m in BY_HAND.finditer(prose):
        line = prose.count("\n", 0, m.start()) + 1
        problems.append(f"{name}:{line}: {m.group(0)!r} typed by hand: quote it with <!-- bench:ROW:COLUMN -->")
    return problems


def fill(path: Path, results: dict) -> bool:
    """Rewrite every marker's value in ``path`` from the results; True when the file changed."""
    text = Path(path).read_text()

    def sub(m):
        want = value(results, m.group(1), m.group(2))
        return m.group(0) if want is None else f"<!-- bench:{m.group(1)}:{m.group(2)} -->{want}<!-- /bench -->"

    new = MARKER.sub(sub, text)
    if TABLE.is_file() and START in new and END in new:
        body = TABLE.read_text().split("\n", 2)[2].strip()  # the table without its title
        head, rest = new.split(START, 1)
        new = f"{head}{START}\n{body}\n{END}{rest.split(END, 1)[1]}"
    if new == text:
        return False
    tmp = Path(path).with_suffix(".tmp")
    tmp.write_text(new)
    os.replace(tmp, path)
    return True


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    results = load_results()
    if "--check" in argv:
        problems = [p for f in doc_files() for p in check(f, results)]
        print("\n".join(problems) or "every figure has its source row")
        return 1 if problems else 0
    for f in doc_files():
        if fill(f, results):
            print(f"updated {f.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
