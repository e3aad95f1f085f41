"""The wheel installs: built from the checkout, installed non-editable into a fresh venv,
imported and run from outside the source tree.

The fresh venv gets the wheel alone (``--no-deps``); the dependencies come from the
running interpreter's site-packages through a ``.pth`` file of plain path lines. Such
lines add folders to ``sys.path`` without processing the ``.pth`` files inside them,
so the checkout's editable-install hook there stays inactive: the test asserts that
every warpanim module really comes from the fresh venv.
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow

# Top-level folders that are never part of a build (ignored by git as well).
NOT_SOURCE = {".git", ".venv", ".venv-dcc", "out", "build", "dist", ".pytest_cache", ".ruff_cache"}
# Folder in the source tree -> where its modules land in the wheel (pyproject's package-dir).
PACKAGE_DIRS = {"warpanim": "warpanim", "kernels": "warpanim/kernels", "scenes": "warpanim/scenes"}


def _copy_source(dst: Path) -> Path:
    """The checkout as a clean clone would have it (tracked and unignored files), so that a
    stale build/ or egg-info in the checkout can neither leak into the wheel nor be written to."""
    try:
        listed = (
            subprocess.run(
                ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                cwd=ROOT,
                capture_output=True,
                check=True,
                timeout=60,
            )
            .stdout.decode()
            .split("\0")
        )
    except (OSError, subprocess.CalledProcessError):  # not a git checkout
        listed = None
    if listed is None:
        ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", *NOT_SOURCE)
        shutil.copytree(ROOT, dst, ignore=ignore)
        return dst
    for rel in filter(None, listed):
        src = ROOT / rel
        if src.is_file():  # skip files deleted in the work tree but still tracked
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)
    return dst


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)
    shown = " ".join(a if len(a) < 80 else a[:77] + "..." for a in map(str, cmd))
    assert r.returncode == 0, f"{shown} exited {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return _copy_source(tmp_path_factory.mktemp("source") / "warpanim")


@pytest.fixture(scope="module")
def wheel(source, tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    # --check-build-dependencies: a too-old setuptools in the venv fails with a clear message.
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--check-build-dependencies",
            "--no-index",
            "--quiet",
            "--wheel-dir",
            str(out),
            str(source),
        ]
    )
    (whl,) = out.glob("warpanim-*.whl")
    return whl


@pytest.fixture(scope="module")
def fresh_venv(wheel, tmp_path_factory):
    """A new venv holding only the installed wheel, plus a .pth pointing at our dependencies."""
    venv = tmp_path_factory.mktemp("venv") / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    vpy = venv / "bin" / "python"
    _run(
        [sys.executable, "-m", "pip", "--python", str(vpy), "install", "--no-deps", "--no-index", "--quiet", str(wheel)]
    )
    site = Path(_run([str(vpy), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    deps = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (site / "zz_warpanim_test_deps.pth").write_text("".join(f"{d}\n" for d in deps))
    return venv


def _clean_env():
    """The environment of a user's shell: nothing pointing into the checkout or at course files."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "WARPANIM_CSE169_DATA")
    }
    env.pop("VIRTUAL_ENV", None)
    return env


IMPORT_ALL = r"""
import importlib, json, pkgutil, sys
import warpanim

def fail(name):
    raise ImportError(f"walk_packages could not import {name}")

names = sorted(m.name for m in pkgutil.walk_packages(warpanim.__path__, "warpanim.", onerror=fail))
files = {n: importlib.import_module(n).__file__ for n in ["warpanim", *names]}
print(json.dumps({
    "files": files,
    "editable_hooks": sorted(m for m in sys.modules if m.startswith("__editable__"))
                      + [repr(f) for f in sys.meta_path if "editable" in repr(f).lower()],
    "top_level_kernels": importlib.util.find_spec("kernels") is not None,
}))
"""


def test_wheel_holds_every_package_under_warpanim_and_nothing_else(wheel, source):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names}
    assert top == {"warpanim", "warpanim-0.1.0.dist-info"}, top  # no top-level kernels, scenes, tests, scripts
    for pkg in ("rig", "anim", "sim", "io", "render", "kernels", "scenes"):
        assert f"warpanim/{pkg}/__init__.py" in names, pkg
    # Every module of the mapped folders is in the wheel, at its package-dir place, and nothing else.
    expected = {
        f"{dest}/{p.relative_to(source / src).as_posix()}"
        for src, dest in PACKAGE_DIRS.items()
        for p in (source / src).rglob("*.py")
    }
    assert {n for n in names if not n.startswith("warpanim-0.1.0.dist-info/")} == expected
    entry_points = zipfile.ZipFile(wheel).read("warpanim-0.1.0.dist-info/entry_points.txt").decode()
    assert "warpanim = warpanim.cli:main" in entry_points


def test_installed_wheel_imports_every_module_from_the_fresh_venv_not_the_checkout(fresh_venv, tmp_path):
    r = _run([str(fresh_venv / "bin" / "python"), "-c", IMPORT_ALL], cwd=tmp_path, env=_clean_env())
    got = json.loads(r.stdout.splitlines()[-1])
    assert got["editable_hooks"] == [], "the checkout's editable install leaked into the fresh venv"
    assert not got["top_level_kernels"]
    files = got["files"]
    for pkg in ("warpanim.rig", "warpanim.anim", "warpanim.kernels", "warpanim.scenes", "warpanim.cli"):
        assert pkg in files, pkg
    venv = fresh_venv.resolve()
    for name, file in files.items():
        assert Path(file).resolve().is_relative_to(venv), f"{name} imported from {file}, not from the fresh venv"
    assert (
        Path(files["warpanim"]).resolve().parent
        == venv / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages" / "warpanim"
    )


def test_installed_console_script_lists_and_runs_the_shipped_scenes(fresh_venv, tmp_path):
    exe = fresh_venv / "bin" / "warpanim"
    r = _run([str(exe), "scenes"], cwd=tmp_path, env=_clean_env())
    listed = {
        line.split()[0] for line in r.stdout.splitlines() if line.strip() and not line[0].isspace()
    }  # wrapped lines indent
    shipped = {p.stem for p in (ROOT / "scenes").glob("*.py") if not p.stem.startswith("_")}
    assert listed == shipped
    out = tmp_path / "f.usda"
    _run(
        [str(exe), "run", "fountain", "--frames", "2", "--device", "cpu", "--out", str(out), "--no-progress"],
        cwd=tmp_path,
        env=_clean_env(),
    )
    assert out.is_file()
