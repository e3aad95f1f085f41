"""The set-up scripts: arguments meant for `warpanim run` never reach pip."""

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_setup_refuses_unknown_extras_before_installing_anything():
    r = subprocess.run(["bash", "-c", f"source {ROOT / 'scripts' / '_setup.sh'} --frames"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 1 and "unknown extras '--frames'" in r.stderr


def test_demo_passes_explicit_empty_extras_so_its_arguments_go_to_warpanim_run():
    text = (ROOT / "scripts" / "demo").read_text()
    assert 'source "$(dirname "$0")/_setup.sh" ""' in text
    assert 'warpanim run "$SCENE"' in text and '"$@"' in text
