"""The engine of ``scripts/mutate`` (see there); the catalogue is ``scripts/mutations.py``."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from mutations import MUTATIONS, Mutation  # noqa: E402

# Source folders -> where they sit in the wheel (pyproject's package-dir)
PACKAGE_DIRS = {"warpanim": "warpanim", "kernels": "warpanim/kernels", "scenes": "warpanim/scenes"}
SKIP = {".git", ".venv", ".venv-dcc", "out", "build", "dist", ".pytest_cache", ".ruff_cache", "__pycache__"}


def status(m: Mutation, root: Path = ROOT) -> str:
    """``"ok"``, ``"stale"`` (snippet absent) or ``"ambiguous"`` (more than once)."""
    path = root / m.file
    if not path.is_file():
        return "stale"
    n = path.read_text().count(m.old)
    return "ok" if n == 1 else ("stale" if n == 0 else "ambiguous")


def _ignore(folder, names):
    return [n for n in names if n in SKIP or n.endswith(".egg-info")]


def make_scratch(work: Path) -> tuple[Path, Path]:
    """``work/repo``: everything but the package sources (tests run here); ``work/pkg``: the
    package in the wheel's layout (on PYTHONPATH)."""
    repo, pkg = work / "repo", work / "pkg"
    repo.mkdir()
    for entry in ROOT.iterdir():
        if entry.name in SKIP or entry.name in PACKAGE_DIRS or entry.name.endswith(".egg-info"):
            continue
        if entry.is_dir():
            shutil.copytree(entry, repo / entry.name, ignore=_ignore, symlinks=True)
        else:
            shutil.copy2(entry, repo / entry.name)
    for src, dst in PACKAGE_DIRS.items():
        shutil.copytree(ROOT / src, pkg / dst, ignore=_ignore, symlinks=True, dirs_exist_ok=True)
    return repo, pkg


def scratch_path(file: str, repo: Path, pkg: Path) -> Path:
    top, _, rest = file.partition("/")
    if top in PACKAGE_DIRS:
        return pkg / PACKAGE_DIRS[top] / rest
    return repo / file


def run_tests(tests, repo: Path, pkg: Path, timeout: float) -> tuple[str, float, str]:
    """(``"passed"``, ``"failed"``, ``"errorN"`` or ``"timeout"``, seconds, last output lines)."""
    env = dict(os.environ, PYTHONPATH=str(pkg), PYTHONDONTWRITEBYTECODE="1")
    course = ROOT.parent / "shared" / "data" / "cse169"
    if "WARPANIM_CSE169_DATA" not in env and (course / "wasp.skel").is_file():
        env["WARPANIM_CSE169_DATA"] = str(course)  # the scratch copy has no ../shared beside it
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-o", "addopts=", *tests]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, ""
    tail = "\n".join((p.stdout + p.stderr).strip().splitlines()[-3:])
    # pytest: 0 passed, 1 a test failed; anything else (2 collection error, ...) is an error
    res = {0: "passed", 1: "failed"}.get(p.returncode, f"error{p.returncode}")
    return res, time.perf_counter() - t0, tail


def check_layout(repo: Path, pkg: Path) -> None:
    """The scratch package, not the checkout's editable install, must be the one imported."""
    env = dict(os.environ, PYTHONPATH=str(pkg))
    code = "import warpanim, warpanim.kernels; print(warpanim.__file__); print(warpanim.kernels.__file__)"
    out = subprocess.run([sys.executable, "-c", code], cwd=repo, env=env, capture_output=True, text=True, check=True)
    for line in out.stdout.split():
        if not Path(line).resolve().is_relative_to(pkg.resolve()):
            raise SystemExit(f"mutate: the scratch copy imports {line}, not its own package")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="scripts/mutate", description=__doc__)
    ap.add_argument("names", nargs="*", help="catalogue entries to run (default: all)")
    ap.add_argument("--list", action="store_true", help="print the catalogue and exit")
    ap.add_argument(
        "--timeout", type=float, default=300.0, help="seconds per entry's tests (a timeout counts as caught)"
    )
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of the focused tests")
    args = ap.parse_args(argv)
    known = {m.name: m for m in MUTATIONS}
    if args.list:
        for m in MUTATIONS:
            st = status(m)
            print(f"{m.name:28s} {'' if st == 'ok' else st.upper() + ' '}{m.file}: {m.description}")
            print(f"{'':28s} tests: {' '.join(m.tests)}")
        return 0
    unknown = [n for n in args.names if n not in known]
    if unknown:
        print(f"mutate: unknown entries {', '.join(unknown)} (scripts/mutate --list)", file=sys.stderr)
        return 2
    chosen = [known[n] for n in args.names] if args.names else list(MUTATIONS)
    stale = [m for m in chosen if status(m) != "ok"]
    live = [m for m in chosen if status(m) == "ok"]
    for m in stale:
        print(f"STALE    {m.name}: its snippet is {status(m)} in {m.file} (not counted)")
    with tempfile.TemporaryDirectory(prefix="warpanim-mutate-") as work:
        repo, pkg = make_scratch(Path(work))
        check_layout(repo, pkg)
        if not args.no_baseline:
            tests = sorted({t for m in live for t in m.tests})
            res, secs, tail = run_tests(tests, repo, pkg, args.timeout * 4)
            print(f"baseline {res} in {secs:.0f} s: {len(tests)} test files unmutated", flush=True)
            if res != "passed":
                print(tail)
                print("mutate: the focused tests fail without any mutation; fix that first", file=sys.stderr)
                return 2
        survivors = []
        for m in live:
            path = scratch_path(m.file, repo, pkg)
            original = path.read_text()
            path.write_text(original.replace(m.old, m.new, 1))
            try:
                res, secs, tail = run_tests(m.tests, repo, pkg, args.timeout)
            finally:
                path.write_text(original)
            caught = res != "passed"
            if not caught:
                survivors.append(m)
            print(
                f"{'caught ' if caught else 'SURVIVED'} {m.name:28s} {res:8s} {secs:5.0f} s  {m.description}",
                flush=True,
            )
    n = len(live)
    score = 100.0 * (n - len(survivors)) / n if n else 100.0
    print(f"mutation score: {n - len(survivors)}/{n} caught ({score:.0f}%), {len(stale)} stale")
    for m in survivors:
        print(f"  survivor {m.name}: {m.file}: {m.description} (tests: {' '.join(m.tests)})")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
