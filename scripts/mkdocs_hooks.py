"""MkDocs hooks (mkdocs.yml ``hooks:``): what the site's pages take from the code and the benchmark.

- ``index.md`` is README.md, its links into ``docs/`` made relative to the site.
- ``<!-- api -->`` becomes the API reference: one mkdocstrings entry for every public
  name in ``warpanim.EXPORTS`` (and the errors), grouped as ``warpanim/__init__.py``
  groups them, each pointing at the module that defines it.
- ``<!-- gallery -->`` becomes the scene gallery: each scene's description, its
  picture (``docs/images/gallery/NAME.png``, from ``scripts/gallery.py``) and its
  settings (``warpanim.scene_help``, the same table as ``warpanim run NAME --help``).
- Every benchmark figure ``<!-- bench:ROW:COLUMN -->...<!-- /bench -->`` is filled
  from bench/results.json; one that names no row is a warning, which fails a
  strict build. ``<!-- bench:start -->``/``<!-- bench:end -->`` get bench/results.md's table.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import io
import logging
import re
import sys
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if "docs_figures" not in sys.modules:  # its neighbour, by path (scripts/ is no package)
    _spec = importlib.util.spec_from_file_location("docs_figures", ROOT / "scripts" / "docs_figures.py")
    sys.modules["docs_figures"] = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(sys.modules["docs_figures"])
docs_figures = sys.modules["docs_figures"]

log = logging.getLogger("mkdocs.hooks.warpanim")


def _readme() -> str:
    text = (ROOT / "README.md").read_text()
    return re.sub(r"\]\(docs/", "](", text)


def export_groups() -> list[tuple[str, list[str]]]:
    """``[(group title, [name, ...])]`` in the order of ``warpanim/__init__.py``'s EXPORTS."""
    import warpanim

    src = (ROOT / "warpanim" / "__init__.py").read_text()
    body = src[src.index("EXPORTS = {") :]
    body = body[: body.index("\n}\n") + 3]
    groups: list[tuple[str, list[str]]] = []
    for tok in tokenize.generate_tokens(io.StringIO(body).readline):
        if tok.type == tokenize.COMMENT and not tok.line[: tok.start[1]].strip():
            groups.append((tok.string.lstrip("# ").strip(), []))
        elif tok.type == tokenize.STRING and tok.start[1] == 4 and groups:
            name = tok.string.strip("\"'")
            if name in warpanim.EXPORTS:
                groups[-1][1].append(name)
    groups.append(
        ("errors and devices", ["WarpanimError", "ConfigError", "ParseError", "SimulationError", "ValidationError"])
    )
    groups[-1][1].append("resolve_device")
    listed = {n for _, names in groups for n in names}
    missing = sorted(set(warpanim.EXPORTS) - listed)
    if missing:
        groups.append(("other", missing))
    return groups


def _target(name: str) -> str:
    """The dotted path of the object that ``warpanim.<name>`` is, where it is defined."""
    import warpanim

    obj = getattr(warpanim, name)
    if inspect.ismodule(obj):
        return obj.__name__
    if inspect.isclass(obj) or inspect.isfunction(obj):
        return f"{obj.__module__}.{obj.__qualname__}"
    module, _, attr = warpanim.EXPORTS[name].partition(":")
    return f"{module}.{attr or name}"


def api_reference() -> str:
    lines = []
    for title, names in export_groups():
        lines += [f"## {title[0].upper() + title[1:]}", ""]
        for name in names:
            target = _target(name)
            lines += [f"::: {target}", "    options:", "      show_root_full_path: false", ""]
            if target.rsplit(".", 1)[-1] != name:
                lines += [f"`warpanim.{name}` is `{target}`.", ""]
    return "\n".join(lines)


def gallery() -> str:
    from warpanim.scene import scene_names
    from warpanim.scene_help import description, settings

    lines = []
    for name in scene_names():
        mod = importlib.import_module(f"warpanim.scenes.{name}")
        lines += [f"## {name}", "", description(mod), ""]
        if (ROOT / "docs" / "images" / "gallery" / f"{name}.png").is_file():
            lines += [f"![{name}](images/gallery/{name}.png)", ""]
        lines += [f"`warpanim run {name}` (`warpanim run {name} --help` prints these settings):", ""]
        lines += ["| setting | type | default | unit | range | meaning |", "|---|---|---|---|---|---|"]
        for s in settings(mod.Config):
            cells = [s.name, s.type, repr(s.default), s.unit, s.range, s.meaning]
            lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri == "index.md":
        markdown = _readme()
    if "<!-- api -->" in markdown:
        markdown = markdown.replace("<!-- api -->", api_reference())
    if "<!-- gallery -->" in markdown:
        markdown = markdown.replace("<!-- gallery -->", gallery())
    results = docs_figures.load_results()

    def fill(m):
        value = docs_figures.value(results, m.group(1), m.group(2))
        if value is None:
            log.warning(f"{page.file.src_uri}: bench:{m.group(1)}:{m.group(2)} has no source row in bench/results.json")
            return m.group(3)
        return value

    markdown = docs_figures.MARKER.sub(fill, markdown)
    if docs_figures.START in markdown and docs_figures.END in markdown and docs_figures.TABLE.is_file():
        body = docs_figures.TABLE.read_text().split("\n", 2)[2].strip()
        head, rest = markdown.split(docs_figures.START, 1)
        markdown = f"{head}\n{body}\n{rest.split(docs_figures.END, 1)[1]}"
    return markdown
