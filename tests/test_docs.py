"""The documentation runs: every Python block of README.md and docs/ runs alone, every quoted
benchmark figure comes from bench/results.json, and the site builds with ``mkdocs build --strict``."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(name: str):
    """Import ``scripts/NAME.py`` by path (scripts/ stays off sys.path for the other tests)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


docs_figures = _script("docs_figures")

SKIP = "# doc: skip"
COURSE = "WARPANIM_CSE169_DATA"


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def python_blocks():
    """``(file, first line, code)`` of every fenced ```python block."""
    for path in doc_files():
        text = path.read_text()
        for m in re.finditer(r"^```python\n(.*?)^```", text, re.M | re.S):
            yield path, text.count("\n", 0, m.start()) + 2, m.group(1)


BLOCKS = list(python_blocks())


def course_data() -> Path | None:
    d = Path(os.environ.get(COURSE) or ROOT.parent / "shared" / "data" / "cse169")
    return d if (d / "wasp.skel").is_file() else None


def test_the_docs_hold_python_examples():
    assert len(BLOCKS) >= 10
    assert sum(SKIP in code for _, _, code in BLOCKS) <= 2  # deliberate non-programs stay rare


@pytest.mark.parametrize("path,line,code", BLOCKS, ids=[f"{p.relative_to(ROOT)}:{line}" for p, line, _ in BLOCKS])
def test_every_python_block_runs_alone_from_an_empty_folder(path, line, code, tmp_path):
    if SKIP in code:
        pytest.skip(f"{path.name}:{line} is marked '{SKIP}'")
    env = dict(os.environ)
    data = course_data()
    if COURSE in code:
        if data is None:
            pytest.skip(f"{path.name}:{line} needs the course files ({COURSE} unset or without wasp.skel)")
        env[COURSE] = str(data)
    work = tmp_path / "empty"
    work.mkdir()
    script = tmp_path / "block.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{path.relative_to(ROOT)}:{line} failed:\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"


def test_every_quoted_figure_has_a_source_row_and_shows_its_value():
    results = docs_figures.load_results()
    problems = []
    for path in doc_files():
        problems += docs_figures.check(path, results)
    assert not problems, "\n".join(problems)


def test_a_figure_typed_by_hand_or_naming_a_missing_row_is_caught(tmp_path):
    results = docs_figures.load_results()
    page = tmp_path / "page.md"
    page.write_text(
        "Skinning is 9.9x faster. Marching cubes: <!-- bench:no_such_row:ratio -->2x<!-- /bench -->.\n"
        "```bash\nwarpanim run flag   # 12 ms in a code block is not prose\n```\n"
    )
    problems = docs_figures.check(page, results)
    assert any("9.9x" in p and "by hand" in p for p in problems)
    assert any("no_such_row" in p for p in problems)
    assert not any("12 ms" in p for p in problems)
    row = next(iter(docs_figures.rows(results)))
    value = docs_figures.value(results, row, "ratio")
    page.write_text(f"It is <!-- bench:{row}:ratio -->0.0x<!-- /bench --> faster.\n")
    assert any("stale" in p for p in docs_figures.check(page, results))
    docs_figures.fill(page, results)
    assert page.read_text() == f"It is <!-- bench:{row}:ratio -->{value}<!-- /bench --> faster.\n"
    assert not docs_figures.check(page, results)


@pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None,
    reason="the docs tools are not installed (pip install -e '.[dev]')",
)
def test_the_docs_site_builds_strictly(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-6000:]
    import warpanim

    mkdocs_hooks = _script("mkdocs_hooks")
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    missing = [n for n in warpanim.EXPORTS if f'id="{mkdocs_hooks._target(n)}"' not in api]
    assert not missing, f"public names without an API entry: {missing}"
    front = (tmp_path / "site" / "index.html").read_text()
    assert "Three examples" in front  # the front page is the README
