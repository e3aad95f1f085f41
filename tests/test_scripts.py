"""The set-up scripts: arguments meant for `warpanim run` never reach pip."""

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_setup_refuses_unknown_extras_before_installing_anything():
    r = subprocess.run(
        ["bash", "-c", f"source {ROOT / 'scripts' / '_setup.sh'} --frames"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert r.returncode == 1 and "unknown extras '--frames'" in r.stderr


def test_demo_passes_explicit_empty_extras_so_its_arguments_go_to_warpanim_run():
    text = (ROOT / "scripts" / "demo").read_text()
    assert 'source "$(dirname "$0")/_setup.sh" ""' in text
    assert 'warpanim run "$SCENE"' in text and '"$@"' in text


def _course_env(root, preset=None):
    """WARPANIM_CSE169_DATA after sourcing scripts/_course_data.sh with ROOT=root."""
    env = {"PATH": "/usr/bin:/bin", "ROOT": str(root)}
    if preset is not None:
        env["WARPANIM_CSE169_DATA"] = preset
    cmd = f'set -euo pipefail; source {ROOT / "scripts" / "_course_data.sh"}; printf %s "${{WARPANIM_CSE169_DATA:-}}"'
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_scripts_point_the_package_at_the_course_files_beside_the_repository_only_when_they_exist(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    assert _course_env(repo) == ""  # a user's clone: no ../shared, nothing set
    data = tmp_path / "shared" / "data" / "cse169"
    data.mkdir(parents=True)
    assert _course_env(repo) == ""  # the folder without the files
    (data / "wasp.skel").write_text("")
    assert _course_env(repo) == str(data)
    assert _course_env(repo, preset="/my/course") == "/my/course"  # the user's setting wins


def test_demo_and_dcc_scripts_find_the_course_files_through_the_shared_snippet():
    for name in ("demo", "dcc-check", "dcc-crowd"):
        assert 'source "$(dirname "$0")/_course_data.sh"' in (ROOT / "scripts" / name).read_text(), name


def test_mutate_lists_its_catalogue_and_every_entry_is_live():
    """``scripts/mutate --list`` runs (fast: it plants nothing), and every catalogue entry's
    snippet occurs exactly once in its file, with focused tests that exist."""
    import sys

    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from mutate_runner import status
        from mutations import MUTATIONS
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    out = subprocess.run([str(ROOT / "scripts" / "mutate"), "--list"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert len(MUTATIONS) >= 30 and len({m.name for m in MUTATIONS}) == len(MUTATIONS)
    for m in MUTATIONS:
        assert m.name in out.stdout
        assert status(m) == "ok", f"{m.name}: snippet {status(m)} in {m.file}"
        assert m.old != m.new
        for t in m.tests:
            assert (ROOT / t.split("::")[0]).is_file(), f"{m.name}: no test file {t}"
    assert "STALE" not in out.stdout
