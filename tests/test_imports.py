"""The import graph of warpanim, read from the source with ``ast`` (function-local imports too).

A cycle hidden behind a function-local import still couples the modules in
it (neither can be read, tested or replaced alone), so every import
statement counts. ``usd-core`` (``pxr``) is imported only by ``warpanim/io``
and ``warpanim/render``, so that the kernels, rigs, animation and
simulations import on a machine without it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# source folder -> the package it installs as (pyproject's package-dir)
TREES = {"warpanim": "warpanim", "kernels": "warpanim.kernels", "scenes": "warpanim.scenes"}
PXR_ALLOWED = ("warpanim.io", "warpanim.render")


def _modules() -> dict[str, tuple[Path, bool]]:
    """``{module name: (file, is_package)}`` for every module of the three trees."""
    out = {}
    for folder, package in TREES.items():
        base = ROOT / folder
        for f in sorted(base.rglob("*.py")):
            rel = f.relative_to(base).with_suffix("").parts
            is_pkg = rel[-1] == "__init__"
            parts = rel[:-1] if is_pkg else rel
            out[".".join((package, *parts))] = (f, is_pkg)
    return out


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _imports(name: str, path: Path, is_pkg: bool):
    """``(line, absolute module name)`` of every import statement in the file, at any depth."""
    package = name if is_pkg else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, ()
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            yield node.lineno, mod, tuple(a.name for a in node.names)


def _graph():
    """Edges ``importer -> module`` between warpanim's own modules.

    ``from P import x`` is an edge to ``P.x`` where that is a module, else to
    ``P``; importing ``a.b.c`` also runs the packages ``a`` and ``a.b``
    (implicitly: except the importer's own, which are already running; an
    explicit ``import warpanim`` from inside it still counts).
    """
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    pxr = []
    for name, (path, is_pkg) in mods.items():
        for line, mod, names in _imports(name, path, is_pkg):
            if mod == "pxr" or mod.startswith("pxr."):
                pxr.append((name, f"{path.relative_to(ROOT)}:{line}"))
                continue
            targets = [f"{mod}.{n}" for n in names if f"{mod}.{n}" in mods] or [mod]
            for t in targets:
                while t and t not in mods:  # `import warpanim.io.usd_skel.X`: the deepest module
                    t = t.rpartition(".")[0]
                if not t:
                    continue
                running = set(_ancestors(name)) | {name}  # already executing when this one runs
                edges[name].update(d for d in _ancestors(t) if d in mods and d not in running)
                if t != name:
                    edges[name].add(t)
    return mods, edges, pxr


def _find_cycle(edges):
    """One cycle as a list of modules, or None (iterative DFS, three colours)."""
    colour = {m: 0 for m in edges}
    for start in sorted(edges):
        if colour[start]:
            continue
        stack = [(start, iter(sorted(edges[start])))]
        path = [start]
        colour[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                colour[node] = 2
                stack.pop()
                path.pop()
            elif colour[nxt] == 1:
                return path[path.index(nxt) :] + [nxt]
            elif colour[nxt] == 0:
                colour[nxt] = 1
                stack.append((nxt, iter(sorted(edges[nxt]))))
                path.append(nxt)
    return None


def test_the_graph_sees_every_tree_and_relative_and_local_imports():
    mods, edges, _ = _graph()
    assert {"warpanim", "warpanim.kernels.rig.skeleton", "warpanim.scenes.crowd", "warpanim.io.usd_cache"} <= set(mods)
    assert "warpanim.kernels.rig.skeleton" in edges["warpanim.rig.skeleton"]  # from ..kernels import skeleton as K
    assert "warpanim" in edges["warpanim.scenes.crowd"]  # import warpanim as wa
    assert "warpanim.io.usd_cache" in edges["warpanim.scene"]  # a function-local import


def test_no_import_cycle_inside_warpanim_even_through_function_local_imports():
    _, edges, _ = _graph()
    cycle = _find_cycle(edges)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_a_planted_cycle():
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_pxr_is_imported_only_under_warpanim_io_and_render():
    _, _, pxr = _graph()
    bad = [where for name, where in pxr if not any(name == p or name.startswith(p + ".") for p in PXR_ALLOWED)]
    assert bad == [], f"pxr imported outside warpanim/io and warpanim/render: {bad}"
    assert any(name.startswith("warpanim.io.") for name, _ in pxr)  # the scan does see pxr imports


# the domains of warpanim.sim and what each may import (besides the core and itself); only
# coupling joins two domains. kernels/sim/<domain> follows the same rules on the device side.
DOMAIN_BELOW = {
    "geometry": set(),
    "particles": {"geometry"},
    "cloth": {"geometry", "particles"},
    "rigid": {"geometry"},
    "sph": {"geometry", "particles"},
    "grid": {"geometry"},
    "coupling": {"geometry", "particles", "cloth", "rigid", "sph", "grid"},
}


def _domain(module: str):
    for root in ("warpanim.sim.", "warpanim.kernels.sim."):
        if module.startswith(root):
            return module[len(root) :].split(".")[0]
    return None


def test_a_domain_imports_only_the_core_geometry_and_the_domains_below_it_and_only_coupling_joins_two():
    mods, edges, _ = _graph()
    bad = []
    for name, targets in edges.items():
        d = _domain(name)
        if d not in DOMAIN_BELOW:
            continue
        for t in targets:
            td = _domain(t)
            if td in DOMAIN_BELOW and td != d and td not in DOMAIN_BELOW[d]:
                bad.append(f"{name} -> {t}")
    assert not bad, "domain imports across the layers:\n" + "\n".join(sorted(bad))


def test_kernels_import_nothing_of_the_host_side():
    mods, edges, _ = _graph()
    bad = [
        f"{n} -> {t}"
        for n, ts in edges.items()
        if n.startswith("warpanim.kernels")
        for t in ts
        if not t.startswith("warpanim.kernels") and t != "warpanim"
    ]
    assert not bad, bad


def test_kernels_mirror_the_host_folders_and_both_keep_at_most_four_top_level_modules():
    sim = ROOT / "warpanim" / "sim"
    kern = ROOT / "kernels"
    assert len(list(sim.glob("*.py"))) <= 4 and len(list(kern.glob("*.py"))) <= 4
    host_dirs = {
        p.relative_to(ROOT / "warpanim")
        for p in (ROOT / "warpanim").rglob("*")
        if p.is_dir() and p.name != "__pycache__"
    }
    kernel_dirs = {p.relative_to(kern) for p in kern.rglob("*") if p.is_dir() and p.name != "__pycache__"}
    assert kernel_dirs <= host_dirs, sorted(map(str, kernel_dirs - host_dirs))
